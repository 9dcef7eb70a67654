"""An uncertainty-gated correction: ``a_t + g_t d_hat_t``, falling back toward the raw label ``a_t`` where
MIND MELD is asked about inputs its calibration tasks never showed it.

MIND MELD is meta-trained on windows ``a_{t-Δ..t+Δ}`` of calibration rollouts. A learner's rollouts can
be unlike them: a policy that crashes at once gives a sequence shorter than the window; a teacher at the
wheel's lock gives saturated labels whose intended size is unknown; a window can be far from every
calibration window. The gate ``g_t`` in [0, 1] is the product of three factors:

- **length** ``g_len``: 0 for a sequence of at most ``2Δ + 1`` steps, 1 from the shortest calibration
  sequence on, linear between;
- **saturation** ``g_sat``: ``saturated_gate`` where ``|a_t|`` is at the lock, else 1;
- **distance** ``g_dist``: the Mahalanobis distance ``m_t`` of the encoder's window code
  ``z_t = E_phi'(a_{t-Δ..t+Δ})`` from the calibration windows' codes, relative to its ``quantile`` on
  them, ``q``: 1 for ``m_t <= q``, falling linearly to 0 at ``m_t = falloff * q``.

``CorrectionGate(config).fit(model, calibration)`` learns ``q`` and the code statistics from the
calibration data the model was trained on; ``.gate(model, labels, states)`` gives ``g_t``,
``.correct(model, labels, w, states)`` the gated labels, clipped to the model's action range.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.meld.windows import make_windows, sequence_windows

LOCK_FRACTION = 0.999
"""A label within this fraction of the action range's end counts as saturated."""


@dataclass(frozen=True)
class GateConfig:
    """How far MIND MELD's correction is trusted off its calibration distribution."""

    quantile: float = 0.99
    """``q`` is this quantile of the calibration windows' code distances (inside it: the full correction)."""
    falloff: float = 2.0
    """The correction is gone at ``falloff * q``."""
    saturated_gate: float = 0.5
    """The gate where the label is at the lock (1: trust the correction there as anywhere)."""
    length_gate: bool = True
    """Shrink the correction of sequences shorter than the shortest calibration sequence."""
    max_windows: int = 20_000
    """Calibration windows used to fit the code statistics (a seeded sample when there are more)."""
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.quantile < 1.0:
            raise ConfigError(f"GateConfig.quantile must be in (0, 1), got {self.quantile!r}")
        if not self.falloff > 1.0:
            raise ConfigError(f"GateConfig.falloff must be > 1, got {self.falloff!r}")
        if not 0.0 <= self.saturated_gate <= 1.0:
            raise ConfigError(f"GateConfig.saturated_gate must be in [0, 1], got {self.saturated_gate!r}")
        if self.max_windows < 10:
            raise ConfigError(f"GateConfig.max_windows must be >= 10, got {self.max_windows!r}")

    def to_dict(self) -> dict:
        return asdict(self)


def window_codes(model, window: np.ndarray, mask: np.ndarray, states: np.ndarray | None) -> np.ndarray:
    """``(N, z)`` the encoder's codes ``z = E_phi'(window)`` of windows ``(N, 2Δ+1, k)`` (as ``correct`` sees them)."""
    torch.set_num_threads(model.config.num_threads)
    x = torch.as_tensor(np.asarray(window, float) / model.label_scale_, dtype=torch.float32)
    s = None
    if model.state_columns_:
        if states is None:
            raise ModelError(f"the model uses state features {model.state_columns_}; pass their values")
        s = torch.as_tensor(np.asarray(states, float) / model.state_scale_, dtype=torch.float32)
    with torch.no_grad():
        return model.network_.encoder(x, torch.as_tensor(mask), s).double().numpy()


def mahalanobis(codes: np.ndarray, mean: np.ndarray, precision: np.ndarray) -> np.ndarray:
    """``(N,)`` ``sqrt((z - mu)^T P (z - mu))`` for codes ``(N, z)``."""
    centred = codes - mean
    return np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", centred, precision, centred), 0.0))


def distance_gate(distance: np.ndarray, threshold: float, falloff: float) -> np.ndarray:
    """``g_dist``: 1 up to ``threshold``, linear to 0 at ``falloff * threshold``."""
    return np.clip((falloff * threshold - distance) / ((falloff - 1.0) * threshold), 0.0, 1.0)


