"""The calibration trials as MIND MELD sees them: read from the study store as a dataset, and MIND MELD's
corrections of them written back (MIND MELD Alg. 1 lines 5-8, the labels H1 compares).

* :func:`calibration_dataset`: the calibration trials of some participants in the exchange format
  (practice tasks dropped), what MIND MELD trains on (the calibration group) and embeds (a test participant).
* :func:`study_dataset`: the same from the store alone (the practice tasks named by the study's config), the file
  ``mindmeld-lfd study dataset`` writes for ``mindmeld-lfd train``: how a lab trains MIND MELD on its own people.
* :func:`round_dataset`: one round of a Reciprocal study the same way (``study dataset --round K``), for ``coach``.
* :func:`record_training_embeddings`: the embeddings ``w^(p)`` MIND MELD learned for the calibration group, in
  the store (source ``training``) beside the test participants' inferred ones (source ``calibration``), so H2
  pools all participants as the paper did (r(116)).
* :func:`record_calibration_corrections`: once a participant's embedding ``w^(p)`` is known, their corrected
  labels ``a_t + d_hat_t = a_t + f_theta(E(a_{t-Δ..t+Δ}), w^(p))`` on every non-practice calibration task, filled
  into the ``corrected`` tick column of those trials (:meth:`StudyStore.record_corrections`). For a
  calibration participant ``w^(p)`` is the embedding learned in training, for a test participant the one
  inferred from these same tasks; H1 (:mod:`mindmeld_lfd.analysis.labels`) then reads ``a``, ``o`` and
  ``a + d_hat`` from the store, for a simulated study and a study of people alike.
* :func:`record_mindmeld_derivations`: both, in that order, once MIND MELD is fitted or loaded (the simulated
  study's runner and the study app call it).
"""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import EmbeddingRecord, StudyStore
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.tasks.dataset import CalibrationDataset, from_frame

log = logging.getLogger(__name__)


def calibration_frame(store: StudyStore, study: str, task_set: CalibrationTaskSet, participants=None) -> pd.DataFrame:
    """The calibration trials of ``participants`` (default: all) in the exchange format, practice tasks dropped."""
    return _exchange_frame(_scored_ticks(store, study, task_set, participants))


def _scored_ticks(store: StudyStore, study: str, task_set: CalibrationTaskSet, participants=None) -> pd.DataFrame:
    """The store's calibration ticks of ``participants`` (default: all; only theirs are read) on the non-practice
    tasks."""
    chosen = None if participants is None else list(participants)
    ticks = store.ticks(study, participant=chosen, kind="calibration")
    practice = {t.name for t in task_set.practice_tasks}
    return ticks[~ticks["task"].isin(practice)]


def _exchange_frame(ticks: pd.DataFrame) -> pd.DataFrame:
    """Store ticks as the exchange format's columns (one label, its optimal)."""
    return pd.DataFrame(
        {
            "participant": ticks["participant"].astype(str).to_numpy(),
            "task": ticks["task"].astype(str).to_numpy(),
            "step": ticks["tick"].to_numpy(np.int64),
            "time": ticks["time"].to_numpy(float),
            "label_0": ticks["label"].to_numpy(float),
            "truth_0": ticks["optimal"].to_numpy(float),
        }
    )


def calibration_dataset(store, study, task_set, participants=None, what="calibration group") -> CalibrationDataset:
    """:func:`calibration_frame` as a validated :class:`CalibrationDataset` (a clear error when it is empty)."""
    return _dataset(calibration_frame(store, study, task_set, participants), study, what)


def stored_calibration_frame(ticks: pd.DataFrame, config: dict, participants=None) -> pd.DataFrame:
    """:func:`calibration_frame` from tables already read (the store's calibration ``ticks`` and the study's
    ``config``, whose ``practice_tasks`` are dropped): what ``study dataset`` writes and the calibration report
    measures, with no task set at hand."""
    practice = set((config or {}).get("practice_tasks") or ())
    ticks = ticks[~ticks["task"].isin(practice)]
    if participants is not None:
        ticks = ticks[ticks["participant"].isin(list(participants))]
    return _exchange_frame(ticks)


