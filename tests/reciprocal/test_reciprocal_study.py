"""Rounds with feedback and the simulated three-condition study on the tiny fixture."""

from dataclasses import dataclass

import numpy as np
import pytest
from reciprocal_fixtures import DT, smooth_truth

from mindmeld_lfd.analysis.reciprocal import delta_epsilon, delta_epsilon_anova, tracking_spearman
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.scene import Goal, Pose, Scene
from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig, assign_conditions, simulate_reciprocal_study
from mindmeld_lfd.teachers.learning import LearnerDistribution
from mindmeld_lfd.teachers.style_model import PopulationDistribution

SCENE = Scene("empty", 40.0, 40.0, Pose(5.0, 5.0, 0.0), Goal(35.0, 30.0))
# pure gain-and-delay people on the fixture's unit-amplitude labels (no degrees-sized noise)
CLEAN = PopulationDistribution(
    log_gain_sd=0.35,
    delay_mean=0.0,
    delay_sd=0.1,
    delay_low=-0.25,
    delay_high=0.25,
    motor_lag_median=0.0,
    dead_band_median=0.0,
    additive_noise_median=0.0,
    multiplicative_noise_median=0.0,
    lapse_rate_median=0.0,
    gain_inconsistency_low=0.0,
    gain_inconsistency_high=0.0,
    delay_inconsistency_low=0.0,
    delay_inconsistency_high=0.0,
)


@dataclass
class _Rollout:
    optimal_label: np.ndarray
    dt: float = DT

    def __post_init__(self):
        n = len(self.optimal_label)
        self.step, self.time = np.arange(n), np.arange(n) * DT
        self.pose = np.zeros((n, 3))
        self.speed, self.wheel, self.command = np.full(n, 4.0), np.zeros(n), np.zeros(n)
        self.length, self.duration, self.final_pose = n, n * DT, self.pose[-1]


@dataclass
class _Task:
    name: str
    scene: Scene
    rollout: _Rollout
    outcome: str = "timeout"


TASKS = [_Task(f"task_{k:02d}", SCENE, _Rollout(smooth_truth(k, 40)[5:45])) for k in range(6)]


def test_assignment_is_balanced_and_seeded():
    conditions = assign_conditions(27, seed=3)
    assert sorted(conditions) == sorted(["cooperative"] * 9 + ["adversarial"] * 9 + ["none"] * 9)
    assert conditions == assign_conditions(27, seed=3) and conditions != assign_conditions(27, seed=4)
    assert len(assign_conditions(28, seed=0)) == 28
    with pytest.raises(ConfigError, match="rounds must be >= 2"):
        ReciprocalStudyConfig(rounds=1)


