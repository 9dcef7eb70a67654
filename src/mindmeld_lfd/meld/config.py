"""MindMeldConfig: the hyper-parameters of MIND MELD, checked on construction and saved beside every model.

How the defaults were chosen, and what each option measured, is in ``docs/meld_defaults.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.meld.network import ENCODERS, NetworkShape

STYLE_COUPLINGS = ("mlp", "affine", "affine_residual", "quadratic")
"""The forms of f_theta; ``style_coupling`` also takes ``"auto"`` (chosen in :meth:`MindMeld.fit`)."""
SEMANTIC_WEIGHT = 10.0
"""``semantic_weight`` that ``mindmeld-lfd train --semantic`` uses."""
PRESETS = {
    "default": {},
    # MIND MELD's Eq. 2 and nothing else: an MLP over [z, w], L1 + lambda L2; no skip path, no bilinear or
    # affine coupling, no prior, no amortisation term, no virtual people, no post-hoc refinement or multistart
    "paper": {
        "style_coupling": "mlp",
        "interaction_rank": 0,
        "window_skip": False,
        "prior_weight": 0.0,
        "amortization_weight": 0.0,
        "residual_penalty": 0.0,
        "embedding_noise": 0.0,
        "virtual_people": 0,
        "semantic_weight": 0.0,
        "refine_embeddings": False,
        "embed_multistart": False,
    },
}
"""Named configurations: field -> value over the defaults (``mindmeld-lfd train --preset NAME``)."""


@dataclass(frozen=True)
class MindMeldConfig:
    """Hyper-parameters of MIND MELD (Alg. 1, Eq. 2 and Eq. 4)."""

    half_width: int | str = "auto"
    """Δ: the window is ``a_{t-Δ..t+Δ}`` (2Δ+1 steps); ``"auto"``: chosen by the fit from the lags of the
    training people, ``min(8, longest lag + 2)`` (:mod:`~mindmeld_lfd.meld.window_width`)."""
    embedding_dim: int = 2
    """Dimension of the personalized embedding ``w`` (2 so it can be plotted)."""
    hidden_size: int = 16
    """LSTM units per direction in E_phi' (channels of the 'conv' encoder)."""
    encoder: str = "lstm"
    """E_phi': 'lstm' (the paper's bidirectional LSTM over the window) or 'conv' (dilated 1-D convolutions over
    the same window, :class:`~mindmeld_lfd.meld.network.WindowEncoder`; cheaper, measured in docs/meld_defaults.md)."""
    head_size: int = 64
    """Hidden units of the two-layer MLPs f_theta and q_phi."""
    window_skip: bool = True
    """Append the (masked) window to ``z`` so f_theta has a linear path to the labels."""
    interaction_rank: int = 8
    """Rank of the bilinear style-by-window term of f_theta (0 = the paper's plain MLP over [z, w]); used only
    with ``style_coupling = "mlp"``."""
    style_coupling: str = "auto"
    """How the embedding enters f_theta: 'auto' (the default: pilot fits on the held-out tasks choose between
    'affine_residual' and 'mlp', :mod:`mindmeld_lfd.meld.selection`), 'mlp' (an MLP over [z, w] plus the
    bilinear term; the paper's plain MLP with ``interaction_rank = 0``), 'affine' (``d_hat = b(z) + B(z) w``,
    MLPs of the encoding), 'affine_residual' (affine plus a small penalised MLP residual in ``(z, w)``) or
    'quadratic' (``b(z) + B(z) [w, w_i w_j]``)."""
    residual_penalty: float = 0.1
    """With ``style_coupling = 'affine_residual'``: weight, relative to L2, of ``mean r^2`` of the residual term
    (``correction_weight * residual_penalty * mean r^2`` added to Eq. 2)."""
    use_states: bool = False
    """Concatenate the ``state_*`` features at ``t`` to the encoding."""
    correction_weight: float = 1000.0
    """λ of Eq. 2, the weight of L2 (correction) against L1 (embedding recreation)."""
    prior_weight: float = 0.0
    """Weight of the N(0, 1) prior on the training embeddings (``mean ||w||^2 / 2`` added to Eq. 2); 0 = the
    paper's loss (the prior only initialises ``w``)."""
    amortization_weight: float = 1.0
    """Weight of the term that trains q_phi as an inference network on calibration data: Gaussian NLL of the
    (detached) training embedding under ``q_phi(z, d)`` fed the true difference ``d = o - a`` (detached ``z``,
    so only q_phi learns from it). This is what :meth:`MindMeld.embed_amortized` uses; 0 = off."""
    semantic_weight: float = 0.0
    """Weight of the semantic loss of Reciprocal MIND MELD (Sec. III-A): MSE of a linear head predicting each
    training participant's DTW over/under and delay (standardized) from ``w``, added to Eq. 2; 0 = off."""
    learning_rate: float = 1e-2
    """Adam step size for the networks (the peak of the schedule)."""
    embedding_learning_rate: float = 0.2
    """Adam step size for the training embeddings (each sees only its own windows)."""
    batch_size: int = 1024
    lr_schedule: str = "warmup_cosine"
    """'plateau': halve both step sizes when the held-out L2 stalls; 'cosine': anneal both from their start
    value to 1 % of it over ``max_epochs`` (per batch); 'warmup_cosine': the same after a linear rise over the
    first ``warmup_epochs`` (:func:`~mindmeld_lfd.meld.training.step_size_factor`)."""
    warmup_epochs: float = 1.0
    """With ``lr_schedule = 'warmup_cosine'``: epochs over which both step sizes rise linearly to their value."""
    embedding_noise: float = 0.0
    """Standard deviation of Gaussian noise added to each training embedding in every training step before
    f_theta sees it (in units of the N(0, 1) prior; 0 = off): a person becomes a small cloud in the embedding
    space rather than a point."""
    virtual_people: int = 0
    """Virtual training participants per real one (0 = off): copies of each training person whose labels are
    shifted in time by up to ``virtual_shift`` seconds either way and scaled by a gain of up to
    ``exp(+-virtual_log_gain)`` (drawn once per copy), each with its own embedding, used in training only
    (:mod:`mindmeld_lfd.meld.virtual`). Multiplies the training time by ``1 + virtual_people``."""
    virtual_shift: float = 0.3
    """Largest time shift of a virtual person, seconds (rounded to whole steps of the data's median dt)."""
    virtual_log_gain: float = 0.3
    """Largest |log| of a virtual person's gain factor."""
    max_epochs: int = 30
    epoch_parts: int = 1
    """Each epoch trains on one of this many disjoint random parts of the training windows (a fresh seeded split
    every ``epoch_parts`` epochs, so every window is seen once per that many epochs; 1 = every window every
    epoch; :class:`~mindmeld_lfd.meld.training.EpochParts`). Windows of neighbouring steps overlap in all but one
    step; :meth:`schedule` counts the windows of one part. Halves the cost of an epoch at 2, but on the population
    benchmark it did not reach the quality of 1 (docs/meld_defaults.md)."""
    min_updates_per_epoch: int = 80
    """The batch is halved from ``batch_size`` (down to 128 windows) until an epoch over the training windows
    has at least this many optimizer steps, so a small data set gets as many updates per epoch as a large one;
    0 = always ``batch_size`` (:meth:`schedule`)."""
    min_window_passes: int = 2_700_000
    """When ``max_epochs`` epochs over the training windows come to fewer window passes than this, more epochs
    run (up to four times ``max_epochs``), so a small data set is trained about as long as a large one;
    0 = at most ``max_epochs`` (:meth:`schedule`)."""
    patience: int = 10
    """Stop after this many epochs without improvement of the (smoothed) held-out L2 (with ``epoch_parts`` > 1,
    this many passes over all training windows, as ``min_epochs`` and the plateau schedule's patience)."""
    stopping_window: int = 3
    """Early stopping watches the median of the held-out L2 of the last this many epochs, so one noisy epoch
    does not stop a run (1 = the raw curve; :class:`~mindmeld_lfd.meld.training.EarlyStopping`)."""
    validation_fraction: float = 0.15
    """Share of each participant's tasks held out for early stopping (at least one if they have two)."""
    min_epochs: int = 10
    """Early stopping never ends a run before this many epochs, and under a cosine schedule not before 3/4 of
    ``max_epochs`` either (:func:`~mindmeld_lfd.meld.training.earliest_stop`)."""
    label_scale: tuple[float, ...] | None = None
    """Divide labels by this (per dimension) inside the network; None = the std of labels and truth in the
    training data. For the driving domain give 540 (wheel / 540, the DESIGN convention)."""
    action_low: tuple[float, ...] | None = None
    """Lower bound of corrected labels (per dimension); None = the minimum of labels and truth in training."""
    action_high: tuple[float, ...] | None = None
    """Upper bound of corrected labels; None = the maximum of labels and truth in training."""
    refine_embeddings: bool = True
    """After meta-training, polish every training embedding with the networks frozen (L-BFGS on Eq. 4 over
    the person's training windows, from the learned value): the same optimum test-time inference reaches for
    new people, so training and new embeddings live on the same footing."""
    embed_steps: int = 60
    """L-BFGS iterations of test-time inference (Alg. 1 line 7)."""
    embed_multistart: bool = True
    """Also start test-time inference from the training embedding that fits best, keep the better optimum
    (guards against a local minimum next to the mean initialisation of Alg. 1 line 5)."""
    seed: int = 0
    num_threads: int = 1
    """torch threads (1 suits these small networks on a shared machine; docs/meld_defaults.md)."""
    parallel_pilot: bool = True
    """With ``style_coupling = "auto"``: the pilot fits of the later candidates run at the same time as the first
    one's, in forked processes (one core each), and the fit is bit for bit the sequential one's; False (or a
    platform that cannot fork, or other threads running) trains them one after the other
    (:mod:`~mindmeld_lfd.meld.selection`)."""
    progress: bool = True

    def __post_init__(self):
        for name, low in _INT_FIELDS.items():  # integers (numpy's too, not bool), cast to int for config.json
            value = getattr(self, name)
            if name == "half_width" and isinstance(value, str) and value == "auto":
                continue
            high = _INT_HIGH.get(name)
            right = f"an integer >= {low}" if high is None else f"an integer in {low}..{high}"
            if name == "half_width":
                right = f"'auto' or {right}"
            if not _is_int(value):
                raise ConfigError(f"MindMeldConfig.{name} = {value!r} ({type(value).__name__}) must be {right}")
            if value < low or (high is not None and value > high):
                raise ConfigError(f"MindMeldConfig.{name} = {value!r} is out of range; give {right}")
            object.__setattr__(self, name, int(value))
        for name in _FLOAT_FIELDS:
            value = getattr(self, name)
            if not _is_number(value):
                raise ConfigError(f"MindMeldConfig.{name} = {value!r} ({type(value).__name__}) must be a number")
        checks = [
            ("encoder", self.encoder in ENCODERS),
            ("correction_weight", self.correction_weight > 0),
            ("prior_weight", self.prior_weight >= 0),
            ("amortization_weight", self.amortization_weight >= 0),
            ("semantic_weight", self.semantic_weight >= 0),
            ("learning_rate", self.learning_rate > 0),
            ("embedding_learning_rate", self.embedding_learning_rate > 0),
            ("lr_schedule", self.lr_schedule in ("plateau", "cosine", "warmup_cosine")),
            ("warmup_epochs", self.warmup_epochs >= 0),
            ("embedding_noise", self.embedding_noise >= 0),
            ("virtual_shift", self.virtual_shift >= 0),
            ("virtual_log_gain", self.virtual_log_gain >= 0),
            ("validation_fraction", 0 <= self.validation_fraction < 1),
            ("style_coupling", self.style_coupling in (*STYLE_COUPLINGS, "auto")),
            ("residual_penalty", self.residual_penalty >= 0),
        ]
        for name, ok in checks:  # comparisons with NaN are False, so NaN is out of range too
            if not ok:
                raise ConfigError(f"MindMeldConfig.{name} = {getattr(self, name)!r} is out of range")
        for name in ("label_scale", "action_low", "action_high"):
            value = getattr(self, name)
            if value is not None:
                try:
                    value = tuple(float(v) for v in np.atleast_1d(value))
                except (TypeError, ValueError):
                    raise ConfigError(
                        f"MindMeldConfig.{name} = {value!r} must be a number or one number per label dimension"
                    ) from None
                if not all(math.isfinite(v) for v in value):
                    raise ConfigError(f"MindMeldConfig.{name} = {value} must be finite numbers")
                object.__setattr__(self, name, value)
        if self.label_scale is not None and min(self.label_scale) <= 0:
            raise ConfigError(f"MindMeldConfig.label_scale = {self.label_scale} must be positive")

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> MindMeldConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown MindMeldConfig field(s) {', '.join(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    @classmethod
    def preset(cls, name: str, **changes) -> MindMeldConfig:
        """The named preset of :data:`PRESETS` with ``changes`` on top."""
        if name not in PRESETS:
            raise ConfigError(f"unknown MindMeldConfig preset {name!r}; use one of {', '.join(PRESETS)}")
        return cls(**{**PRESETS[name], **changes})

    def replace(self, **changes) -> MindMeldConfig:
        return MindMeldConfig(**{**asdict(self), **changes})

    def schedule(self, n_train: int) -> tuple[int, int]:
        """``(batch size, max epochs)`` for ``n_train`` training windows, of which an epoch trains on one of
        ``epoch_parts`` parts: ``batch_size`` halved (not below 128) while an epoch would have fewer than
        ``min_updates_per_epoch`` steps, and ``max_epochs`` raised (up to four times) to reach
        ``min_window_passes``."""
        n_train = math.ceil(n_train / self.epoch_parts)
        batch = self.batch_size
        while batch > 128 and math.ceil(n_train / batch) < self.min_updates_per_epoch:
            batch = max(128, batch // 2)
        epochs = self.max_epochs
        if self.min_window_passes and n_train > 0:
            epochs = min(4 * self.max_epochs, max(epochs, math.ceil(self.min_window_passes / n_train)))
        return batch, epochs

    def network_shape(
        self, k: int, state_dim: int, style_coupling: str | None = None, half_width: int | None = None
    ) -> NetworkShape:
        """The shape of the networks for ``k`` label dimensions and ``state_dim`` state features (with
        ``style_coupling`` and ``half_width``, the ones chosen where the config says 'auto')."""
        coupling = style_coupling or self.style_coupling
        if coupling not in STYLE_COUPLINGS:
            raise ConfigError(f"style_coupling {coupling!r} has no network; give one of {', '.join(STYLE_COUPLINGS)}")
        width = self.half_width if half_width is None else half_width
        if not _is_int(width):
            raise ConfigError(f"half_width {width!r} has no network; give a number of steps")
        return NetworkShape(
            k=k,
            half_width=int(width),
            embedding_dim=self.embedding_dim,
            hidden_size=self.hidden_size,
            head_size=self.head_size,
            state_dim=state_dim,
            window_skip=self.window_skip,
            interaction_rank=self.interaction_rank,
            style_coupling=coupling,
            semantic_outputs=2 if self.semantic_weight > 0 else 0,
            encoder=self.encoder,
        )


_INT_FIELDS = {
    "half_width": 0,
    "embedding_dim": 1,
    "hidden_size": 1,
    "head_size": 1,
    "interaction_rank": 0,
    "batch_size": 1,
    "virtual_people": 0,
    "max_epochs": 1,
    "epoch_parts": 1,
    "min_updates_per_epoch": 0,
    "min_window_passes": 0,
    "patience": 1,
    "stopping_window": 1,
    "min_epochs": 0,
    "embed_steps": 1,
    "seed": 0,
    "num_threads": 1,
}
"""The integer fields of :class:`MindMeldConfig` and the least value of each."""
_INT_HIGH = {"seed": 2**64 - 1}
"""Largest values, where there is one (``seed``: numpy wants it >= 0, torch below 2**64)."""
_FLOAT_FIELDS = (
    "residual_penalty",
    "correction_weight",
    "prior_weight",
    "amortization_weight",
    "semantic_weight",
    "learning_rate",
    "embedding_learning_rate",
    "warmup_epochs",
    "embedding_noise",
    "virtual_shift",
    "virtual_log_gain",
    "validation_fraction",
)
"""The real-valued fields (integers accepted, bool and text not)."""


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
