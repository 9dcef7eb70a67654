"""The Parquet export and the status summary: the columns analysis relies on, and the values written."""

import json

import numpy as np
import pandas as pd
import pytest
from store_fixtures import CONFIG, STUDY, participant, study_record, trial

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import EmbeddingRecord, EventRecord, StudyStore, export_study, head_revision, status_summary

EXPORTED = [
    "all_trials",
    "embeddings",
    "events",
    "participants",
    "policies",
    "study",
    "surveys",
    "ticks",
    "trials",
]


@pytest.fixture
def store(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant(f"p0{i}") for i in (1, 2, 3)] + [participant("c01", "calibration")])
        for name in ("p01", "p02"):
            store.begin_participant(STUDY, name)
            store.record_trial(STUDY, trial(name, 0, kind="demonstration", condition="none", n=20))
            for condition in ("bc", "dagger"):
                for iteration in (1, 2, 3):
                    store.record_trial(STUDY, trial(name, iteration, kind="rollout", condition=condition, n=10))
                    store.record_trial(STUDY, trial(name, iteration, kind="evaluation", condition=condition, n=10))
            store.record_embedding(STUDY, EmbeddingRecord(name, "calibration", (0.125, -2 / 3)))
        store.record_event(STUDY, EventRecord("p01", "pause", trial("p01", 0).started_at, {"seconds": 12.5}))
        store.mark_complete(STUDY, "p01")
        yield store


def test_trials_parquet_has_one_row_per_evaluated_policy_per_iteration(store, tmp_path):
    paths = export_study(store, STUDY, tmp_path / "export")
    assert sorted(paths) == EXPORTED
    trials = pd.read_parquet(paths["trials"])
    assert list(trials.columns)[:7] == [
        "participant",
        "condition",
        "iteration",
        "goal_reached",
        "collided",
        "final_distance",
        "steps",
    ]
    assert len(trials) == 2 * 2 * 3  # participants x conditions x iterations, evaluations only
    assert trials[["participant", "condition", "iteration"]].values.tolist() == [
        [p, c, i] for p in ("p01", "p02") for c in ("bc", "dagger") for i in (1, 2, 3)
    ]
    row = trials.iloc[1]  # p01, bc, iteration 2 = trial("p01", 2)
    meant = trial("p01", 2)
    assert row["final_distance"] == meant.final_distance == 2 / 7 + 1 / 3
    assert (bool(row["goal_reached"]), bool(row["collided"]), row["steps"]) == (False, False, 10)
    assert trials["goal_reached"].sum() == 4 and trials["collided"].sum() == 4  # iterations 3 and 1
    assert trials["goal_reached"].dtype == bool and trials["iteration"].dtype == np.int64
    assert len(pd.read_parquet(paths["all_trials"])) == 2 * (1 + 2 * 2 * 3)


def test_the_other_tables_and_the_study_json(store, tmp_path):
    paths = export_study(store, STUDY, tmp_path / "export")
    participants = pd.read_parquet(paths["participants"])
    assert participants["participant"].tolist() == ["c01", "p01", "p02", "p03"]
    assert participants["status"].tolist() == ["pending", "complete", "in_progress", "pending"]
    assert participants["condition_order"].iloc[1] == "dagger,mindmeld,bc"
    ticks = pd.read_parquet(paths["ticks"])
    assert len(ticks) == 2 * (20 + 12 * 10)
    demonstration = ticks[(ticks["participant"] == "p02") & (ticks["kind"] == "demonstration")]
    assert np.array_equal(demonstration["heading"].to_numpy(), trial("p02", 0, n=20).ticks.heading)
    embeddings = pd.read_parquet(paths["embeddings"])
    assert [list(v) for v in embeddings["vector"]] == [[0.125, -2 / 3]] * 2
    events = pd.read_parquet(paths["events"])
    pause = events[events["kind"] == "pause"]
    assert json.loads(pause["payload"].iloc[0]) == {"seconds": 12.5}
    info = json.loads(paths["study"].read_text())
    assert info["config"] == CONFIG and info["seed"] == 7 and info["schema_revision"] == head_revision()
    assert info["tables"]["trials"] == {"file": "trials.parquet", "rows": 12}
    assert info["tables"]["ticks"]["rows"] == len(ticks)
    assert not list((tmp_path / "export").glob("*.partial"))


def test_export_refuses_a_file_as_folder_and_an_unknown_study(store, tmp_path):
    target = tmp_path / "taken"
    target.write_text("x")
    with pytest.raises(StoreError, match="export folder .*taken is a file; give a folder"):
        export_study(store, STUDY, target)
    with pytest.raises(StoreError, match="no study 'nope'"):
        export_study(store, "nope", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_status_summary_counts(store):
    summary = status_summary(store, STUDY)
    assert summary == store.status(STUDY)
    assert summary["participants"] == {
        "total": 4,
        "synthetic": 0,
        "pending": 2,
        "in_progress": 1,
        "complete": 1,
        "by_group": {
            "calibration": {"pending": 1, "in_progress": 0, "complete": 0},
            "test": {"pending": 1, "in_progress": 1, "complete": 1},
        },
        "by_condition": {
            "dagger,mindmeld,bc": {"pending": 1, "in_progress": 1, "complete": 1, "synthetic": 0},
            "none": {"pending": 1, "in_progress": 0, "complete": 0, "synthetic": 0},
        },
    }
    assert summary["trials"] == {"calibration": 0, "demonstration": 2, "rollout": 12, "evaluation": 12}
    # trial(name, i).goal_reached is i % 3 == 0: iteration 3 of each participant.
    assert summary["evaluations"] == {
        "bc": {"participants": 2, "trials": 6, "goal_reached": 2, "last_iteration": 3},
        "dagger": {"participants": 2, "trials": 6, "goal_reached": 2, "last_iteration": 3},
    }
    json.dumps(summary)  # plain JSON for `study status --json`