def study_dataset(
    store: StudyStore, study: str, everyone: bool = False, synthetic: bool | None = None, round_: int | None = None
) -> CalibrationDataset:
    """A MIND MELD study's stored calibration trials as the exchange-format dataset ``mindmeld-lfd train`` reads
    (``study dataset``): the complete calibration-group participants, whom the study app fits MIND MELD on
    (``everyone``: every participant with calibration trials), practice tasks dropped. ``synthetic``: only the
    bots (True), only the people (False), both (None). A Reciprocal study's rounds repeat the calibration tasks:
    ``round_`` K gives round K's (:func:`round_dataset`)."""
    record = store.study(study)
    if record.kind == "reciprocal":
        if round_ is None:
            raise ConfigError(
                f"study {study!r} is a Reciprocal study: its rounds repeat the calibration tasks; give --round K for "
                f"the labels of round K (1-{record.config.get('rounds', '?')})"
            )
        if everyone:
            raise ConfigError(
                "--all-participants is for a MIND MELD study; --round K takes everyone who finished round K"
            )
        return round_dataset(store, study, round_, synthetic)
    if round_ is not None:
        raise ConfigError(f"--round is for a Reciprocal study; study {study!r} is a {record.kind} study")
    if record.kind != "mindmeld":
        raise ConfigError(
            f"study {study!r} is a {record.kind} study; `study dataset` reads a MIND MELD study (the calibration "
            "protocol or the MIND MELD study) or a Reciprocal study's round (--round K)"
        )
    with store.snapshot():
        people = store.participants(study)
        ticks = store.ticks(study, kind="calibration")
    if synthetic is not None:
        kind = set(people.loc[people["synthetic"] == synthetic, "participant"])
        people, ticks = people[people["participant"].isin(kind)], ticks[ticks["participant"].isin(kind)]
    if everyone:
        chosen, what = sorted(set(ticks["participant"])), "participants"
    else:
        done = people[(people["group"] == "calibration") & (people["status"] == "complete")]
        chosen, what = sorted(done["participant"]), "complete calibration-group participants"
    if synthetic is not None:
        what = f"{what} among its {'bots' if synthetic else 'people'}"
    if not chosen:
        raise ConfigError(
            f"study {study!r} has no {what} yet"
            + ("" if everyone else " (--all-participants takes everyone with calibration trials)")
        )
    return _dataset(stored_calibration_frame(ticks, record.config, chosen), study, what)


def round_dataset(store: StudyStore, study: str, round_: int, synthetic: bool | None = None) -> CalibrationDataset:
    """Round ``round_`` of a Reciprocal study as an exchange-format dataset: the labels of every participant who
    finished that round (a stored round event: their embedding was re-estimated from these labels, Sec. III-C),
    practice tasks dropped; ``synthetic`` as in :func:`study_dataset`. ``mindmeld-lfd coach MODEL FILE`` then gives
    each one's epsilon and quartile of that round from the study's model and coach (not the message, which also
    depends on the person's condition and previous round)."""
    from mindmeld_lfd.store.rounds import rounds_table

    record = store.study(study)
    rounds = record.config.get("rounds")
    if isinstance(round_, bool) or not isinstance(round_, int) or round_ < 1 or (rounds and round_ > int(rounds)):
        raise ConfigError(f"--round {round_!r}: study {study!r} has rounds 1-{rounds or '?'}")
    with store.snapshot():
        people = store.participants(study)
        if synthetic is not None:
            people = people[people["synthetic"] == synthetic]
        events = store.events(study)
        events = events[events["participant"].isin(set(people["participant"]))]
        finished = rounds_table(events, store.embeddings(study))  # each one's current run: a reset run has none
        chosen = sorted(set(finished.loc[finished["round"] == round_, "participant"]))
        # only the chosen people's ticks are read and decoded (every round of theirs: the store reads by trial kind)
        ticks = store.ticks(study, participant=chosen, kind="calibration") if chosen else None
    what = f"participants who finished round {round_}" + (
        "" if synthetic is None else f" among its {'bots' if synthetic else 'people'}"
    )
    if not chosen:
        raise ConfigError(f"study {study!r} has no {what} yet")
    ticks = ticks[ticks["iteration"] == round_]
    return _dataset(stored_calibration_frame(ticks, record.config, chosen), study, what)


def _dataset(frame: pd.DataFrame, study: str, what: str) -> CalibrationDataset:
    if frame.empty:
        raise ConfigError(f"study {study!r} has no calibration trials for the {what}")
    return from_frame(frame, f"study {study!r}, {what}")


