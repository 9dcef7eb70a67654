"""A tiny MIND MELD study written with the store API: seeded random outcomes, calibration ticks, embeddings.

Participants are synthetic teachers with a true style (gain, delay); their calibration labels are
``gain * o(t - delay)`` plus noise, MIND MELD's corrected labels lie closer to ``o``, and their
embedding is a noisy function of the style. Evaluations: per condition a goal probability and
a distance level (MIND MELD best), so the tests have something to find.
"""

from __future__ import annotations

import dataclasses
from datetime import UTC, datetime, timedelta

import numpy as np

from mindmeld_lfd.store import (
    EmbeddingRecord,
    EventRecord,
    ParticipantRecord,
    StudyRecord,
    StudyStore,
    SurveyResponse,
    TickSeries,
    TrialRecord,
)

STUDY = "mindmeld-study"
CONDITIONS = ("mindmeld", "dagger", "bc")
GOAL_PROBABILITY = {"mindmeld": 0.6, "dagger": 0.35, "bc": 0.25}
DISTANCE = {"mindmeld": 6.0, "dagger": 9.0, "bc": 11.0}
START = datetime(2026, 1, 1, tzinfo=UTC)


def _ticks(rng, gain: float, delay: float, n: int = 80, dt: float = 0.1) -> TickSeries:
    time = np.arange(n) * dt
    optimal = 300 * np.sin(time * 1.3) + 80 * np.sin(time * 3.1)
    label = gain * np.interp(time - delay, time, optimal) + rng.normal(0, 10, n)
    corrected = optimal + 0.4 * (label - optimal)
    zeros = np.zeros(n)
    return TickSeries(time, zeros, zeros, zeros, zeros, np.clip(label, -540, 540), label=np.clip(label, -540, 540),
                      optimal=optimal, corrected=corrected)  # fmt: skip


def _trial(participant, kind, condition, iteration, task, *, goal=False, distance=5.0, ticks=None) -> TrialRecord:
    return TrialRecord(participant, kind, condition, iteration, task, bool(goal), not goal and distance > 8,
                       float(distance), 100 if ticks is None else len(ticks), 10.0, START, START + timedelta(seconds=10),
                       ticks)  # fmt: skip


def write_study(
    path,
    *,
    seed: int = 0,
    n_test: int = 6,
    n_calibration: int = 3,
    iterations: int = 5,
    tasks: int = 2,
    conditions=CONDITIONS,
    surveys: bool = False,
    no_evaluations: tuple[str, ...] = (),
    half_surveys: tuple[str, ...] = (),
    extra_surveys=None,
    bots: tuple[str, ...] = (),
    people_study: bool = False,
    config: dict | None = None,
    calibration_derivations: bool = True,
) -> StudyStore:
    """Write the study into a new store at ``path`` and return the store (open).

    ``extra_surveys``: participant -> more :class:`SurveyResponse` rows (the study app's demographics, say), written
    before the participant is complete; the random draws are those of the study without them. ``people_study``: each
    participant gets a ``participant_link`` event, as the study app gives them; ``bots``: the participants stored as
    synthetic teachers (``mindmeld-lfd bot``'s), the others as people. ``config``: more keys of the study's stored
    config (the study app's ``meld_model``, say). ``calibration_derivations`` False: the calibration group gets no
    embedding and no corrected labels, as in a study app given ``--meld-model`` (same random draws)."""
    rng = np.random.default_rng(seed)
    store = StudyStore.create(path)
    stored = {"seed": seed, "iterations": iterations, **(config or {})}
    store.add_study(StudyRecord(STUDY, "mindmeld", stored, seed=seed))
    people = []
    for i in range(n_calibration + n_test):
        group = "calibration" if i < n_calibration else "test"
        order = tuple(np.roll(np.array(conditions), i)) if group == "test" else ()
        style = {"gain": float(np.exp(rng.normal(0, 0.3))), "delay": float(rng.uniform(-0.2, 0.4))}
        people.append(ParticipantRecord(f"p{i:02d}", group, order, style, synthetic=f"p{i:02d}" in bots))
    store.add_participants(STUDY, people)
    if people_study:
        for person in people:
            store.record_event(STUDY, EventRecord(person.participant, "participant_link", START, {"token_sha256": "0"}))
    for person in people:
        name, style = person.participant, person.true_style
        derived = calibration_derivations or person.group == "test"
        store.begin_participant(STUDY, name)
        for task in range(tasks):
            ticks = _ticks(rng, style["gain"], style["delay"])
            ticks = ticks if derived else dataclasses.replace(ticks, corrected=None)
            store.record_trial(STUDY, _trial(name, "calibration", "none", 0, f"task{task}", ticks=ticks))
        w = (np.log(style["gain"]) + rng.normal(0, 0.05), -style["delay"] + rng.normal(0, 0.05), rng.normal())
        if derived:
            store.record_embedding(STUDY, EmbeddingRecord(name, "calibration", w))
        if person.group == "test" and name not in no_evaluations:
            for condition in person.condition_order:
                for iteration in range(1, iterations + 1):
                    goal = rng.random() < GOAL_PROBABILITY[condition]
                    distance = 0.5 if goal else DISTANCE[condition] + rng.normal(0, 2.0) - 0.3 * iteration
                    store.record_trial(STUDY, _trial(name, "evaluation", condition, iteration, "test", goal=goal,
                                                     distance=max(distance, 0.1)))  # fmt: skip
        if person.group == "test" and name not in no_evaluations:
            _record_rollouts(
                store, name, person.condition_order, iterations, np.random.default_rng([seed, 1, int(name[1:])])
            )
        if surveys and person.group == "test":
            store.record_survey(STUDY, _survey_answers(rng, name, person.condition_order, half=name in half_surveys))
        if extra_surveys and extra_surveys.get(name):
            store.record_survey(STUDY, list(extra_surveys[name]))
        store.mark_complete(STUDY, name)
    return store


