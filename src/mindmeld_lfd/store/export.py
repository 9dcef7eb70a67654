"""Out of the study store: a summary of where a study stands, and its tables as Parquet files for analysis.

``export_study`` writes one folder per study (format version :data:`EXPORT_VERSION`)::

    trials.parquet        one row per evaluated policy per iteration (kind == "evaluation")
    all_trials.parquet    every trial of every kind
    participants.parquet  one row per participant (``synthetic``: a synthetic teacher, not a person)
    ticks.parquet         one row per tick of every trial
    embeddings.parquet, policies.parquet, events.parquet, surveys.parquet
    rounds.parquet        a Reciprocal study only (kind "reciprocal"), always: one row per participant and round
                          of each one's current run (``store.rounds.rounds_table`` with the participant's stored
                          ``condition``: cooperative, adversarial or no_feedback), empty before the first round
    study.json            the study's config, seed, code version, schema revision and the files above

All tables are read from one snapshot of the database. Each file is written under
a temporary name and renamed; ``study.json`` is written last, so a folder without it
is an export that did not finish.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store.records import GROUPS, PARTICIPANT_STATUSES, TRIAL_KINDS
from mindmeld_lfd.store.rounds import rounds_table

if TYPE_CHECKING:
    from mindmeld_lfd.store.store import StudyStore

EXPORT_VERSION = 1
STUDY_FILE = "study.json"
EVALUATION_COLUMNS = (
    "participant",
    "condition",
    "iteration",
    "goal_reached",
    "collided",
    "final_distance",
    "steps",
    "duration",
    "task",
)
"""The columns of ``trials.parquet``, one row per evaluated policy per iteration."""
ROUNDS_TABLE = "rounds"
"""A Reciprocal study's table (``rounds.parquet``, :func:`~mindmeld_lfd.store.rounds.rounds_table`); a MIND MELD
study's export does not have it."""

NO_CONDITION = "none"
"""``status_summary``'s ``by_condition`` key of the participants with no condition order (the store's ``none``:
outside a condition; never a participant's stored condition, so never the Reciprocal study's None, ``no_feedback``)."""


def status_summary(store: StudyStore, study: str) -> dict:
    """Where ``study`` stands, as plain JSON-able counts.

    ``{"study", "kind", "participants": {"total", "synthetic", "pending", "in_progress", "complete",
    "by_group": {group: {status: n}}, "by_condition": {order: {status: n, "synthetic": n}}}, "trials": {kind: n},
    "evaluations": {condition: {"participants", "trials", "goal_reached", "last_iteration"}}}`` and, for a
    Reciprocal study (kind ``reciprocal``) only, ``"rounds"`` (:func:`round_counts`); ``synthetic``: how many of the
    participants are bots (``mindmeld-lfd bot``) or simulated teachers.

    ``by_group``: the groups the study's participants are in, in the order of
    :data:`~mindmeld_lfd.store.records.GROUPS`, not every group there is: a Reciprocal study has only test
    participants and a calibration-protocol study (``serve --protocol mindmeld-calibration``) only calibration ones,
    and the store does not know a study's protocol (it is a key of the study's config that the study layer reads),
    so the participants say which groups the study has; a MIND MELD study lists both once someone is in each (the
    study app's before its first test participant: calibration only), a study with nobody yet none.

    ``by_condition``: how the participants are spread over a between-subjects study's conditions, keyed by the
    stored ``condition_order`` as it is (comma-separated: ``"dagger,bc,mindmeld"`` in the MIND MELD study, one
    name such as ``"cooperative"`` or ``"no_feedback"`` in the Reciprocal study), sorted; the participants without
    one (the calibration group, the calibration protocol: an order is given at enrolment or never) under
    :data:`NO_CONDITION`, last. Only the orders someone has are listed.
    """
    with store.snapshot():
        record = store.study(study)
        participants = store.participants(study)
        trials = store.trials(study)
        if record.kind == "reciprocal":
            rounds = rounds_table(store.events(study), store.embeddings(study))
    by_status = participants["status"].value_counts()
    orders = participants["condition_order"].where(participants["condition_order"] != "", NO_CONDITION)
    keys = sorted(set(orders) - {NO_CONDITION}) + ([NO_CONDITION] if (orders == NO_CONDITION).any() else [])
    summary = {
        "study": record.name,
        "kind": record.kind,
        "participants": {
            "total": int(len(participants)),
            "synthetic": int(participants["synthetic"].sum()),
            **{status: int(by_status.get(status, 0)) for status in PARTICIPANT_STATUSES},
            "by_group": {
                group: {
                    status: int(((participants["group"] == group) & (participants["status"] == status)).sum())
                    for status in PARTICIPANT_STATUSES
                }
                for group in GROUPS
                if (participants["group"] == group).any()
            },
            "by_condition": {
                key: {
                    **{
                        status: int(((orders == key) & (participants["status"] == status)).sum())
                        for status in PARTICIPANT_STATUSES
                    },
                    "synthetic": int(((orders == key) & participants["synthetic"]).sum()),
                }
                for key in keys
            },
        },
        "trials": {kind: int((trials["kind"] == kind).sum()) for kind in TRIAL_KINDS},
        "evaluations": {},
    }
    evaluations = trials[trials["kind"] == "evaluation"]
    for condition, rows in evaluations.groupby("condition", sort=True):
        summary["evaluations"][condition] = {
            "participants": int(rows["participant"].nunique()),
            "trials": int(len(rows)),
            "goal_reached": int(rows["goal_reached"].sum()),
            "last_iteration": int(rows["iteration"].max()),
        }
    if record.kind == "reciprocal":  # its work is rounds, which are events, not trials
        summary["rounds"] = round_counts(rounds, participants)
    return summary


