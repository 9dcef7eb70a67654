"""The learner's policy ``pi_n``: a small CNN over the front camera image and an MLP over the kinematics.

MIND MELD Sec. V-A: the state is the front camera image plus the car's position, velocity and
acceleration; the action is the wheel angle. The network predicts the normalized wheel ``wheel / 540``
(:func:`mindmeld_lfd.sim.car.wheel_to_action`, the one conversion) and is trained with Adam on the squared
error against the labels (one-sided at the lock, ``saturation_aware``), the step size annealed over each
round. ``fit`` warm-starts from the current weights (the previous round's policy) for ``warm_updates`` steps
unless ``PolicyConfig.warm_start`` is off; with ``PolicyConfig.warm_trainable`` a warm round keeps the
convolutions fixed and trains the layers above them on each state's image features, computed once per state
(:class:`~mindmeld_lfd.lfd.network.FrozenFeatures`). Deterministic under ``PolicyConfig.seed``: the initial weights and
every round's mini-batch order come from generators seeded by ``(seed, round)``.

Files: ``config.json`` (the config, image shape, rounds trained, losses) and ``weights.pt`` (a state dict
read back with ``torch.load(weights_only=True)``), like the MIND MELD model.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.lfd.data import Transitions
from mindmeld_lfd.lfd.network import FrozenFeatures, PolicyNetwork, frozen_convolutions, images_hwc, images_tensor
from mindmeld_lfd.seeding import seeded_build
from mindmeld_lfd.sim.car import action_to_wheel, wheel_to_action
from mindmeld_lfd.sim.rollout import ControlInput

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "weights.pt"
FORMAT_VERSION = 1
LOCK_LABEL = 539.5
"""Labels at or beyond this magnitude (wheel degrees) are at the lock (``PolicyConfig.saturation_aware``)."""
WARM_TRAINABLE = ("all", "last_conv", "head")
"""The values of ``PolicyConfig.warm_trainable``."""
TORCH_SEED_LIMIT = 2**64
"""``PolicyConfig.seed`` is an integer in ``[0, TORCH_SEED_LIMIT)``: what a torch generator takes; a round's derived
seed (``seed * 1_000_003 + round``) is reduced modulo it (no seed below ``2**64 / 1_000_003`` is changed)."""
_WHOLE_FIELDS = {
    "first_stride": 1,
    "kinematics_hidden": 1,
    "hidden": 1,
    "epochs": 1,
    "min_updates": 0,
    "warm_updates": 0,
    "batch_size": 1,
    "num_threads": 1,
}
"""The whole-number fields of ``PolicyConfig`` and their least value."""


def is_whole_number(value) -> bool:
    """An int or numpy integer, not a bool: what the configs' count fields take."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class PolicyConfig:
    """Network shape and training of the policy (defaults are the probe's, see docs/lfd.md)."""

    channels: tuple[int, ...] = (8, 16, 16)
    """Output channels of the convolutions over the image (the first with stride ``first_stride``, then stride 2)."""
    first_stride: int = 2
    """Stride of the first convolution: 2 (a 3 x 3 kernel, padded, like the others) or 4 (a 4 x 4 kernel over
    non-overlapping patches: a quarter of the positions of every later layer, ~2.5x fewer CPU seconds per Adam
    step at 64 x 32, measured in BENCHMARKS.md)."""
    kinematics_hidden: int = 32
    hidden: int = 64
    use_image: bool = True
    """False: kinematics only (the image branch is left out)."""
    learning_rate: float = 1e-3
    epochs: int = 30
    """Passes over the whole dataset per round (at least; see ``min_updates``)."""
    min_updates: int = 1000
    """At least this many Adam steps per round: more passes while the dataset is small (0: ``epochs`` only):
    an early round of DAgger, a few dozen states, is otherwise under-fitted."""
    warm_updates: int = 300
    """Adam steps of a warm-started round after the first (0: as the first round, ``epochs`` / ``min_updates``):
    the previous round's weights already fit most of the dataset."""
    anneal: bool = True
    """The step size falls from ``learning_rate`` to 0 over each round (cosine): the round ends at a precise
    fit rather than wherever the last noisy steps left it."""
    loss: str = "mse"
    """``"mse"`` (squared error) or ``"l1"`` (absolute error: where nearby states carry different labels the
    fit follows their median rather than their mean)."""
    saturation_aware: bool = True
    """A label at the wheel's lock (|wheel| >= 539.5) is read as "at least full lock": only a prediction short
    of it is penalised (the command is clipped to the lock anyway)."""
    censored_corrections: bool = False
    """With ``saturation_aware``: a corrected label whose teacher label ``a_t`` sat at the lock is read as a bound,
    like a label at the lock: the teacher asked for at least full lock, so (for a teacher who over-corrects by a
    gain) the optimum is at least ``a_t + d_hat_t`` in that direction, and only a prediction short of it is
    penalised (a censored observation; off: the corrected label is a plain target, the paper's)."""
    batch_size: int = 64
    weight_decay: float = 0.0
    warm_start: bool = True
    """Each round starts from the previous round's weights (False: from fresh weights of the same seed)."""
    warm_trainable: str = "last_conv"
    """What a warm-started round trains: ``"last_conv"`` (the default: the last convolution and the layers above
    it; the others stay as the first round left them), ``"all"`` (every layer) or ``"head"`` (the kinematics
    layer and the joined layers above the convolutions; every convolution stays fixed). The first, cold round
    always trains everything; docs/lfd.md has what each costs and reaches. With convolutions fixed their output
    for a stored state is a constant, so it is computed once per state (kept between rounds while those weights
    are unchanged) and the Adam steps run on it."""
    position_scale: float = 40.0
    """Metres per unit of the position input (the arena's size)."""
    speed_scale: float = 8.0
    acceleration_scale: float = 3.0
    yaw_rate_scale: float = 1.6
    seed: int = 0
    """Seeds the initial weights and each round's mini-batch order: an integer in [0, 2**64 - 1]."""
    num_threads: int = 1

    def __post_init__(self) -> None:
        for name, least in _WHOLE_FIELDS.items():
            value = getattr(self, name)
            if not (is_whole_number(value) and value >= least):
                raise ConfigError(f"PolicyConfig.{name} = {value!r} is out of range; give an integer >= {least}")
        if not (is_whole_number(self.seed) and 0 <= self.seed < TORCH_SEED_LIMIT):
            raise ConfigError(
                f"PolicyConfig.seed = {self.seed!r} is out of range; give an integer in 0..{TORCH_SEED_LIMIT - 1}"
            )
        if not (isinstance(self.channels, (tuple, list)) and all(is_whole_number(c) for c in self.channels)):
            raise ConfigError(
                f"PolicyConfig.channels = {self.channels!r} is out of range; give a tuple of integers >= 1"
            )
        checks = {
            "channels": len(self.channels) >= 1 and all(int(c) >= 1 for c in self.channels),
            "first_stride": self.first_stride in (2, 4),
            "kinematics_hidden": self.kinematics_hidden >= 1,
            "hidden": self.hidden >= 1,
            "learning_rate": self.learning_rate > 0,
            "epochs": self.epochs >= 1,
            "min_updates": self.min_updates >= 0,
            "warm_updates": self.warm_updates >= 0,
            "batch_size": self.batch_size >= 1,
            "weight_decay": self.weight_decay >= 0,
            "position_scale": self.position_scale > 0,
            "speed_scale": self.speed_scale > 0,
            "acceleration_scale": self.acceleration_scale > 0,
            "yaw_rate_scale": self.yaw_rate_scale > 0,
            "num_threads": self.num_threads >= 1,
            "loss": self.loss in ("mse", "l1"),
            "warm_trainable": self.warm_trainable in WARM_TRAINABLE,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"PolicyConfig.{name} = {getattr(self, name)!r} is out of range")

    def to_dict(self) -> dict:
        return {**asdict(self), "channels": list(self.channels)}

    @classmethod
    def from_dict(cls, data: dict) -> PolicyConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown PolicyConfig field(s) {unknown}; known: {', '.join(sorted(known))}")
        values = dict(data)
        if "channels" in values:
            values["channels"] = tuple(int(c) for c in values["channels"])
        return cls(**values)


