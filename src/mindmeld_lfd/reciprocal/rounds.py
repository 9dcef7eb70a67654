"""Rounds of calibration tasks with feedback between them (Reciprocal MIND MELD, Sec. III-C, IV-A).

In each round the teacher labels the calibration tasks; the person's embedding is
re-estimated from that round's labels alone (gradient inference, Alg. 1 lines 5-7,
and the amortised ``q_phi`` estimate beside it), ``epsilon`` is recomputed and the
robot's feedback (Table I) is given; the teacher hears it before the next round. No
feedback follows the last round.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.reciprocal.coach import Coach
from mindmeld_lfd.reciprocal.feedback import quartile_of
from mindmeld_lfd.tasks.dataset import from_frame
from mindmeld_lfd.teachers.population import check_seed, record_teacher

ROUND_COLUMNS = (
    "participant",
    "condition",
    "round",
    "epsilon_over_under",
    "epsilon_delay",
    "amortized_epsilon_over_under",
    "amortized_epsilon_delay",
    "w",
    "amortized_w",
    "quartile_over_under",
    "quartile_delay",
    "message",
    "true_log_gain",
    "true_delay",
    "dtw_over_under",
    "dtw_delay",
)


@dataclass(frozen=True)
class RoundsResult:
    """One row per round (:data:`ROUND_COLUMNS`) and the labels of every round (exchange format, with a
    ``round`` column)."""

    rounds: pd.DataFrame
    labels: pd.DataFrame


def run_rounds(
    teacher,
    participant: str,
    tasks,
    model,
    coach: Coach,
    condition: str,
    dimensions: str = "over_under",
    rounds: int = 4,
    seed: int = 0,
    measure_style: bool = True,
) -> RoundsResult:
    """``rounds`` rounds of ``tasks`` for one learning teacher (``hear(instructions)`` between rounds).

    ``teacher`` needs the optimal labels of ``tasks`` (its ``Truth``); ``true_*`` columns are read from
    ``teacher.style`` when it has one (synthetic people), else NaN.
    """
    if rounds < 1:
        raise ConfigError(f"rounds must be >= 1, got {rounds}")
    seed = check_seed(seed, "run_rounds seed")
    advisor = coach.advisor(condition, dimensions)
    rows, labels, previous = [], [], None
    for index in range(1, rounds + 1):
        style = getattr(teacher, "style", None)
        frame = record_teacher(teacher, participant, tasks, seed=seed * 1000 + index)
        dataset = from_frame(frame, f"{participant} round {index}")
        row, advice, previous = measure_round(
            dataset, participant, condition, index, rounds, model, coach, advisor, previous, measure_style, style
        )
        rows.append(row)
        labels.append(frame.assign(round=index))
        if advice is not None and hasattr(teacher, "hear"):
            teacher.hear(advice.instructions)
    return RoundsResult(pd.DataFrame(rows, columns=list(ROUND_COLUMNS)), pd.concat(labels, ignore_index=True))


def measure_round(
    dataset, participant, condition, index, rounds, model, coach: Coach, advisor, previous, measure_style=True,
    style=None,
):  # fmt: skip
    """Round ``index`` of ``rounds`` from its labels (``dataset``): ``(row, advice, spoken)``. ``row``: the round's
    :data:`ROUND_COLUMNS` (the embedding inferred from this round's labels alone, gradient and amortised, its
    ``epsilon``, quartiles, DTW measures when ``measure_style``, ``style``'s true log gain and delay when known);
    ``advice``: ``advisor``'s feedback (None after the last round); ``spoken``: the epsilon advised on (None along
    a dimension the labels show nothing about), the next round's ``previous``. The simulated study
    (:func:`run_rounds`) and the study with people (:mod:`mindmeld_lfd.study.reciprocal_person`) both measure a
    round here."""
    edges = coach.advisor("none", "both").edges_  # the person's quartiles along both dimensions, spoken of or not
    embedding = model.embed(dataset)
    amortized = model.embed_amortized(dataset)
    epsilon = coach.epsilon(embedding.w)
    amortized_epsilon = coach.epsilon(amortized.w)
    dtw = _dtw(dataset) if measure_style else (np.nan, np.nan)
    # a dimension the round's own labels show nothing about (labels that never move: no timing) is not advised
    measured = {"over_under": dtw[0], "delay": dtw[1]}
    spoken = {d: None if measure_style and not np.isfinite(measured[d]) else e for d, e in epsilon.items()}
    advice = advisor.advise(spoken, previous) if index < rounds else None
    row = {
        "participant": participant,
        "condition": condition,
        "round": index,
        "epsilon_over_under": epsilon["over_under"],
        "epsilon_delay": epsilon["delay"],
        "amortized_epsilon_over_under": amortized_epsilon["over_under"],
        "amortized_epsilon_delay": amortized_epsilon["delay"],
        "w": embedding.w.tolist(),
        "amortized_w": amortized.w.tolist(),
        "quartile_over_under": quartile_of(epsilon["over_under"], edges["over_under"]),
        "quartile_delay": quartile_of(epsilon["delay"], edges["delay"]),
        "message": None if advice is None else advice.message,
        "true_log_gain": np.nan if style is None else style.log_gain,
        "true_delay": np.nan if style is None else style.delay,
        "dtw_over_under": dtw[0],
        "dtw_delay": dtw[1],
    }
    return row, advice, spoken


def _dtw(dataset) -> tuple[float, float]:
    from mindmeld_lfd.style.participants import measure_dataset

    measured = measure_dataset(dataset)
    return float(measured["over_under"].iloc[0]), float(measured["delay"].iloc[0])