ROLLOUT_BIAS = {"dagger": 40.0, "mindmeld": -60.0}
"""The teacher's mean label error on the robot's rollouts by condition (MIND MELD's corrections halve it)."""


def _record_rollouts(store, name: str, conditions, iterations: int, rng) -> None:
    """DAgger and MIND MELD-DAgger rollouts (a separate generator, so the other draws stay as they were)."""
    for condition in (c for c in conditions if c in ROLLOUT_BIAS):
        for iteration in range(1, iterations + 1):
            n = 20 + iteration
            time = np.arange(n) * 0.1
            optimal = 400 * np.sin(time)
            label = optimal + ROLLOUT_BIAS[condition] + rng.normal(0, 20, n)
            corrected = optimal + 0.5 * (label - optimal) if condition == "mindmeld" else np.full(n, np.nan)
            zeros = np.zeros(n)
            ticks = TickSeries(
                time, zeros, zeros, zeros, zeros, label, label=label, optimal=optimal, corrected=corrected
            )
            store.record_trial(STUDY, _trial(name, "rollout", condition, iteration, "test", ticks=ticks))


def _survey_answers(rng, name: str, conditions, *, half: bool) -> list[SurveyResponse]:
    from mindmeld_lfd.analysis.questionnaires import instruments

    answers = []
    for instrument, spec in instruments().items():
        low, high = spec["response"]["min"], spec["response"]["max"]
        targets = [instrument] if spec["when"] == "before the study" else [f"{instrument}:{c}" for c in conditions]
        for target in targets:
            level = rng.uniform(low, high)
            for index, item in enumerate(spec["items"]):
                if half and index % 2:
                    continue
                raw = level if not item["reversed"] else low + high - level
                value = float(np.clip(round(raw + rng.normal(0, (high - low) / 10)), low, high))
                answers.append(SurveyResponse(name, target, item["id"], value))
    return answers


def reciprocal_tables(participants: dict, events: list[tuple[str, str, str]], rounds: int = 2):
    """A Reciprocal study's :class:`~mindmeld_lfd.analysis.study.StudyTables` with only participants and events (what
    its report reads): ``participants`` the participants frame's columns, ``events`` (participant, kind, JSON
    payload) rows; no trials, ticks, embeddings or surveys."""
    import pandas as pd

    from mindmeld_lfd.analysis.study import StudyTables

    empty = pd.DataFrame(columns=["participant"])
    return StudyTables(
        name="reciprocal-study",
        kind="reciprocal",
        seed=0,
        config={"dimensions": "over_under", "rounds": rounds},
        trials=empty,
        participants=pd.DataFrame(participants),
        embeddings=pd.DataFrame(columns=["participant", "source", "dimension", "vector"]),
        surveys=pd.DataFrame(columns=["participant", "instrument", "item", "response", "value"]),
        ticks=empty,
        events=pd.DataFrame(events, columns=["participant", "kind", "payload"]),
    )


def write_calibration_study(path, study: str = "mindmeld-calibration", complete: bool = True) -> None:
    """A calibration-protocol study (the study app's first protocol) at ``path``: 2 people (gains 1.4 and 0.7) and
    1 bot (gain 1.0), one 40-step task each, every participant linked; ``complete``: each marked complete."""
    time = np.arange(40) * 0.1
    optimal = 250 * np.sin(time)
    config = {"protocol": "mindmeld-calibration", "task_seed": 0, "tasks": ["task_01"], "practice_tasks": [],
              "steps": [40]}  # fmt: skip
    with StudyStore.create(path) as store:
        store.add_study(StudyRecord(study, "mindmeld", config, 0))
        for name, gain, bot in (("p001", 1.4, False), ("p002", 0.7, False), ("p003", 1.0, True)):
            store.add_participants(study, [ParticipantRecord(name, "calibration", synthetic=bot)])
            store.record_event(study, EventRecord(name, "participant_link", START, {}))
            store.begin_participant(study, name)
            label = gain * optimal
            ticks = TickSeries(time, 0 * time, 0 * time, 0 * time, 0 * time, label, label=label, optimal=optimal)
            store.record_trial(study, TrialRecord(name, "calibration", "none", 0, "task_01", False, False, 1.0, 40,
                                                  4.0, START, START, ticks))  # fmt: skip
            if complete:
                store.mark_complete(study, name)