def corrected_labels(model, dataset: CalibrationDataset, participant: str, w) -> dict[str, np.ndarray]:
    """Task -> MIND MELD's corrected labels ``a_t + d_hat_t`` (wheel degrees, one per tick) of ``participant``'s
    labels in ``dataset`` with embedding ``w``."""
    table = dataset.table[dataset.table["participant"] == participant]
    return {
        str(task): model.correct(part[dataset.label_columns].to_numpy(float), w)[:, 0]
        for task, part in table.groupby("task", sort=True)
    }


def record_calibration_corrections(
    store: StudyStore, study: str, task_set: CalibrationTaskSet, model, embeddings: dict[str, np.ndarray]
) -> int:
    """Fill in the corrected labels of each participant's calibration trials with their embedding
    (``embeddings``: participant -> ``w^(p)``); return how many trials were filled (0 when all already were)."""
    ticks = _scored_ticks(store, study, task_set, embeddings)
    todo = sorted(set(ticks.loc[ticks["corrected"].isna(), "participant"]))
    if not todo:
        return 0
    frame = _exchange_frame(ticks[ticks["participant"].isin(todo)])
    dataset = _dataset(frame, study, "participants with an embedding")
    filled = 0
    for participant in dataset.participants:
        corrections = corrected_labels(model, dataset, participant, embeddings[participant])
        filled += store.record_corrections(study, participant, corrections)
    return filled


TRAINING_SOURCE = "training"
"""The embedding source of a calibration participant: ``w^(p)`` learned with the networks in MIND MELD's fit."""
EMBEDDING_SOURCES = ("calibration", TRAINING_SOURCE)
"""The sources of the embedding MIND MELD corrects a person's calibration labels with: inferred from their
calibration tasks (a test participant) or learned in training (a calibration participant)."""


def record_training_embeddings(store: StudyStore, study: str, model, participants) -> int:
    """Store the embedding ``model`` learned for each of ``participants`` it was trained on (source
    ``training``) unless already stored; return how many were added. H2 then pools them with the test
    participants' embeddings, as the paper pooled all 118. A participant reset since (pending again) is
    skipped with a warning: the store takes no embedding of one who has not begun."""
    stored = store.embeddings(study)
    have = set(stored.loc[stored["source"] == TRAINING_SOURCE, "participant"])
    people = store.participants(study)
    begun = set(people.loc[people["status"].isin(["in_progress", "complete"]), "participant"])
    reset = [p for p in participants if p not in begun]
    if reset:
        log.warning(
            "study %s: no training embedding recorded for %s, trained on but not begun (reset since)",
            study,
            ", ".join(reset),
        )
    learned = model.embeddings_
    added = 0
    for participant in participants:
        if participant in learned and participant in begun and participant not in have:
            vector = tuple(np.asarray(learned[participant], float))
            store.record_embedding(study, EmbeddingRecord(participant, TRAINING_SOURCE, vector))
            added += 1
    return added


def record_mindmeld_derivations(
    store: StudyStore, study: str, task_set: CalibrationTaskSet, model, calibration_group, others=()
) -> int:
    """After MIND MELD is fitted or loaded: the learned embeddings of the ``calibration_group`` participants it was
    trained on (source ``training``), then the corrections of the calibration labels of those and of ``others``
    whose embedding is recorded and whose trials lack them; return how many trials were filled.

    All of it is read and written in one write transaction that no other server's derivations of the study run
    beside (``StudyStore.study_transaction``): what is read as stored is what the writes find,
    and a failure writes nothing."""
    with store.study_transaction(study):
        record_training_embeddings(store, study, model, calibration_group)
        embeddings = study_embeddings(store, study, [*calibration_group, *others])
        return record_calibration_corrections(store, study, task_set, model, embeddings)


def study_embeddings(store: StudyStore, study: str, participants) -> dict[str, np.ndarray]:
    """Participant -> the embedding recorded in the store from their calibration tasks or from training
    (:data:`EMBEDDING_SOURCES`); participants with neither are left out."""
    recorded = store.embeddings(study)
    recorded = recorded[recorded["source"].isin(EMBEDDING_SOURCES)]
    stored = {p: np.asarray(v, float) for p, v in zip(recorded["participant"], recorded["vector"], strict=True)}
    return {p: stored[p] for p in participants if p in stored}
