"""Choosing the window by itself (``half_width = "auto"``, the default): Δ from the lags in the training data.

The encoder E_phi' sees ``a_{t-Δ..t+Δ}`` (the paper leaves Δ open). A person who reacts ``ℓ`` steps late gives
at ``t + ℓ`` the label the optimal one asked for at ``t``, so the window must reach at least ``|ℓ|`` steps each
way for the correction at ``t`` to be read off the labels; steps beyond the longest lag only cost: the bi-LSTM
runs every step of every window from a zero state (docs/meld_defaults.md, where the time goes).

With ``"auto"`` the fit measures each training person's lag and takes

    Δ = min(LARGEST, longest lag + MARGIN)

* a person's **lag** ``ℓ_p`` is the shift (in steps, ``|ℓ| <= LARGEST``) at which their labels correlate best
  with the optimal ones over all their tasks (:func:`person_lags`; positive: late). The DTW delay of
  :mod:`mindmeld_lfd.style.measures` estimates the same thing in seconds, at the cost of a DTW per task;
  a correlation per shift is a few array passes (0.3 s for 76 people x 16 tasks);
* ``MARGIN`` steps past the longest lag keep the motor lag's smoothing and the other side of the label in view
  (the authors' toy data: style shifts of 3 steps and a window of half-width 5);
* ``LARGEST`` (8, the fixed default before ``"auto"``) bounds it, so data with long lags (the simulated
  population: lags up to 8 steps) keep the window they had: ``"auto"`` only ever shortens it.

A fit with ``"auto"`` is the very model that ``half_width = Δ`` gives with the same seed (the choice draws
no random numbers). The choice is kept in :class:`WindowChoice`, saved with the model and printed by
``mindmeld-lfd train``; an explicit ``half_width`` skips it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.meld.windows import task_starts
from mindmeld_lfd.tasks.dataset import CalibrationDataset

AUTO = "auto"
LARGEST = 8
"""The longest half-width ``"auto"`` chooses (steps): the fixed default before it."""
MARGIN = 2
"""Steps past the longest measured lag."""


@dataclass(frozen=True)
class WindowChoice:
    """What ``half_width = "auto"`` chose: the longest lag of a training person, the half-width, the rule."""

    longest_lag: int
    """``max_p |ℓ_p|`` in steps (``LARGEST`` means "at least")."""
    longest_lag_participant: str
    half_width: int
    largest: int = LARGEST
    margin: int = MARGIN

    def describe(self) -> str:
        return (
            f"window half-width {self.half_width} chosen from the lags of the training people (longest "
            f"{self.longest_lag} steps, {self.longest_lag_participant}; min({self.largest}, longest + "
            f"{self.margin}))"
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> WindowChoice:
        return cls(
            int(data["longest_lag"]),
            str(data["longest_lag_participant"]),
            int(data["half_width"]),
            int(data.get("largest", LARGEST)),
            int(data.get("margin", MARGIN)),
        )


def lag_correlations(
    labels: np.ndarray, truth: np.ndarray, group: np.ndarray, largest: int
) -> tuple[np.ndarray, np.ndarray]:
    """Pearson correlation, within each sequence, of the labels ``a_t`` with the optimal labels ``o_{t-ℓ}``
    for ``ℓ = -largest .. largest``, and the number of pairs it ran over: two ``(G, 2 largest + 1)`` arrays,
    the correlation averaged over the label columns (weighted by their pairs) and the pairs summed.

    ``labels`` and ``truth`` are ``(T, k)``, ``group`` ``(T,)`` names each step's sequence (0..G-1, contiguous
    runs). At each lag the correlation runs over the pairs ``(a_t, o_{t-ℓ})`` inside one sequence where both
    are finite; a column with fewer than 3 such pairs, or whose labels or optimal labels are constant over
    them, counts no pairs."""
    labels = np.asarray(labels, float).reshape(len(labels), -1)
    truth = np.asarray(truth, float).reshape(len(truth), -1)
    group = np.asarray(group, np.int64)
    groups = int(group.max()) + 1 if len(group) else 0
    weighted, pairs = np.zeros((groups, 2 * largest + 1)), np.zeros((groups, 2 * largest + 1))
    for i, lag in enumerate(range(-largest, largest + 1)):
        if abs(lag) >= len(labels):
            continue
        a = slice(max(lag, 0), len(labels) + min(lag, 0))  # a_t ...
        o = slice(max(-lag, 0), len(truth) - max(lag, 0))  # ... against o_(t-lag)
        same = group[a] == group[o]
        for j in range(labels.shape[1]):
            x, y = labels[a][same, j], truth[o][same, j]
            keep = np.isfinite(x) & np.isfinite(y)
            pair, x, y = group[a][same][keep], x[keep], y[keep]
            n, sx, sy, sxx, syy, sxy = (np.bincount(pair, v, groups) for v in (None, x, y, x * x, y * y, x * y))
            safe = np.maximum(n, 1)
            spread_x, spread_y = sxx - sx**2 / safe, syy - sy**2 / safe
            # a constant series leaves only rounding in its spread: relative to its raw sum, not the other's
            ok = (n >= 3) & (spread_x > 1e-9 * sxx) & (spread_y > 1e-9 * syy)
            r = np.divide(sxy - sx * sy / safe, np.sqrt(np.abs(spread_x * spread_y)), out=np.zeros(groups), where=ok)
            weighted[:, i] += np.where(ok, n * r, 0.0)
            pairs[:, i] += np.where(ok, n, 0.0)
    return np.divide(weighted, pairs, out=np.zeros_like(weighted), where=pairs > 0), pairs


def person_lags(dataset: CalibrationDataset, largest: int = LARGEST) -> dict[str, int]:
    """Each participant's lag ``ℓ_p`` (steps; positive = their labels come late): the shift with the highest
    correlation of labels and optimal labels over all their tasks (each task weighted by its pairs), or 0 when
    no shift correlates positively (constant labels, say)."""
    table = dataset.table
    change = task_starts(table)
    correlation, pairs = lag_correlations(
        table[dataset.label_columns].to_numpy(float),
        table[dataset.truth_columns].to_numpy(float),
        np.cumsum(change) - 1,
        largest,
    )
    names, person = np.unique(table["participant"].to_numpy(str)[change], return_inverse=True)
    weighted, counted = np.zeros((len(names), 2 * largest + 1)), np.zeros((len(names), 2 * largest + 1))
    np.add.at(weighted, person, correlation * pairs)
    np.add.at(counted, person, pairs)
    mean = np.divide(weighted, counted, out=np.zeros_like(weighted), where=counted > 0)
    return {str(name): int(np.argmax(r)) - largest if r.max() > 0 else 0 for name, r in zip(names, mean)}


def choose_half_width(dataset: CalibrationDataset, largest: int = LARGEST, margin: int = MARGIN) -> WindowChoice:
    """The module docstring's rule on the training people of ``dataset`` (which has optimal labels)."""
    lags = person_lags(dataset, largest)
    if not lags:
        raise DatasetError(f"{dataset.source}: no participants to measure lags on")
    participant = max(lags, key=lambda p: abs(lags[p]))  # the first such name, in sorted order
    longest = abs(lags[participant])
    return WindowChoice(longest, participant, min(largest, longest + margin), largest, margin)
