"""The simulated Reciprocal MIND MELD study into the study store: ``DIR/study.db`` and ``DIR/config.json``.

What the store holds (the same tables as the MIND MELD study; no table of its own):

* the study (kind ``reciprocal``), its config with the coach's summary (``w*``, the boundary normals,
  the boundaries' Spearman on the calibration participants);
* one participant per person (group ``test``), ``condition_order`` = its one feedback condition
  (``cooperative``, ``adversarial``, ``no_feedback``: the store's name for the paper's None) and, for a
  built-in synthetic person, ``true_style`` (the style of round one and the learner's parameters);
* per round ``i`` and calibration task one trial (kind ``calibration``, condition as above, ``iteration = i``)
  with every tick's label ``a_t`` and optimal label ``o_t``;
* per round the re-estimated embedding (``embeddings``, source ``round i``, and ``round i amortized``);
* per round one event (kind :data:`~mindmeld_lfd.store.rounds.ROUND_EVENT`): ``epsilon`` per dimension
  (gradient and amortised), the quartile, the message the robot spoke (None after the last round and in None),
  the DTW measures of that round's labels and the synthetic person's true log gain and delay in that round
  (``store.rounds.rounds_table`` flattens them; the export's ``rounds.parquet``).

Participants are independent; with ``jobs > 1`` they are fanned out over processes and each one is
written, in the parent, as it finishes: begun, its trials, embeddings and events, marked complete.
A rerun with the same config skips the complete ones and redoes one that was cut off (every draw of a
person comes from the study seed and their index, so the redo is the same person); another config in
the same folder is refused.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

from mindmeld_lfd.errors import ConfigError, MindMeldError
from mindmeld_lfd.reciprocal.rounds import ROUND_COLUMNS
from mindmeld_lfd.store import (
    EmbeddingRecord,
    EventRecord,
    ParticipantRecord,
    StudyRecord,
    StudyStore,
)
from mindmeld_lfd.store.rounds import ROUND_EVENT
from mindmeld_lfd.study.calibration import trial_record
from mindmeld_lfd.study.reciprocal_study import (
    COMPARED_INSTEAD,
    STUDY,
    ReciprocalStudyConfig,
    assign_conditions,
    check_teacher_factory,
    input_identity,
    participant_name,
    run_participant,
    study_options,
    true_style,
)
from mindmeld_lfd.study.study_folder import kept_error, write_or_check_config

STORE_FILE = "study.db"
STORE_CONDITIONS = {"cooperative": "cooperative", "adversarial": "adversarial", "none": "no_feedback"}
"""The paper's condition -> the store's name for it (``none`` there means "outside any condition")."""
PAYLOAD_FIELDS = tuple(c for c in ROUND_COLUMNS if c not in ("participant", "condition", "w", "amortized_w"))
"""The fields of a round's event payload: a round's columns less who (the participant's own record) and the
embeddings (the ``embeddings`` table); a number is None where it is not known."""


def study_config(
    config: ReciprocalStudyConfig, coach, model_dir, tasks_dir, teacher_factory: str | None, inputs: dict | None = None
) -> dict:
    """The study's config as stored (``DIR/config.json`` and the store's study config)."""
    return {**study_options(config, model_dir, tasks_dir, teacher_factory, inputs), "coach": coach_summary(coach)}


def coach_summary(coach) -> dict:
    """The coach as a study's config stores it (the report reads its boundary Spearman and calibration size)."""
    return {
        "perfect_embedding": [float(v) for v in coach.perfect_embedding_],
        "predicted_correction": float(coach.predicted_correction_),
        "normals": {d: [float(v) for v in b.normal_] for d, b in coach.axes_.boundaries.items()},
        # diagnostics: None where Spearman is undefined (a constant style), which must not stop a study
        "boundary_spearman": {d: _number(v) for d, v in coach.axes_.spearman.items()},
        "boundary_signed_spearman": {d: _number(v) for d, v in coach.axes_.signed_spearman.items()},
        "labels_from": coach.labels_from_,
        "calibration_participants": len(next(iter(coach.calibration_epsilon_.values()))),
    }


def _not_plain_json(value, path: str = "config") -> str | None:
    """Where ``value`` holds something JSON cannot store exactly (NaN, infinity, a non-JSON type), as
    ``path.key[index] = value``; None when it is plain JSON data."""
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                return f"{path} has the key {key!r} (keys must be strings)"
            where = _not_plain_json(item, f"{path}.{key}")
            if where is not None:
                return where
        return None
    if isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            where = _not_plain_json(item, f"{path}[{index}]")
            if where is not None:
                return where
        return None
    if value is None or isinstance(value, (str, bool, int)):
        return None
    if isinstance(value, float):
        return None if math.isfinite(value) else f"{path} = {value!r} (give a finite number)"
    return f"{path} = {value!r} (a {type(value).__name__}, not a JSON value)"


def _number(value):
    value = None if value is None else float(value)
    return None if value is None or not math.isfinite(value) else value


def round_events(participant: str, rounds) -> list[EventRecord]:
    """One :data:`ROUND_EVENT` per row of a participant's rounds frame."""
    events = []
    for row in rounds.to_dict("records"):
        payload = {name: _number(row.get(name)) for name in PAYLOAD_FIELDS if name not in ("round", "message")}
        payload["round"] = int(row["round"])
        payload["message"] = row["message"] if isinstance(row["message"], str) else None
        for dimension in ("over_under", "delay"):
            quartile = row.get(f"quartile_{dimension}")
            payload[f"quartile_{dimension}"] = None if quartile is None else int(quartile)
        events.append(EventRecord(participant, ROUND_EVENT, datetime.now(UTC), payload))
    return events