@pytest.mark.slow
def test_feedback_moves_epsilon_the_way_each_condition_says(styled_model, styled_coach):
    config = ReciprocalStudyConfig(
        participants=12,
        rounds=4,
        seed=1,
        population=CLEAN,
        learners=LearnerDistribution(compliance_low=0.9, delay_drift=0.0),
        measure_style=True,
    )
    rounds, labels = simulate_reciprocal_study(styled_model, styled_coach, TASKS, config)
    assert len(rounds) == 48 and labels["round"].nunique() == 4
    assert rounds.loc[rounds["round"] == 4, "message"].isna().all()  # no feedback after the last round
    assert rounds.loc[rounds["condition"] == "none", "message"].isna().all()
    summary = delta_epsilon(rounds).groupby("condition")["delta_epsilon"].mean()
    assert summary["cooperative"] > 0.1
    assert summary["adversarial"] < -0.1
    assert abs(summary["none"]) < 0.5 * min(summary["cooperative"], -summary["adversarial"])
    assert delta_epsilon_anova(rounds)["p"].iloc[0] < 0.05
    assert tracking_spearman(rounds)["statistic"].iloc[0] > 0.7


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--learner-step", "nan"], "--learner-step must be a number in [0, 1] (log gain units, e.g. 0.12), got nan"),
        (["--delay-step", "inf"], "--delay-step must be a number in [0, 1] (seconds, e.g. 0.08), got inf"),
        (["--learner-step", "-0.1"], "--learner-step must be a number in [0, 1]"),
        (["--learner-step", "1e300"], "--learner-step must be a number in [0, 1]"),
        (["--compliance", "nan,1"], "--compliance 'nan,1': give LOW,HIGH with 0 <= LOW <= HIGH <= 1"),
        (["--compliance", "0.9,0.1"], "--compliance '0.9,0.1': give LOW,HIGH with 0 <= LOW <= HIGH <= 1"),
        (["--participants", "2"], "--participants must be >= 3 (one per condition), got 2"),
        (["--rounds", "1"], "--rounds must be >= 2 (feedback happens between rounds), got 1"),
    ],
)
def test_study_option_mistakes_name_the_option_before_the_model_is_loaded_and_write_nothing(
    tmp_path, capsys, option, message
):
    from mindmeld_lfd.cli import main

    out = tmp_path / "r"
    args = ["simulate", "reciprocal-study", "--out", str(out), "--tasks", str(tmp_path), "--rounds", "2"]
    # the model folder does not exist: the option is refused before it is looked at
    assert main([*args, "--participants", "3", "--model", str(tmp_path / "no_model"), *option]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and len(err[0]) < 160, err
    assert not out.exists()  # nothing to trip a corrected rerun into the same folder


def _coach_stub(spearman=0.9):
    from types import SimpleNamespace

    return SimpleNamespace(
        perfect_embedding_=np.zeros(2),
        predicted_correction_=0.0,
        axes_=SimpleNamespace(
            boundaries={"over_under": SimpleNamespace(normal_=np.ones(2))},
            spearman={"over_under": spearman},
            signed_spearman={"over_under": spearman},
        ),
        labels_from_="dtw",
        calibration_epsilon_={"over_under": [0.1, -0.2]},
    )


def test_the_runner_refuses_what_it_cannot_store_before_writing_a_file(tmp_path):
    from dataclasses import replace

    from mindmeld_lfd.study.reciprocal_runner import run_reciprocal_study

    config = ReciprocalStudyConfig(participants=3, rounds=2, population=CLEAN)
    smuggled = LearnerDistribution()
    object.__setattr__(smuggled, "log_gain_step_median", float("nan"))  # past the checks, as an older build let it
    cases = [(replace(config, learners=smuggled), _coach_stub(), "config.learners.log_gain_step_median = nan")]
    for run, coach, where in cases:
        with pytest.raises(ConfigError, match="the study's config is not plain JSON data") as error:
            run_reciprocal_study(tmp_path / "r", None, coach, TASKS, run)
        assert where in str(error.value) and len(str(error.value)) < 160
        assert not (tmp_path / "r").exists()  # no config.json, software.json or study.db
    with pytest.raises(ConfigError, match="needs a ReciprocalStudyConfig, got dict"):
        run_reciprocal_study(tmp_path / "r", None, _coach_stub(), TASKS, config.to_dict())
    assert not (tmp_path / "r").exists()


def test_an_undefined_boundary_spearman_is_stored_as_none_and_does_not_stop_the_study():
    """Spearman is NaN where a style is constant; it is a diagnostic of the coach, so it is stored as null."""
    from mindmeld_lfd.study.reciprocal_runner import _not_plain_json, study_config

    config = ReciprocalStudyConfig(participants=3, rounds=2, population=CLEAN)
    stored = study_config(config, _coach_stub(spearman=float("nan")), "model", "tasks", None)
    assert stored["coach"]["boundary_spearman"] == {"over_under": None}
    assert stored["coach"]["boundary_signed_spearman"] == {"over_under": None} and _not_plain_json(stored) is None
    assert study_config(config, _coach_stub(), "m", "t", None)["coach"]["boundary_spearman"] == {"over_under": 0.9}


def test_study_config_refuses_non_integers_and_names_what_the_caller_calls_it():
    from mindmeld_lfd.study.reciprocal_study import check_design

    with pytest.raises(ConfigError, match="participants must be a whole number >= 3, got 3.5"):
        ReciprocalStudyConfig(participants=3.5)
    with pytest.raises(ConfigError, match="learners must be a LearnerDistribution, got dict"):
        ReciprocalStudyConfig(learners={})
    with pytest.raises(ConfigError, match="^--rounds must be >= 2"):
        check_design(3, 1, "--participants", "--rounds")
    check_design(np.int64(3), 2)  # numpy integers are whole numbers


def test_numpy_integers_in_the_study_config_are_stored_as_plain_integers():
    from mindmeld_lfd.study.reciprocal_runner import _not_plain_json

    config = ReciprocalStudyConfig(participants=np.int64(6), rounds=np.int64(3), seed=np.int64(2), population=CLEAN)
    assert [type(v) for v in (config.participants, config.rounds, config.seed)] == [int, int, int]
    assert _not_plain_json(config.to_dict()) is None