def length_gate(length: int, half_width: int, shortest: int) -> float:
    """``g_len``: 0 for at most ``2Δ + 1`` steps, 1 from ``shortest`` on, linear between."""
    full = 2 * half_width + 1
    if length >= shortest:
        return 1.0
    if length <= full or shortest <= full:
        return 0.0 if length <= full else 1.0
    return float((length - full) / (shortest - full))


class CorrectionGate:
    """``CorrectionGate(config).fit(model, calibration)``; ``.gate``, ``.correct`` (module docstring)."""

    def __init__(self, config: GateConfig | None = None):
        self.config = config or GateConfig()

    def fit(self, model, calibration) -> CorrectionGate:
        """Code statistics and the distance threshold from the calibration dataset ``model`` was trained on."""
        if getattr(model, "network_", None) is None:
            raise ModelError("fit the MIND MELD model before its gate")
        cfg = self.config
        windows = make_windows(calibration, model.half_width_, model.state_columns_ or None)
        if len(windows) < 10:
            raise ConfigError(f"the gate needs at least 10 calibration windows, got {len(windows)}")
        rows = np.arange(len(windows))
        if len(rows) > cfg.max_windows:
            rows = np.sort(np.random.default_rng(cfg.seed).choice(rows, cfg.max_windows, replace=False))
        picked = windows.select(rows)
        codes = window_codes(model, picked.labels, picked.mask, picked.states if model.state_columns_ else None)
        self.mean_ = codes.mean(0)
        covariance = np.cov(codes, rowvar=False).reshape(codes.shape[1], codes.shape[1])
        ridge = 1e-6 * max(float(np.trace(covariance)) / len(covariance), 1e-12)
        self.precision_ = np.linalg.pinv(covariance + ridge * np.eye(len(covariance)))
        self.threshold_ = float(np.quantile(mahalanobis(codes, self.mean_, self.precision_), cfg.quantile))
        self.shortest_ = int(windows.length.min())
        self.half_width_ = int(model.half_width_)
        self.lock_ = (np.asarray(model.action_low_, float), np.asarray(model.action_high_, float))
        return self

    def _check(self) -> None:
        if not hasattr(self, "threshold_"):
            raise ModelError("fit the gate on the calibration data first (CorrectionGate(...).fit(model, dataset))")

    def distances(self, model, labels: np.ndarray, states: np.ndarray | None = None) -> np.ndarray:
        """``(T,)`` the Mahalanobis distance of each window's code from the calibration codes."""
        self._check()
        labels = np.asarray(labels, float).reshape(len(labels), -1)
        window, mask = sequence_windows(labels, self.half_width_)
        return mahalanobis(window_codes(model, window, mask, states), self.mean_, self.precision_)

    def gate(self, model, labels: np.ndarray, states: np.ndarray | None = None) -> np.ndarray:
        """``(T,)`` ``g_t = g_len g_sat g_dist`` for one sequence of labels ``(T, k)`` or ``(T,)``."""
        self._check()
        cfg = self.config
        labels = np.asarray(labels, float).reshape(len(labels), -1)
        if len(labels) == 0:
            return np.zeros(0)
        g = distance_gate(self.distances(model, labels, states), self.threshold_, cfg.falloff)
        low, high = self.lock_
        span = high - low
        margin = (1.0 - LOCK_FRACTION) * span
        saturated = ((labels >= high - margin) | (labels <= low + margin)).any(1)
        g = g * np.where(saturated, cfg.saturated_gate, 1.0)
        if cfg.length_gate:
            g = g * length_gate(len(labels), self.half_width_, self.shortest_)
        return g

    def correct(self, model, labels: np.ndarray, w, states: np.ndarray | None = None) -> np.ndarray:
        """``a_t + g_t d_hat_t`` ``(T, k)``, clipped to the model's action range."""
        labels = np.asarray(labels, float).reshape(len(labels), -1)
        d_hat = model.predict_difference(labels, w, states)
        g = self.gate(model, labels, states)[:, None]
        return np.clip(labels + g * d_hat, model.action_low_, model.action_high_)