def round_embeddings(participant: str, rounds) -> list[EmbeddingRecord]:
    """Two embeddings per row of a participant's rounds frame: ``round i`` (gradient) and ``round i amortized``."""
    records = []
    for row in rounds.itertuples(index=False):
        records.append(EmbeddingRecord(participant, f"round {row.round}", tuple(row.w)))
        records.append(EmbeddingRecord(participant, f"round {row.round} amortized", tuple(row.amortized_w)))
    return records


def record_participant(store: StudyStore, study: str, result, condition: str, tasks) -> None:
    """Write one finished participant: trials, embeddings and events, then mark it complete."""
    name = str(result.rounds["participant"].iloc[0])
    _, status = store.participant(study, name)
    store.begin_participant(study, name, reset=status == "in_progress")
    by_name = {t.name: t for t in tasks}
    for (round_index, task_name), part in result.labels.groupby(["round", "task"], sort=True):
        part = part.sort_values("step")
        now = datetime.now(UTC)
        trial = trial_record(name, by_name[task_name], part["label_0"].to_numpy(float), now, now)
        store.record_trial(study, replace(trial, condition=STORE_CONDITIONS[condition], iteration=int(round_index)))
    for embedding in round_embeddings(name, result.rounds):
        store.record_embedding(study, embedding)
    for event in round_events(name, result.rounds):
        store.record_event(study, event)
    store.mark_complete(study, name)


def run_reciprocal_study(
    directory,
    model,
    coach,
    tasks,
    config: ReciprocalStudyConfig,
    *,
    model_dir="",
    tasks_dir="",
    teacher_factory=None,
    teacher_factory_spec: str | None = None,
    jobs: int = 1,
    progress: bool = True,
) -> dict:
    """Run (or resume) the study into ``directory``; return the store's status summary at the end. ``progress``: a
    bar of the participants finished on stderr.

    ``teacher_factory``: a callable or its ``FILE.py:NAME``
    (:data:`~mindmeld_lfd.study.reciprocal_study.FACTORY_SIGNATURE`); given as ``FILE.py:NAME`` it is loaded in
    each process that runs people (``jobs > 1``) and is what the config stores when ``teacher_factory_spec`` is
    not given (its file's content in the config's ``inputs``: an edited file is refused on a resume). It is
    called once, for the first participant, before anything is written (:func:`check_teacher_factory`)."""
    from tqdm.auto import tqdm

    from mindmeld_lfd.store import status_summary

    # Everything is checked before the first file is written: a refused input leaves no folder behind, so the
    # corrected rerun into the same --out starts afresh instead of meeting a half-written study's config.
    tasks = list(tasks)
    if not tasks:
        raise ConfigError("the study needs at least one calibration task per round")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ConfigError(f"--jobs must be an integer >= 1, got {jobs!r}")
    if not isinstance(config, ReciprocalStudyConfig):
        raise ConfigError(f"the study needs a ReciprocalStudyConfig, got {type(config).__name__}")
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"--out {directory} is a file; give a folder (it is created if missing)")
    if teacher_factory_spec is None and isinstance(teacher_factory, str):
        teacher_factory_spec = teacher_factory
    inputs = input_identity(model_dir, tasks, teacher_factory=teacher_factory_spec)  # the factory file's content
    stored = study_config(config, coach, model_dir, tasks_dir, teacher_factory_spec, inputs)
    where = _not_plain_json(stored)
    if where is not None:
        raise ConfigError(f"the study's config is not plain JSON data: {where}")
    conditions = assign_conditions(config.participants, config.seed)
    builtin = teacher_factory is None
    people = [  # draws every built-in person, so one who cannot be drawn is refused here, not mid-study
        ParticipantRecord(
            participant_name(i),
            "test",
            (STORE_CONDITIONS[c],),
            true_style(i, config) if builtin else None,
            synthetic=True,
        )
        for i, c in enumerate(conditions)
    ]
    if not builtin:
        check_teacher_factory(teacher_factory, config, tasks)
    record = StudyRecord(STUDY, "reciprocal", json.loads(json.dumps(stored)), int(config.seed))
    directory.mkdir(parents=True, exist_ok=True)
    # a study begun before its inputs were recorded resumes as before (its folders compared as given)
    write_or_check_config(directory, stored, "reciprocal study", added={"inputs": inputs}, instead=COMPARED_INSTEAD)
    store = StudyStore.create(directory / STORE_FILE)
    try:
        store.add_study(record)
        store.add_participants(STUDY, people)
        complete = set(store.completed_participants(STUDY))
        todo = [i for i in range(config.participants) if participant_name(i) not in complete]
        args = [(i, model, coach, tasks, config, conditions[i], teacher_factory) for i in todo]
        bar = tqdm(  # on stderr, as the MIND MELD study's and the power simulation's
            total=config.participants, initial=config.participants - len(todo), desc="participants", unit="p",
            disable=not progress,
        )  # fmt: skip
        try:
            if jobs > 1 and len(args) > 1:
                from joblib import Parallel, delayed

                parallel = Parallel(n_jobs=min(jobs, len(args)), return_as="generator_unordered")
                for result in parallel(delayed(run_participant)(*a) for a in args):
                    record_participant(store, STUDY, result, str(result.rounds["condition"].iloc[0]), tasks)
                    bar.update()
            else:
                for a in args:
                    record_participant(store, STUDY, run_participant(*a), a[5], tasks)
                    bar.update()
        except MindMeldError as error:  # a user's mistake seen mid-study (the factory failed for a later person)
            raise kept_error(error, directory, "the people finished so far are kept") from error
        finally:
            bar.close()
        return status_summary(store, STUDY)
    finally:
        store.close()
