"""Tiny hand-made datasets and a tiny config for the MIND MELD tests (imported by basename)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mindmeld_lfd.meld import MindMeldConfig

GAINS = {"p_low": 0.5, "p_mid": 0.8, "p_one": 1.0, "p_high": 1.4, "p_top": 1.8}


def smooth_truth(task: int, steps: int, k: int) -> np.ndarray:
    t = np.arange(steps) * 0.1
    rng = np.random.default_rng(task)
    cols = [np.sin(t * rng.uniform(0.6, 1.6) + rng.uniform(0, 6)) * rng.uniform(0.5, 1.0) for _ in range(k)]
    return np.column_stack(cols)


def task_frame(person: str, task: int, labels: np.ndarray, truth: np.ndarray | None) -> pd.DataFrame:
    """One person's rows of one task, 0.1 s a step: ``labels`` (and ``truth`` unless None) are ``(steps, k)``."""
    steps = len(labels)
    frame = pd.DataFrame(
        {"participant": person, "task": f"task_{task:02d}", "step": np.arange(steps), "time": np.arange(steps) * 0.1}
    )
    for i in range(labels.shape[1]):
        frame[f"label_{i}"] = labels[:, i]
        if truth is not None:
            frame[f"truth_{i}"] = truth[:, i]
    return frame


def gain_frame(gains=GAINS, tasks=6, steps=40, k=1, truth=True) -> pd.DataFrame:
    """Participants whose labels are their gain times the optimal label (a pure-gain style)."""
    rows = []
    for person, gain in gains.items():
        for task in range(tasks):
            o = smooth_truth(task, steps, k)
            rows.append(task_frame(person, task, gain * o, o if truth else None))
    return pd.concat(rows, ignore_index=True)


def style_type_frame(tasks=6, steps=40) -> pd.DataFrame:
    """Participants of the toy data's kind: a gain times the optimal label, delayed by 3 steps, anticipated by 3
    steps or on time (edge values held). The three discrete types are not an affine family in any 2-D code."""
    rows = []
    people = {
        f"p_{kind}_{gain}": (shift, gain)
        for kind, shift in (("late", -3), ("early", 3), ("on", 0))
        for gain in (0.6, 1.0, 1.5)
    }
    for person, (shift, gain) in people.items():
        for task in range(tasks):
            o = smooth_truth(task, steps, 1)
            rows.append(task_frame(person, task, gain * o[np.clip(np.arange(steps) + shift, 0, steps - 1)], o))
    return pd.concat(rows, ignore_index=True)


TINY = MindMeldConfig(
    hidden_size=8,
    head_size=32,
    half_width=3,
    max_epochs=60,
    min_epochs=60,
    patience=60,
    batch_size=128,
    learning_rate=1e-2,
    embedding_learning_rate=5e-2,
    progress=False,
    seed=0,
    style_coupling="affine_residual",  # the tests of one fit use one coupling; "auto" has its own tests
    min_updates_per_epoch=0,  # exactly batch_size and max_epochs; the schedule has its own tests
    min_window_passes=0,
)
