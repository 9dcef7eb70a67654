"""A person's style over their rollouts, and the style table of an exchange-format dataset.

The per-rollout measures (:func:`mindmeld_lfd.style.measures.measure_task`; that
module's docstring has the formulas) become one over/under and one delay per person.

Per person (:func:`aggregate_tasks`): the weighted median over rollouts of each
measure, with weight ``sum_k o_{j_k}^2`` (signal energy) for over/under and
``sum_k w_k`` (timing information) for delay. The median keeps one rollout
where the alignment failed (a long lapse, a rollout with almost no steering)
from moving the person's value; the weights keep near-flat rollouts from
counting like informative ones. Rollouts whose optimal labels have an rms
below ``min_signal`` carry no information and are skipped; by default that
threshold is relative (``min_signal_fraction`` of the dataset's median rms
optimal label), so the measures work in any unit (wheel degrees, radians, ...).

:attr:`ParticipantStyle.note` says why a person's measure is NaN (what is missing,
then each rollout's reason, :attr:`~mindmeld_lfd.style.measures.TaskStyle.note`, and
how many rollouts gave it); :func:`measure_dataset` collects the participants' notes
in ``attrs["notes"]`` (participant -> note).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError, DatasetError
from mindmeld_lfd.style.measures import StyleMeasureConfig, TaskStyle, measure_task_multi, rms


@dataclass(frozen=True)
class ParticipantStyle:
    """Style of one person over their rollouts."""

    participant: str
    over_under: float
    delay: float
    tasks: int
    note: str = ""
    """Why ``over_under`` and/or ``delay`` is NaN, e.g. ``"no delay: the labels never change, so they show no
    timing (16 of 16 tasks)"``; empty when both are measured."""


def weighted_median(values, weights) -> float:
    """The value at which the cumulative weight first reaches half (midpoint on an exact tie).

    Without a tie this is ``numpy.quantile(values, 0.5, weights=weights, method="inverted_cdf")``; kept as our
    own for the tie, where numpy returns the lower value: the midpoint is symmetric (the median of ``-x`` is
    minus the median of ``x``) and equals ``numpy.median`` for equal weights (tests/style/test_style_measures.py).
    """
    values, weights = np.asarray(values, dtype=float), np.asarray(weights, dtype=float)
    keep = np.isfinite(values) & (weights > 0)
    values, weights = values[keep], weights[keep]
    if values.size == 0:
        return float("nan")
    order = np.argsort(values, kind="stable")
    values, cumulative = values[order], np.cumsum(weights[order])
    half = cumulative[-1] / 2.0
    k = int(np.searchsorted(cumulative, half))
    if k > 0 and np.isclose(cumulative[k - 1], half):  # rounding put the tie just below half
        k -= 1
    if np.isclose(cumulative[k], half) and k + 1 < values.size:
        return float(0.5 * (values[k] + values[k + 1]))
    return float(values[k])


def aggregate_tasks(participant: str, task_styles: list[TaskStyle]) -> ParticipantStyle:
    """A person's style: weighted medians over their rollouts (module docstring)."""
    over_under = weighted_median([t.over_under for t in task_styles], [t.gain_weight for t in task_styles])
    delay = weighted_median([t.delay for t in task_styles], [t.delay_weight for t in task_styles])
    return ParticipantStyle(
        participant, over_under, delay, sum(t.informative for t in task_styles), _note(over_under, delay, task_styles)
    )


def _note(over_under: float, delay: float, task_styles: list[TaskStyle]) -> str:
    """Why a person's measure is NaN: what is missing, then each rollout's reason and how many rollouts gave it."""
    missing = [name for name, value in (("over_under", over_under), ("delay", delay)) if not np.isfinite(value)]
    if not missing:
        return ""
    n = len(task_styles)
    if n == 0:
        return f"no {' and '.join(missing)}: no tasks"
    reasons: dict[str, int] = {}
    for task in task_styles:
        reason = task.note or "measured"
        reasons[reason] = reasons.get(reason, 0) + 1
    of = f"of {n} task{'s' if n != 1 else ''}"
    return f"no {' and '.join(missing)}: " + "; ".join(f"{why} ({count} {of})" for why, count in reasons.items())


def measure_dataset(dataset, config: StyleMeasureConfig = StyleMeasureConfig()) -> pd.DataFrame:
    """One row per participant (``participant``, ``over_under``, ``delay``, ``tasks``) of an exchange-format dataset.

    ``dataset`` is a :class:`mindmeld_lfd.tasks.dataset.CalibrationDataset` with truth
    columns. Tasks without truth are left out, and so is a participant without any:
    the frame's ``attrs["without_truth"]`` names those participants and
    ``attrs["tasks_without_truth"]`` counts the tasks left out. A measure that cannot
    be taken is NaN and ``attrs["notes"]`` says why (participant -> note, only those
    with a NaN; :attr:`ParticipantStyle.note`); ``attrs["source"]`` is the dataset's
    source. ``dt`` of each rollout is the median difference of its ``time`` column.
    """
    if not dataset.truth_columns:
        raise DatasetError(
            f"{dataset.source}: no truth columns (truth_0..truth_{{k-1}}); style measures "
            f"compare labels with the optimal labels, so the dataset needs them"
        )
    if config.min_signal is None:
        scales = [rms(sequence.truth) for sequence in dataset.sequences() if sequence.truth is not None]
        if scales:
            config = replace(config, min_signal=config.min_signal_fraction * float(np.median(scales)))
    by_person: dict[str, list[TaskStyle]] = {}
    missing: list[str] = []
    for sequence in dataset.sequences():
        if sequence.truth is None:
            missing.append(sequence.participant)
            continue
        dt = float(np.median(np.diff(sequence.time))) if sequence.time.shape[0] > 1 else 1.0
        try:
            style = measure_task_multi(sequence.labels, sequence.truth, dt, config)
        except ConfigError as exc:  # say where in the file, not only what
            raise DatasetError(
                f"{dataset.source}: participant {sequence.participant!r}, task {sequence.task!r}: {exc}"
            ) from None
        by_person.setdefault(sequence.participant, []).append(style)
    if not by_person:
        raise DatasetError(
            f"{dataset.source}: truth columns are empty for every participant; style measures need the optimal labels"
        )
    rows = [aggregate_tasks(p, tasks) for p, tasks in sorted(by_person.items())]
    frame = pd.DataFrame(
        {
            "participant": [r.participant for r in rows],
            "over_under": [r.over_under for r in rows],
            "delay": [r.delay for r in rows],
            "tasks": [r.tasks for r in rows],
        }
    )
    frame.attrs["without_truth"] = sorted(set(missing) - set(by_person))
    frame.attrs["tasks_without_truth"] = len(missing)
    frame.attrs["notes"] = {r.participant: r.note for r in rows if r.note}
    frame.attrs["source"] = dataset.source
    return frame
