"""Windows of a person's labels, vectorized once: the input of the encoder E_phi'.

MIND MELD predicts the correction ``d_t`` at step ``t`` from the window
``a_{t-Δ..t+Δ}`` of the same person's labels on the same task. Every step of
every rollout is kept, edges included: a window that reaches past the start or
end of its task is padded and carries a mask (True = a real step), so the
encoder can ignore the padded slots. All windows of a dataset are strided views
of one padded array (no per-sample Python loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from mindmeld_lfd.tasks.dataset import CalibrationDataset


@dataclass(frozen=True)
class Windows:
    """All windows of a dataset, one row per (participant, task, step), in the dataset's sorted order.

    ``labels`` is ``(N, 2Δ+1, k)`` (padded slots hold 0), ``mask`` ``(N, 2Δ+1)``,
    ``centre`` ``(N, k)`` the label ``a_t`` itself, ``truth`` ``(N, k)`` the optimal
    label ``o_t`` (NaN where unknown), ``states`` ``(N, s)`` the state features at ``t``
    (``s`` may be 0), ``participant`` and ``task`` ``(N,)`` names, ``position`` the step's
    index within its task and ``length`` the task's number of steps.
    """

    labels: np.ndarray
    mask: np.ndarray
    centre: np.ndarray
    truth: np.ndarray
    states: np.ndarray
    participant: np.ndarray
    task: np.ndarray
    position: np.ndarray
    length: np.ndarray

    def __len__(self) -> int:
        return len(self.centre)

    @property
    def difference(self) -> np.ndarray:
        """``d_t = o_t - a_t`` (NaN where there is no truth)."""
        return self.truth - self.centre

    def select(self, rows: np.ndarray) -> Windows:
        return Windows(*(getattr(self, f)[rows] for f in self.__dataclass_fields__))


def _layout(lengths: np.ndarray, half_width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sequences of the given lengths laid end to end, each with ``Δ`` padding slots on either side (so that
    no window of one task reaches into the next): the slot of every real step ``(N,)``, whether each slot is
    a real step ``(P,)``, and ``P`` as a one-element array."""
    lengths = np.asarray(lengths, dtype=np.int64)
    padded = lengths + 2 * half_width
    starts = np.concatenate([[0], np.cumsum(padded)[:-1]]).astype(np.int64)
    slots = np.arange(int(lengths.sum())) + np.repeat(starts + half_width - np.cumsum(lengths) + lengths, lengths)
    size = max(int(padded.sum()), 2 * half_width + 1)  # no sequence at all: one window's slots, none real
    real = np.zeros(size, dtype=bool)
    real[slots] = True
    return slots, real, np.array([size])


def window_rows(lengths: np.ndarray, half_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(N, 2Δ+1)`` of every step's window into the padded layout, and the mask of real steps."""
    slots, real, (total,) = _layout(lengths, half_width)
    width = 2 * half_width + 1
    rows = sliding_window_view(np.arange(total), width)[slots - half_width]
    return rows, sliding_window_view(real, width)[slots - half_width]


def _windows(values: np.ndarray, lengths: np.ndarray, half_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows ``(N, 2Δ+1, k)`` (padded slots 0) and mask ``(N, 2Δ+1)`` of values ``(N, k)`` of consecutive
    sequences, as views of the padded layout (``numpy.lib.stride_tricks.sliding_window_view``)."""
    slots, real, (total,) = _layout(lengths, half_width)
    padded = np.zeros((total, values.shape[1]))
    padded[slots] = values
    width = 2 * half_width + 1
    start = slots - half_width
    windows = np.moveaxis(sliding_window_view(padded, width, axis=0)[start], -1, 1)  # (N, k, W) -> (N, W, k)
    mask = sliding_window_view(real, width)[start]
    return windows * mask[..., None], mask


def task_starts(table) -> np.ndarray:
    """``(N,)`` True at the first row of each (participant, task) of a dataset's table, which is sorted by
    participant, task, step, so each task is one contiguous run of rows."""
    key = table["participant"].to_numpy(str).astype(object) + "\x00" + table["task"].to_numpy(str).astype(object)
    change = np.ones(len(table), dtype=bool)
    change[1:] = key[1:] != key[:-1]
    return change


def make_windows(dataset: CalibrationDataset, half_width: int, state_columns: list[str] | None = None) -> Windows:
    """Every step of every (participant, task) of ``dataset`` as a centred window of half-width ``Δ``."""
    table = dataset.table
    starts = np.flatnonzero(task_starts(table))
    lengths = np.diff(np.append(starts, len(table)))
    labels = table[dataset.label_columns].to_numpy(np.float64)
    truth_cols = dataset.truth_columns
    truth = table[truth_cols].to_numpy(np.float64) if truth_cols else np.full_like(labels, np.nan)
    state_columns = list(state_columns or [])
    states = table[state_columns].to_numpy(np.float64) if state_columns else np.zeros((len(table), 0))
    windows, mask = _windows(labels, lengths, half_width)
    position = np.arange(len(table)) - np.repeat(starts, lengths)
    return Windows(
        labels=windows,
        mask=mask,
        centre=labels,
        truth=truth,
        states=states,
        participant=table["participant"].to_numpy(str),
        task=table["task"].to_numpy(str),
        position=position.astype(np.int64),
        length=np.repeat(lengths, lengths).astype(np.int64),
    )


def sequence_windows(labels: np.ndarray, half_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows ``(T, 2Δ+1, k)`` and mask of one sequence of labels ``(T, k)``."""
    labels = np.asarray(labels, dtype=np.float64)
    return _windows(labels, np.array([len(labels)]), half_width)
