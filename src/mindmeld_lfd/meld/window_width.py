"""Choosing the window by itself (``half_width = "auto"``, the default): Δ from the lags in the training data.

The encoder E_phi' sees ``a_{t-Δ..t+Δ}`` (the paper leaves Δ open). A person who reacts ``ℓ`` steps late gives
at ``t + ℓ`` the label the optimal one asked for at ``t``, so the window must reach at least ``|ℓ|`` steps each
way for the correction at ``t`` to be read off the labels; steps beyond the longest lag only cost: the bi-LSTM
runs every step of every window from a zero state (docs/meld_defaults.md, where the time goes).

With ``"auto"`` the fit measures each training person's lag and takes

    Δ = min(LARGEST, longest lag + MARGIN)

* a person's **lag** ``ℓ_p`` is the shift (in steps, ``|ℓ| <= LARGEST``) at which their labels correlate best
  with the optimal ones, the correlations of their tasks summed (:func:`person_lags`; positive: late);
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


def lag_correlations(labels: np.ndarray, truth: np.ndarray, group: np.ndarray, largest: int) -> np.ndarray:
    """Pearson correlation, within each sequence, of the labels ``a_t`` with the optimal labels ``o_{t-ℓ}``
    for ``ℓ = -largest .. largest``: ``(G, 2 largest + 1)``, summed over the label columns.

    ``labels`` and ``truth`` are ``(T, k)``, ``group`` ``(T,)`` names each step's sequence (0..G-1, contiguous
    runs). At each lag the correlation runs over the pairs ``(a_t, o_{t-ℓ})`` inside one sequence where both
    are finite (a sequence with fewer than 3 such pairs, or a constant one, contributes 0)."""
    labels = np.asarray(labels, float).reshape(len(labels), -1)
    truth = np.asarray(truth, float).reshape(len(truth), -1)
    group = np.asarray(group, np.int64)
    groups = int(group.max()) + 1 if len(group) else 0
    out = np.zeros((groups, 2 * largest + 1))
    for i, lag in enumerate(range(-largest, largest + 1)):
        a = slice(max(lag, 0), len(labels) + min(lag, 0))  # a_t ...
        o = slice(max(-lag, 0), len(truth) - max(lag, 0))  # ... against o_(t-lag)
        same = group[a] == group[o]
        for j in range(labels.shape[1]):
            x, y = labels[a][same, j], truth[o][same, j]
            keep = np.isfinite(x) & np.isfinite(y)
            pair, x, y = group[a][same][keep], x[keep], y[keep]
            n, sx, sy, sxx, syy, sxy = (np.bincount(pair, v, groups) for v in (None, x, y, x * x, y * y, x * y))
            safe = np.maximum(n, 1)
            covariance = sxy - sx * sy / safe
            spread = np.sqrt(np.maximum(sxx - sx**2 / safe, 0) * np.maximum(syy - sy**2 / safe, 0))
            ok = (n >= 3) & (spread > 1e-12 * np.maximum(sxx + syy, 1e-300))
            out[:, i] += np.divide(covariance, spread, out=np.zeros(groups), where=ok)
    return out


def person_lags(dataset: CalibrationDataset, largest: int = LARGEST) -> dict[str, int]:
    """Each participant's lag ``ℓ_p`` (steps; positive = their labels come late): the shift with the highest
    correlation of labels and optimal labels, summed over their tasks (0 when nothing correlates)."""
    table = dataset.table  # sorted by participant, task, step
    participant = table["participant"].to_numpy(str)
    key = participant.astype(object) + "\x00" + table["task"].to_numpy(str).astype(object)
    change = np.ones(len(table), dtype=bool)
    change[1:] = key[1:] != key[:-1]
    group = np.cumsum(change) - 1
    per_task = lag_correlations(
        table[dataset.label_columns].to_numpy(float), table[dataset.truth_columns].to_numpy(float), group, largest
    )
    names, person = np.unique(participant[change], return_inverse=True)
    totals = np.zeros((len(names), per_task.shape[1]))
    np.add.at(totals, person, per_task)
    return {
        str(name): int(np.argmax(total)) - largest if np.any(total != 0) else 0 for name, total in zip(names, totals)
    }


def choose_half_width(dataset: CalibrationDataset, largest: int = LARGEST, margin: int = MARGIN) -> WindowChoice:
    """The module docstring's rule on the training people of ``dataset`` (which has optimal labels)."""
    lags = person_lags(dataset, largest)
    participant = max(lags, key=lambda p: abs(lags[p]))  # the first such name, in sorted order
    longest = abs(lags[participant])
    return WindowChoice(longest, participant, min(largest, longest + margin), largest, margin)
