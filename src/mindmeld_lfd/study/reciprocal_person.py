"""The Reciprocal MIND MELD study for one person in the study app (or a bot over its socket), resumable.

The steps of :func:`mindmeld_lfd.reciprocal.rounds.run_rounds` -- each round the person labels the
calibration tasks, the embedding is inferred from that round's labels alone (``model.embed``), the
coach's ``epsilon`` (``coach.epsilon``) is recomputed and the robot's feedback of the person's
condition (``coach.advisor(condition).advise``, Table I) is given, none after the last round -- with
what a person adds around them: consent, demographics and prior experience first; the 4 practice
tasks once before round 1; the trust and fluency questionnaires (``jian_trust:roundK``,
``fluency:roundK``: Jian et al.'s scale and Hoffman's human-robot fluency) after each round;
workload, likeability and perceived intelligence (``nasa_tlx:CONDITION``, ``godspeed:CONDITION``) at
the end. The feedback is shown and spoken by the client (``speechSynthesis``) and logged as a
``feedback`` event with the round's epsilon.

Trials: kind ``calibration``, condition the person's (``cooperative``, ``adversarial``,
``no_feedback``), iteration = round (0 for the practice tasks). Each round, the last one included, is
measured and stored as the simulated study does it (:func:`~mindmeld_lfd.reciprocal.rounds.measure_round`,
:func:`~mindmeld_lfd.study.reciprocal_runner.round_events`, ``round_embeddings``): a ``reciprocal_round``
event (epsilon, quartiles, the message, the DTW measures of the round's labels) and the ``round K`` and
``round K amortized`` embeddings, which ``mindmeld-lfd report`` reads; the feedback comes from the same
measurement. **Resume**: the store is the journal; recorded trials are skipped, a round is recomputed from
its stored labels (the inference is deterministic) and its round event, embeddings and feedback (spoken then)
are written only if not yet stored since the participant's last ``begin``.
"""

from __future__ import annotations

import json
from dataclasses import replace
from datetime import UTC, datetime

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.reciprocal.rounds import ROUND_COLUMNS, measure_round
from mindmeld_lfd.store import EventRecord, ParticipantRecord, StudyRecord, StudyStore
from mindmeld_lfd.store.rounds import ROUND_EVENT
from mindmeld_lfd.study import calibration, surveys
from mindmeld_lfd.study.counterbalance import condition_orders
from mindmeld_lfd.study.person_study import Person, begin_person
from mindmeld_lfd.study.reciprocal_runner import STORE_CONDITIONS, round_embeddings, round_events
from mindmeld_lfd.tasks.dataset import from_frame, task_rows

PROTOCOL = "reciprocal-study"
STORE_CONDITION = STORE_CONDITIONS
"""The coach's condition names -> the store's."""
COACH_CONDITION = {v: k for k, v in STORE_CONDITION.items()}
ROUND_SURVEYS = ("jian_trust", "fluency")
FINAL_SURVEYS = ("nasa_tlx", "godspeed")
FEEDBACK_EVENT = "feedback"


def study_record(task_set, study: str, seed: int, rounds: int, dimensions: str, files: dict | None = None):
    """The study's record: the tasks, rounds and dimensions and ``files``, what the study app started it with (the
    model's and the coach's identity: :func:`mindmeld_lfd.web.study_records.people_files`)."""
    config = {
        **calibration.study_record(task_set, study, seed).config,
        "protocol": PROTOCOL,
        "rounds": rounds,
        "dimensions": dimensions,
        **(files or {}),
    }
    return StudyRecord(study, "reciprocal", config, seed)


def add_participants(store: StudyStore, study: str, seed: int, names: list[str]) -> None:
    """Between subjects: each new participant gets the next condition of a balanced sequence (blocks of six
    orders of the three conditions, shuffled by ``seed``; the first of each order)."""
    before = len(store.participants(study))
    orders = condition_orders(before + len(names), seed, tuple(STORE_CONDITION.values()))[before:]
    store.add_participants(study, [ParticipantRecord(n, "test", (o[0],)) for n, o in zip(names, orders)])


def round_frame(participant: str, tasks, labels: dict[str, np.ndarray]) -> pd.DataFrame:
    """One round's labels in the exchange format (as :func:`~mindmeld_lfd.teachers.population.record_teacher`)."""
    return pd.concat([task_rows(participant, t.name, t.rollout, labels[t.name]) for t in tasks], ignore_index=True)