def round_counts(rounds, participants) -> dict:
    """A Reciprocal study's rounds per condition: ``{condition: {"participants", "rounds", "last_round"}}``, how
    many participants have finished a round, how many rounds they have finished in all and the highest round any of
    them reached (None before the first), of each participant's current run (``rounds``:
    :func:`~mindmeld_lfd.store.rounds.rounds_table`); keyed by the participants' stored condition (``cooperative``,
    ``adversarial``, ``no_feedback``) as ``by_condition`` is, every condition someone is in, sorted."""
    orders = participants["condition_order"].where(participants["condition_order"] != "", NO_CONDITION)
    condition = dict(zip(participants["participant"], orders, strict=True))
    done = rounds.assign(condition=[condition.get(p, NO_CONDITION) for p in rounds["participant"]])
    keys = set(orders) | set(done["condition"])
    counts = {}
    for key in sorted(keys - {NO_CONDITION}) + ([NO_CONDITION] if NO_CONDITION in keys else []):
        mine = done[done["condition"] == key]
        counts[key] = {
            "participants": int(mine["participant"].nunique()),
            "rounds": int(len(mine)),
            "last_round": int(mine["round"].max()) if len(mine) else None,
        }
    return counts


def export_study(store: StudyStore, study: str, out_dir: str | Path) -> dict[str, Path]:
    """Write ``study``'s tables as Parquet files and ``study.json`` into ``out_dir``; return the paths by table."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise StoreError(f"export folder {out} is a file; give a folder (it is created if missing)")
    with store.snapshot():
        record = store.study(study)
        all_trials = store.trials(study)
        tables = {
            "trials": all_trials.loc[all_trials["kind"] == "evaluation", list(EVALUATION_COLUMNS)].reset_index(
                drop=True
            ),
            "all_trials": all_trials,
            "participants": store.participants(study),
            "ticks": store.ticks(study),
            "embeddings": store.embeddings(study),
            "policies": store.policies(study),
            "events": store.events(study),
            "surveys": store.surveys(study),
        }
        if record.kind == "reciprocal":  # every export of a Reciprocal study has it, empty before the first round
            rounds = rounds_table(tables["events"], tables["embeddings"])
            people = tables["participants"]
            condition = dict(zip(people["participant"], people["condition_order"]))
            rounds.insert(1, "condition", [condition[p] for p in rounds["participant"]])  # no join needed
            tables[ROUNDS_TABLE] = rounds
    out.mkdir(parents=True, exist_ok=True)
    (out / STUDY_FILE).unlink(missing_ok=True)  # an export interrupted from here on has no study.json
    if ROUNDS_TABLE not in tables:  # a Reciprocal study's, left by an earlier export into this folder
        (out / f"{ROUNDS_TABLE}.parquet").unlink(missing_ok=True)
    paths = {}
    for name, frame in tables.items():
        path = out / f"{name}.parquet"
        partial = path.with_name(path.name + ".partial")
        frame.to_parquet(partial, index=False)
        os.replace(partial, path)
        paths[name] = path
    info = {
        "format": "mindmeld-lfd study export",
        "export_version": EXPORT_VERSION,
        "exported_at": datetime.now(UTC).isoformat(),
        "database": store.url,
        "schema_revision": store.revision,
        "study": record.name,
        "kind": record.kind,
        "seed": record.seed,
        "code_version": record.code_version,
        "created_at": record.created_at.isoformat(),
        "config": record.config,
        "tables": {name: {"file": path.name, "rows": int(len(tables[name]))} for name, path in paths.items()},
    }
    partial = out / (STUDY_FILE + ".partial")
    partial.write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
    os.replace(partial, out / STUDY_FILE)
    paths["study"] = out / STUDY_FILE
    return paths
