"""The MIND MELD study's settings: :class:`StudyConfig` (saved as ``DIR/config.json`` and as the store's study
config) and what it sets for each participant's policy, the learners and MIND MELD (:func:`meld_config`).

The protocol that runs under these settings is :mod:`~mindmeld_lfd.study.mindmeld_study`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.lfd import LearnerConfig, PolicyConfig
from mindmeld_lfd.study.teachers import participant_name
from mindmeld_lfd.teachers.population import check_seed

PROTOCOL = "mindmeld-study"
STORE_FILE = "study.db"


@dataclass(frozen=True)
class StudyConfig:
    """A simulated MIND MELD study; saved as ``DIR/config.json`` and as the store's study config."""

    study: str = PROTOCOL
    """The study's name in the store."""
    calibration_participants: int = 76
    test_participants: int = 42
    iterations: int = 12
    """``N``, iterations per condition after the initial demonstration."""
    scene: str = "test_1"
    """The test scene (fixed before any result is seen; do not tune it)."""
    seed: int = 0
    task_seed: int = 0
    """Seed of the calibration task set (``CalibrationConfig.seed``)."""
    teacher_factory: str | None = None
    """``FILE.py:NAME``: ``NAME(participant_id, seed) -> Teacher`` for every participant (None: built-in)."""
    policy_epochs: int = PolicyConfig().epochs
    policy_min_updates: int = PolicyConfig().min_updates
    meld_epochs: int = 50
    """MIND MELD's ``max_epochs`` (``min_epochs`` is clipped to it)."""
    time_limit: float | None = None
    """Seconds per drive of the test scene (None: the scene's)."""
    correction_gate: bool = False
    """MIND MELD-DAgger trains on the uncertainty-gated corrections ``a_t + g_t d_hat_t``
    (:class:`~mindmeld_lfd.meld.gating.CorrectionGate`, fitted on the calibration participants' data) instead of
    the paper's plain ``a_t + d_hat_t``."""
    censored_corrections: bool = False
    """MIND MELD-DAgger's policy reads a corrected label whose teacher label sat at the lock as a bound, not a
    point target (``PolicyConfig.censored_corrections``); the other conditions' labels are unchanged by it."""
    warm_trainable: str = PolicyConfig().warm_trainable
    """What a warm round of every condition's policy trains (``PolicyConfig.warm_trainable``): ``last_conv`` (the
    default), ``all`` (every layer; the former default) or ``head``; docs/lfd.md has their cost and goals."""
    oracle_dagger: bool = True
    """After the three conditions, oracle-DAgger (condition ``oracle``: the upper bound of the report, not a
    condition of the study); False leaves it out (~20 % of a test participant's CPU seconds)."""

    def __post_init__(self) -> None:
        for name in ("calibration_participants", "test_participants"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ConfigError(f"StudyConfig.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        if not (isinstance(self.policy_min_updates, int) and self.policy_min_updates >= 0):
            raise ConfigError(
                f"StudyConfig.policy_min_updates must be an integer >= 0, got {self.policy_min_updates!r}"
            )
        for name in ("seed", "task_seed"):  # a larger seed would alias a smaller one (see check_seed)
            check_seed(getattr(self, name), f"StudyConfig.{name}")
        for name in ("iterations", "policy_epochs", "meld_epochs"):  # no iteration: no policy is ever evaluated
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ConfigError(f"StudyConfig.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        PolicyConfig(warm_trainable=self.warm_trainable)  # a bad value fails here, naming the field
        if self.time_limit is not None and not self.time_limit > 0:
            raise ConfigError(
                f"StudyConfig.time_limit must be > 0 seconds (leave it out for the scene's), got {self.time_limit!r}"
            )

    def to_dict(self) -> dict:
        return {"protocol": PROTOCOL, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict) -> StudyConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})

    def participants(self, group: str) -> list[str]:
        n = self.calibration_participants if group == "calibration" else self.test_participants
        return [participant_name(group, i) for i in range(n)]

    def group_size(self, group: str) -> int:
        return self.calibration_participants if group == "calibration" else self.test_participants

    def policy_config(self, index: int) -> PolicyConfig:
        """Test participant ``index``'s policy (one seed per person, shared by its conditions)."""
        return PolicyConfig(
            epochs=self.policy_epochs,
            min_updates=self.policy_min_updates,
            seed=self.seed * 100 + index,
            censored_corrections=self.censored_corrections,
            warm_trainable=self.warm_trainable,
        )

    def learner_config(self) -> LearnerConfig:
        return LearnerConfig(rounds=self.iterations, time_limit=self.time_limit, seed=self.seed)


def meld_config(config: StudyConfig):
    from mindmeld_lfd.meld import MindMeldConfig

    return MindMeldConfig(
        seed=config.seed,
        label_scale=(540.0,),
        action_low=(-540.0,),
        action_high=(540.0,),
        max_epochs=config.meld_epochs,
        min_epochs=min(MindMeldConfig().min_epochs, config.meld_epochs),
        progress=False,
    )