class ReciprocalStudy:
    """What every participant's run shares: the store, tasks, the MIND MELD model and the coach. The study is
    in the store already (:func:`study_record`; the study app checks a restart's settings against it)."""

    def __init__(self, store, study, task_set, model, coach, seed=0, rounds=4, dimensions="over_under", item_set=None):
        if rounds < 2:
            raise ConfigError(f"--rounds must be >= 2 (feedback comes between rounds), got {rounds}")
        self.store, self.study, self.task_set, self.model, self.coach = store, study, task_set, model, coach
        self.seed, self.rounds, self.dimensions = seed, rounds, dimensions
        self.item_set = item_set
        """The questionnaires' instruments (a lab's item file); None: the package's."""

    @property
    def round_tasks(self):
        return [t for t in self.task_set.tasks if not t.practice]

    def expected_trials(self) -> int:
        return len(self.task_set.practice_tasks) + self.rounds * len(self.round_tasks)

    def _label(self, participant, condition, iteration, task, teacher, keys, person) -> None:
        if (condition, iteration, task.name) in keys:
            return
        started = datetime.now(UTC)
        labels = calibration.label_task(teacher, task, self.seed * 1000 + iteration)  # run_rounds' episode seeds
        record = calibration.trial_record(participant, task, labels, started, datetime.now(UTC))
        self.store.record_trial(self.study, replace(record, condition=condition, iteration=iteration))
        keys.add((condition, iteration, task.name))
        person.on_trial(task.name)

    def run(self, participant: str, person: Person) -> str:
        """Run (or resume) ``participant``; return its status at the end (``complete``)."""
        store, study = self.store, self.study
        record, status = begin_person(store, study, participant, person.respondent, self.item_set)
        if status == "complete":
            return status
        condition = record.condition_order[0]
        advisor = self.coach.advisor(COACH_CONDITION[condition], self.dimensions)
        trials = store.trials(study, participant=participant)
        keys = set(zip(trials["condition"], trials["iteration"], trials["task"]))
        spoken, measured = logged_rounds(store.events(study), participant, (FEEDBACK_EVENT, ROUND_EVENT))
        embeddings = store.embeddings(study)
        stored = set(embeddings.loc[embeddings["participant"] == participant, "source"])
        for task in self.task_set.practice_tasks:
            self._label(participant, condition, 0, task, person.teacher, keys, person)
        previous = None
        for k in range(1, self.rounds + 1):
            for task in self.round_tasks:
                self._label(participant, condition, k, task, person.teacher, keys, person)
            ticks = store.ticks(study, participant=participant, condition=condition)
            ticks = ticks[ticks["iteration"] == k]
            labels = {task: rows.sort_values("tick")["label"].to_numpy(float) for task, rows in ticks.groupby("task")}
            dataset = from_frame(round_frame(participant, self.round_tasks, labels), f"{participant} round {k}")
            # as the simulated study measures a round (the DTW measures too), so that the report reads both alike;
            # the stored round and the feedback come from this one measurement
            row, advice, advised = measure_round(
                dataset, participant, COACH_CONDITION[condition], k, self.rounds, self.model, self.coach, advisor,
                previous,
            )  # fmt: skip
            one = pd.DataFrame([row], columns=list(ROUND_COLUMNS))
            for embedding in round_embeddings(participant, one):  # resumed: those stored are not written again
                if embedding.source not in stored:
                    store.record_embedding(study, embedding)
                    stored.add(embedding.source)
            if k not in measured:
                store.record_event(study, round_events(participant, one)[0])
            if advice is not None and k not in spoken:
                payload = {
                    "round": k,
                    "message": advice.message,
                    "epsilon": {d: float(row[f"epsilon_{d}"]) for d in ("over_under", "delay")},
                }
                person.feedback(k, advice.message)
                store.record_event(study, EventRecord(participant, FEEDBACK_EVENT, datetime.now(UTC), payload))
            for base in ROUND_SURVEYS:
                surveys.ask(store, study, participant, person.respondent, f"{base}:round{k}", self.item_set)
            previous = advised
        for base in FINAL_SURVEYS:
            surveys.ask(store, study, participant, person.respondent, f"{base}:{condition}", self.item_set)
        store.mark_complete(study, participant)
        return "complete"


def logged_rounds(events: pd.DataFrame, participant: str, kinds) -> list[set[int]]:
    """Per event kind of ``kinds``: the rounds ``participant`` has an event of since its last ``begin`` (events
    survive a reset; those before the last begin belong to a run that was redone)."""
    mine = events[events["participant"] == participant].reset_index(drop=True)
    begins = mine.index[mine["kind"] == "begin"]
    if len(begins):
        mine = mine.iloc[begins[-1] + 1 :]
    return [{json.loads(p)["round"] for p in mine.loc[mine["kind"] == kind, "payload"]} for kind in kinds]