def kinematic_features(kinematics: np.ndarray, config: PolicyConfig) -> np.ndarray:
    """``(n, 7)`` float32 network inputs from ``[x, y, heading, speed, acceleration, yaw_rate]``:
    scaled position, ``cos``/``sin`` of the heading (no wrap-around), scaled speed, acceleration, yaw rate."""
    k = np.asarray(kinematics, dtype=np.float64).reshape(-1, 6)
    return np.stack(
        [
            k[:, 0] / config.position_scale,
            k[:, 1] / config.position_scale,
            np.cos(k[:, 2]),
            np.sin(k[:, 2]),
            k[:, 3] / config.speed_scale,
            k[:, 4] / config.acceleration_scale,
            k[:, 5] / config.yaw_rate_scale,
        ],
        axis=1,
    ).astype(np.float32)


def adam_steps(n: int, config: PolicyConfig, warm: bool) -> int:
    """Adam steps of one round (one ``Policy.fit``) on ``n`` labelled states: ``warm_updates`` for a warm-started
    round (``warm``: the network already holds a previous round's weights) when set, else ``epochs`` passes over
    the ``n`` states but at least ``min_updates`` steps."""
    if warm and config.warm_updates:
        return config.warm_updates
    batches = -(-int(n) // config.batch_size)
    return max(config.epochs, -(-config.min_updates // batches)) * batches


def one_sided_rows(
    transitions: Transitions, config: PolicyConfig
) -> tuple[torch.Tensor, torch.Tensor] | tuple[None, None]:
    """Boolean ``(N,)`` masks of the rows whose label is a lower (``upper``: at least the label) or an upper
    bound (``lower``: at most the label) rather than a point target: labels at the lock (``saturation_aware``)
    and, with ``censored_corrections``, corrected labels whose teacher label was at the lock."""
    if not config.saturation_aware:
        return None, None
    upper, lower = transitions.labels >= LOCK_LABEL, transitions.labels <= -LOCK_LABEL
    if config.censored_corrections:
        upper = upper | (transitions.raw_labels >= LOCK_LABEL)
        lower = lower | (transitions.raw_labels <= -LOCK_LABEL)
    return torch.as_tensor(upper), torch.as_tensor(lower)


class Policy:
    """The learner's policy: ``Policy(config, image_shape).fit(transitions)``, ``.predict``, ``.controller``."""

    def __init__(self, config: PolicyConfig | None = None, image_shape: tuple[int, int, int] = (32, 64, 3)):
        self.config = config or PolicyConfig()
        self.image_shape = tuple(int(v) for v in image_shape)
        if len(self.image_shape) != 3 or min(self.image_shape) < 1:
            raise ConfigError(f"image_shape must be (H, W, channels), got {image_shape!r}")
        self.rounds_ = 0
        self.losses_: list[float] = []
        self.network_ = self._fresh_network()
        # the fixed convolutions' output for the last warm round's states (warm_trainable), else None
        self.frozen_features_: FrozenFeatures | None = None

    def _fresh_network(self) -> PolicyNetwork:
        with seeded_build(self.config.seed):
            # channels-last convolutions: with fused Adam 0.72x the CPU per Adam step of NCHW (bench_policy)
            return PolicyNetwork(self.config, self.image_shape).to(memory_format=torch.channels_last)

    # ------------------------------------------------------------ training
    def fit(self, transitions: Transitions) -> Policy:
        """Train on all of ``transitions`` (Adam, MSE on ``wheel / 540``); one call is one round."""
        cfg = self.config
        if len(transitions) == 0:
            raise ConfigError("no labelled states to train the policy on")
        if transitions.images.shape[1:] != self.image_shape:
            raise ConfigError(f"images of shape {transitions.images.shape[1:]}; the policy takes {self.image_shape}")
        torch.set_num_threads(cfg.num_threads)
        if not cfg.warm_start:
            self.network_ = self._fresh_network()
        # modulo 2**64, the generator's range: the same seed for every (seed, round) it took before
        generator = torch.Generator().manual_seed((int(cfg.seed) * 1_000_003 + self.rounds_) % TORCH_SEED_LIMIT)
        warm = cfg.warm_start and self.rounds_ > 0
        frozen = frozen_convolutions(cfg, warm)
        network = self.network_.train()
        if frozen:
            self.frozen_features_ = FrozenFeatures.of(network, frozen, transitions.images, self.frozen_features_)
            features = self.frozen_features_
        else:
            self.frozen_features_ = None
            camera_images = images_hwc(transitions.images)
        kinematics = torch.as_tensor(kinematic_features(transitions.kinematics, cfg))
        targets = torch.as_tensor(wheel_to_action(transitions.labels), dtype=torch.float32)
        # fused: one kernel for every parameter's update, ~0.9x CPU per Adam step (bench_policy)
        optimizer = torch.optim.Adam(
            network.trainable_parameters(frozen), lr=cfg.learning_rate, weight_decay=cfg.weight_decay, fused=True
        )
        n = len(targets)
        updates = adam_steps(n, cfg, warm=warm)
        upper, lower = one_sided_rows(transitions, cfg)
        schedule = None
        if cfg.anneal:
            schedule = torch.optim.lr_scheduler.LambdaLR(
                optimizer, lambda step: 0.5 * (1.0 + np.cos(np.pi * min(step, updates) / updates))
            )
        done, total, seen = 0, 0.0, 0
        while done < updates:
            order = torch.randperm(n, generator=generator)
            for start in range(0, n, cfg.batch_size):
                rows = order[start : start + cfg.batch_size]
                batch_kinematics = kinematics.index_select(0, rows)
                if frozen:
                    prediction = network.forward_from(features.batch(rows), batch_kinematics, frozen)
                else:
                    # index_select: ~1.7x faster than advanced indexing for the image gather (bench_policy); on the
                    # (n, H, W, 3) storage it keeps the batch channels-last, the layout the convolutions use
                    batch_images = camera_images.index_select(0, rows).permute(0, 3, 1, 2)
                    prediction = network(batch_images, batch_kinematics)
                error = prediction - targets.index_select(0, rows)
                if upper is not None:
                    error = torch.where(upper.index_select(0, rows), torch.clamp(error, max=0.0), error)
                    error = torch.where(lower.index_select(0, rows), torch.clamp(error, min=0.0), error)
                loss = torch.mean(error**2) if cfg.loss == "mse" else torch.mean(torch.abs(error))
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                if schedule is not None:
                    schedule.step()
                total += float(loss.detach()) * len(rows)
                seen += len(rows)
                done += 1
                if done >= updates:
                    break
            if seen >= n or done >= updates:
                self.losses_.append(total / max(seen, 1))
                total, seen = 0.0, 0
        network.eval()
        self.rounds_ += 1
        return self

    # ------------------------------------------------------------ acting
    def predict(self, images: np.ndarray, kinematics: np.ndarray) -> np.ndarray:
        """Wheel commands in degrees ``(n,)`` for ``(n, H, W, 3)`` uint8 images (as the camera gives them) and
        ``(n, 6)`` kinematics ``[x, y, heading, speed, acceleration, yaw_rate]`` (``(6,)``: one state). A policy
        without the image (``use_image`` off) takes ``images=None``."""
        torch.set_num_threads(self.config.num_threads)
        kinematics = np.asarray(kinematics)
        if kinematics.ndim not in (1, 2) or kinematics.shape[-1] != 6:
            raise ConfigError(
                f"kinematics of shape {kinematics.shape}; the policy takes (n, 6) rows of "
                "[x, y, heading, speed, acceleration, yaw_rate] (or (6,) for one state)"
            )
        kinematics = kinematics.reshape(-1, 6)
        if self.config.use_image and images is None:
            raise ConfigError(
                f"the policy looks at the camera: give (n, {', '.join(map(str, self.image_shape))}) uint8 images, "
                "got None"
            )
        images = np.zeros((len(kinematics), *self.image_shape), np.uint8) if images is None else np.asarray(images)
        if self.config.use_image:
            if images.shape[1:] != self.image_shape:
                raise ConfigError(f"images of shape {images.shape[1:]}; the policy takes {self.image_shape}")
            if images.dtype != np.uint8:
                raise ConfigError(
                    f"images of dtype {images.dtype}; the policy takes uint8 images (0..255) as the camera gives them"
                    " (floats in [0, 1]: (images * 255).round().astype(np.uint8))"
                )
            if len(images) != len(kinematics):
                raise ConfigError(f"{len(images)} images for {len(kinematics)} rows of kinematics; give one each")
        with torch.no_grad():
            out = self.network_(images_tensor(images), torch.as_tensor(kinematic_features(kinematics, self.config)))
        return action_to_wheel(np.clip(out.double().numpy(), -1.0, 1.0))

    def controller(self):
        """The policy as a rollout controller (:func:`mindmeld_lfd.sim.rollout.rollout`)."""

        def act(seen: ControlInput, t: int) -> np.ndarray:
            if self.config.use_image and seen.image is None:
                raise ConfigError("the policy looks at the camera; roll it out with a camera")
            return self.predict(seen.image, seen.kinematics)

        return act

    # ------------------------------------------------------------ files
    def save(self, directory) -> Path:
        """Write ``config.json`` and ``weights.pt`` (state dict) into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = {
            "format_version": FORMAT_VERSION,
            "config": self.config.to_dict(),
            "image_shape": list(self.image_shape),
            "rounds": self.rounds_,
            "losses": self.losses_,
        }
        (directory / CONFIG_FILE).write_text(json.dumps(meta, indent=2) + "\n")
        torch.save(self.network_.state_dict(), directory / WEIGHTS_FILE)
        return directory

    @classmethod
    def load(cls, directory) -> Policy:
        """A policy written by :meth:`save` (weights read with ``weights_only=True``)."""
        directory = Path(directory)
        config_path, weights_path = directory / CONFIG_FILE, directory / WEIGHTS_FILE
        if not config_path.is_file() or not weights_path.is_file():
            raise ModelError(f"{directory}: not a policy directory (needs {CONFIG_FILE} and {WEIGHTS_FILE})")
        try:
            meta = json.loads(config_path.read_text())
            if meta.get("format_version") != FORMAT_VERSION:
                raise ModelError(f"format_version {meta.get('format_version')!r}, this version reads {FORMAT_VERSION}")
            policy = cls(PolicyConfig.from_dict(meta["config"]), tuple(meta["image_shape"]))
            policy.rounds_ = int(meta["rounds"])
            policy.losses_ = [float(v) for v in meta["losses"]]
            state = torch.load(weights_path, weights_only=True)
            policy.network_.load_state_dict(state)
        except ModelError as exc:
            raise ModelError(f"{config_path}: {exc}") from exc
        except (KeyError, TypeError, ValueError, RuntimeError, EOFError, pickle.UnpicklingError) as exc:
            raise ModelError(f"{directory}: cannot read the policy ({type(exc).__name__}: {exc})") from exc
        policy.network_.eval()
        return policy
