"""The simulated MIND MELD study end to end (tiny): the trials the store holds, the teacher factory, the summary."""

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

from mindmeld_lfd.cli import main
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.counterbalance import condition_orders
from mindmeld_lfd.study.mindmeld_study import expected_trials
from mindmeld_lfd.study.runner import run_study
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.study.summary import condition_summary
from mindmeld_lfd.study.teachers import participant_seed

FACTORY = """
import json
from pathlib import Path

from mindmeld_lfd.teachers import Population

LOG = Path(__file__).with_name("calls.jsonl")


def make(participant_id, seed):
    with LOG.open("a") as log:
        log.write(json.dumps([participant_id, seed]) + "\\n")
    return Population(1, seed).teacher(0)  # one synthetic person per seed; the runner gives it its truth
"""


def tiny_config(**overrides) -> StudyConfig:
    values = dict(
        calibration_participants=4,
        test_participants=2,
        iterations=2,
        seed=1,
        policy_epochs=1,
        policy_min_updates=10,
        meld_epochs=2,
        time_limit=3.0,
    )
    return StudyConfig(**{**values, **overrides})


@pytest.fixture(scope="module")
def study(tmp_path_factory, task_set):
    root = tmp_path_factory.mktemp("study")
    (root / "factory.py").write_text(FACTORY)
    config = tiny_config(teacher_factory=f"{root / 'factory.py'}:make")
    # two loky workers: the calibration group, then the test group on the same (reused) workers
    run_study(root / "out", config, workers=2, progress=False, tasks=task_set)
    return root, config, StudyStore.open(root / "out" / "study.db")


@pytest.mark.slow
def test_the_store_holds_exactly_the_expected_trials(study, task_set):
    _, config, store = study
    trials = store.trials(config.study)
    counts = trials["kind"].value_counts().to_dict()
    assert counts == expected_trials(config, len(task_set.tasks))
    assert counts == {"calibration": 96, "demonstration": 8, "rollout": 12, "evaluation": 16}
    key = ["participant", "kind", "condition", "iteration", "task"]
    assert not trials.duplicated(key).any()
    people = store.participants(config.study)
    assert (people["status"] == "complete").all() and len(people) == 6
    evaluations = trials[trials["kind"] == "evaluation"]
    for p in ("t001", "t002"):
        mine = evaluations[evaluations["participant"] == p]
        assert sorted(zip(mine["condition"], mine["iteration"])) == sorted(
            (c, n) for c in ("bc", "dagger", "mindmeld", "oracle") for n in (1, 2)
        )
        # the scene's drives are on test_1 and shorter than the time limit
        assert set(mine["task"]) == {"test_1"} and (mine["duration"] <= 3.0 + 1e-9).all()


@pytest.mark.slow
def test_conditions_run_in_the_counterbalanced_order_then_the_oracle(study):
    _, config, store = study
    people = store.participants(config.study).set_index("participant")
    orders = condition_orders(2, config.seed)
    trials = store.trials(config.study, kind="evaluation").sort_values("trial_id")
    for i, p in enumerate(("t001", "t002")):
        assert people.loc[p, "condition_order"] == ",".join(orders[i])
        ran = list(dict.fromkeys(trials.loc[trials["participant"] == p, "condition"]))
        assert ran == [*orders[i], "oracle"]


@pytest.mark.slow
def test_the_teacher_factory_is_called_once_for_every_participant(study):
    root, config, _ = study
    calls = [json.loads(line) for line in (root / "calls.jsonl").read_text().splitlines()]
    expected = [[f"c{i + 1:03d}", participant_seed(1, "calibration", i)] for i in range(4)]
    expected += [[f"t{i + 1:03d}", participant_seed(1, "test", i)] for i in range(2)]
    # and once more for c001 before the study starts: the runner checks the factory before writing anything
    assert sorted(calls) == sorted([*expected, expected[0]])  # two workers append in either order
    assert len({seed for _, seed in calls}) == 6


@pytest.mark.slow
def test_embeddings_policies_and_corrected_labels_are_stored(study):
    root, config, store = study
    embeddings = store.embeddings(config.study)
    sources = dict(zip(embeddings["participant"], embeddings["source"], strict=True))
    assert sources == {"t001": "calibration", "t002": "calibration", **{f"c00{i}": "training" for i in range(1, 5)}}
    from mindmeld_lfd.meld import MindMeld

    learned = MindMeld.load(root / "out" / "meld").embeddings_  # the calibration group's, as the fit learned them
    for _, row in embeddings[embeddings["source"] == "training"].iterrows():
        np.testing.assert_array_equal(row["vector"], learned[row["participant"]])
    policies = store.policies(config.study)
    assert len(policies) == 2 * 5  # pi_0 and the final policy of each of the four conditions
    for _, row in policies.iterrows():
        data = (root / "out" / row["path"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == row["sha256"]
    rollouts = store.ticks(config.study, kind="rollout")
    mindmeld = rollouts[rollouts["condition"] == "mindmeld"]
    dagger = rollouts[rollouts["condition"] == "dagger"]
    assert mindmeld["corrected"].notna().all() and dagger["corrected"].isna().all()
    # MIND MELD changed the teacher's labels; the teacher's labels and the optimal ones are kept beside
    assert np.abs(mindmeld["corrected"] - mindmeld["label"]).max() > 1.0
    assert rollouts["optimal"].notna().all()


@pytest.mark.slow
def test_summary_json_matches_the_evaluation_trials(study, capsys):
    root, config, store = study
    assert main(["study", "summary", str(root / "out"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["conditions"]) == {"bc", "dagger", "mindmeld", "oracle"}
    trials = store.trials(config.study, kind="evaluation")
    for condition, row in summary["conditions"].items():
        assert set(row) == {"participants", "goal_count_mean", "goal_rate_last", "final_distance_mean"}
        mine = trials[trials["condition"] == condition]
        assert row["participants"] == 2
        assert row["goal_count_mean"] == pytest.approx(mine["goal_reached"].sum() / 2)
        last = mine[mine["iteration"] == 2]
        assert row["goal_rate_last"] == pytest.approx(last["goal_reached"].mean())
        assert row["final_distance_mean"] == pytest.approx(mine["final_distance"].mean())


def test_summary_counts_goals_per_person_and_the_last_iteration():
    import pandas as pd

    trials = pd.DataFrame(
        {
            "kind": ["evaluation"] * 6,
            "participant": ["a", "a", "a", "b", "b", "b"],
            "condition": ["dagger"] * 6,
            "iteration": [1, 2, 3, 1, 2, 3],
            "goal_reached": [True, True, False, False, True, True],
            "final_distance": [0.0, 0.0, 6.0, 3.0, 0.0, 0.0],
        }
    )
    out = condition_summary(trials)["conditions"]
    assert out["dagger"] == {
        "participants": 2,
        "goal_count_mean": 2.0,
        "goal_rate_last": 0.5,
        "final_distance_mean": 1.5,
    }
    assert out["bc"]["participants"] == 0 and out["bc"]["goal_count_mean"] is None


def test_a_bad_teacher_factory_is_one_line_and_status_2(tmp_path, capsys):
    (tmp_path / "f.py").write_text("def other(pid, seed):\n    return None\n")
    for spec, message in ((f"{tmp_path / 'f.py'}:make", "has no function 'make'"), ("nofile.py:x", "is not a file")):
        code = main(["simulate", "mindmeld-study", "--out", str(tmp_path / "o"), "--teacher-factory", spec])
        assert code == 2
        assert message in capsys.readouterr().err
    assert not Path(tmp_path / "o" / "study.db").exists()


@pytest.mark.slow
def test_status_and_export_commands_read_the_study_folder(study, tmp_path, capsys):
    import pandas as pd

    root, _, _ = study
    assert main(["study", "status", str(root / "out")]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["participants"]["complete"] == 6
    assert status["trials"] == {"calibration": 96, "demonstration": 8, "rollout": 12, "evaluation": 16}
    assert main(["study", "export", str(root / "out"), "--out", str(tmp_path / "export")]) == 0
    trials = pd.read_parquet(tmp_path / "export" / "trials.parquet")
    assert len(trials) == 16
    assert {"participant", "condition", "iteration", "goal_reached", "collided", "final_distance", "steps"} <= set(
        trials.columns
    )
    assert len(pd.read_parquet(tmp_path / "export" / "participants.parquet")) == 6


@pytest.mark.slow
def test_every_participant_logs_its_cost_breakdown(study, capsys):
    from mindmeld_lfd.study.costs import SECTIONS, participant_costs

    root, config, store = study
    frame = participant_costs(store.events(config.study)).set_index("participant")
    assert sorted(frame.index) == ["c001", "c002", "c003", "c004", "t001", "t002"]
    wall = frame[[f"wall_{s}" for s in SECTIONS]]
    assert (wall.sum(axis=1) - frame["total_wall"]).abs().max() < 1e-3  # the sections add up to the total
    for p in ("t001", "t002"):
        row = frame.loc[p]
        # the test group trains policies, asks the oracle, drives, embeds / corrects and writes the store
        for s in ("policy_training", "oracle", "rollouts", "meld", "store", "calibration"):
            assert row[f"wall_{s}"] > 0 and row[f"cpu_{s}"] >= 0, (p, s)
        for s in ("policy_training", "rollouts", "meld", "store"):  # the oracle's labels may all be cached
            assert row[f"cpu_{s}"] > 0, (p, s)
    calibration = frame[frame["group"] == "calibration"]
    assert (calibration["wall_calibration"] > 0).all() and (calibration["wall_policy_training"] == 0).all()
    events = store.events(config.study)
    payload = json.loads(events[(events["kind"] == "cost") & (events["participant"] == "t001")]["payload"].iloc[-1])
    rounds = payload["rounds"]
    assert sorted((r["condition"], r["iteration"]) for r in rounds) == sorted(
        (c, n) for c in ("bc", "dagger", "mindmeld", "oracle") for n in (1, 2)
    )
    for condition in ("bc", "dagger", "mindmeld", "oracle"):
        first, second = (r for r in rounds if r["condition"] == condition)
        assert second["dataset_size"] == first["dataset_size"] + second["labels_added"]
    assert sum(r["policy_training_s"] for r in rounds) < payload["wall_s"]["policy_training"]  # + pi_0's fits
    assert all(r["meld_s"] > 0 for r in rounds if r["condition"] == "mindmeld")
    assert all(r["meld_s"] == 0 for r in rounds if r["condition"] != "mindmeld")
    # summary --json and status carry the means per group, and MIND MELD's training time
    assert main(["study", "summary", str(root / "out"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)["costs"]
    assert summary["groups"]["test"]["participants"] == 2
    assert summary["groups"]["test"]["wall_s"]["policy_training"] == pytest.approx(
        frame.loc[["t001", "t002"], "wall_policy_training"].mean(), abs=1e-3
    )
    assert summary["meld_fit"]["wall_s"] > 0 and summary["meld_fit"]["cpu_s"] > 0
    assert main(["study", "status", str(root / "out")]) == 0
    assert json.loads(capsys.readouterr().out)["costs"] == summary
    assert main(["study", "summary", str(root / "out")]) == 0
    assert "policy_training" in capsys.readouterr().out


@pytest.mark.slow
def test_the_ray_backend_gives_the_local_backends_results(study, tmp_path):
    pytest.importorskip("ray", reason="the [ray] extra is not installed (pip install 'mindmeld-lfd[ray]')")
    root, config, store = study
    (tmp_path / "factory.py").write_text(FACTORY)
    ray_config = tiny_config(teacher_factory=f"{tmp_path / 'factory.py'}:make")
    run_study(tmp_path / "out", ray_config, workers=2, progress=False, tasks=root / "out" / "tasks", backend="ray")
    other = StudyStore.open(tmp_path / "out" / "study.db")
    key = ["participant", "kind", "condition", "iteration", "task"]
    columns = [*key, "goal_reached", "collided", "final_distance", "steps"]
    local = store.trials(config.study)[columns].sort_values(key).reset_index(drop=True)
    remote = other.trials(config.study)[columns].sort_values(key).reset_index(drop=True)
    assert len(remote) == 132
    assert local.equals(remote)
    ticks = ["participant", "condition", "iteration", "tick", "label", "optimal", "corrected"]
    a = store.ticks(config.study, kind="rollout")[ticks].sort_values(ticks[:4]).reset_index(drop=True)
    b = other.ticks(config.study, kind="rollout")[ticks].sort_values(ticks[:4]).reset_index(drop=True)
    assert a.equals(b)
    # the Ray workers ran the test participants (processes other than this one) and logged their costs
    events = other.events(config.study)
    pids = {json.loads(p)["pid"] for p in events[events["kind"] == "cost"]["payload"]}
    assert len(pids) >= 1 and os.getpid() not in pids


def test_backend_ray_without_ray_is_one_line_and_status_2(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    code = main(["simulate", "mindmeld-study", "--out", str(tmp_path / "o"), "--backend", "ray"])
    assert code == 2
    assert "pip install 'mindmeld-lfd[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "o" / "study.db").exists()


@pytest.mark.slow
def test_the_correction_gate_option_moves_the_corrections_back_toward_the_teacher(study, tmp_path, task_set):
    root, config, plain_store = study
    # only iteration 1 is compared, so the gated study runs one iteration and leaves out oracle-DAgger (it runs
    # after the three conditions); the calibration group, the model and each test person's pi_0 are the plain ones
    gated_config = tiny_config(
        teacher_factory=config.teacher_factory, correction_gate=True, iterations=1, oracle_dagger=False
    )
    run_study(tmp_path / "gated", gated_config, workers=1, progress=False, tasks=task_set)
    gated_store = StudyStore.open(tmp_path / "gated" / "study.db")
    assert json.loads((tmp_path / "gated" / "config.json").read_text())["correction_gate"] is True

    def first_rollouts(store):  # iteration 1 rolls pi_0 out: the same states and teacher labels in both studies
        ticks = store.ticks(config.study, kind="rollout", condition="mindmeld")
        return ticks[ticks["iteration"] == 1].sort_values(["participant", "tick"]).reset_index(drop=True)

    plain, gated = first_rollouts(plain_store), first_rollouts(gated_store)
    np.testing.assert_array_equal(plain["label"], gated["label"])
    plain_shift = np.abs(plain["corrected"] - plain["label"])
    gated_shift = np.abs(gated["corrected"] - gated["label"])
    # a_t + g_t d_hat_t with g_t in [0, 1]: never further from a_t than the plain correction, and nearer overall
    assert (gated_shift <= plain_shift + 1e-6).all()
    assert gated_shift.sum() < 0.9 * plain_shift.sum()


def _calibration_corrections(store, config, task_set):
    ticks = store.ticks(config.study, kind="calibration")
    practice = ticks["task"].isin([t.name for t in task_set.practice_tasks])
    return ticks, practice


@pytest.mark.slow
def test_every_participants_calibration_labels_are_corrected_with_their_own_embedding(study, task_set):
    root, config, store = study
    from mindmeld_lfd.meld import MindMeld

    model = MindMeld.load(root / "out" / "meld")
    ticks, practice = _calibration_corrections(store, config, task_set)
    assert ticks.loc[~practice, "corrected"].notna().all() and ticks.loc[practice, "corrected"].isna().all()
    assert set(ticks["participant"]) == {"c001", "c002", "c003", "c004", "t001", "t002"}
    recorded = store.embeddings(config.study).set_index("participant")["vector"]
    for person, w in (("c002", model.embeddings_["c002"]), ("t001", np.asarray(recorded["t001"]))):
        mine = ticks[(ticks["participant"] == person) & ~practice]
        for _, part in mine.groupby("task"):
            expected = model.correct(part[["label"]].to_numpy(), w)[:, 0]
            np.testing.assert_allclose(part["corrected"].to_numpy(), expected, rtol=0, atol=1e-9)
    # the corrections are MIND MELD's: not the teacher's labels, and of a + d_hat with the person's own w
    other = model.correct(part[["label"]].to_numpy(), model.embeddings_["c001"])[:, 0]
    assert np.abs(other - part["corrected"].to_numpy()).max() > 1e-3
    assert np.abs(ticks.loc[~practice, "corrected"] - ticks.loc[~practice, "label"]).max() > 1.0


@pytest.mark.slow
def test_a_finished_study_without_corrections_gets_them_on_resume(study, tmp_path, task_set):
    """A study run before corrections were stored: rerunning the same command fills them in, the same values."""
    import shutil

    from sqlalchemy import select

    from mindmeld_lfd.store.schema import Participant, Trial, TrialTicks
    from mindmeld_lfd.store.ticks import decode_ticks, encode_ticks

    root, config, store = study
    shutil.copytree(root / "out", tmp_path / "out", ignore=shutil.ignore_patterns("policies"))
    before, _ = _calibration_corrections(store, config, task_set)
    old = StudyStore.open(tmp_path / "out" / "study.db")
    with old._write() as session:  # strip the corrected column, as a study of an earlier version stored it
        query = select(TrialTicks).join(Trial).join(Participant).where(Trial.kind == "calibration")
        for row in session.scalars(query):
            series = decode_ticks(row.data)
            row.data = encode_ticks(type(series)(**{**series.columns(), "corrected": None}))
            row.columns = ",".join(series.columns()).replace(",corrected", "")
    assert old.ticks(config.study, kind="calibration")["corrected"].isna().all()
    run_study(tmp_path / "out", config, workers=1, progress=False, tasks=task_set)
    after, _ = _calibration_corrections(StudyStore.open(tmp_path / "out" / "study.db"), config, task_set)
    np.testing.assert_array_equal(after["corrected"].to_numpy(), before["corrected"].to_numpy())


@pytest.mark.slow
def test_without_oracle_dagger_the_three_conditions_run_alone(study, tmp_path, task_set, capsys):
    root, config, full_store = study
    out = tmp_path / "no_oracle"
    assert main(["simulate", "mindmeld-study", "--out", str(out), "--participants", "4,2", "--iterations", "2",
                 "--seed", "1", "--policy-epochs", "1", "--policy-min-updates", "10", "--meld-epochs", "2",
                 "--time-limit", "3", "--teacher-factory", config.teacher_factory, "--no-oracle-dagger",
                 "--tasks", str(root / "out" / "tasks"), "--no-progress"]) == 0  # fmt: skip
    assert json.loads((out / "config.json").read_text())["oracle_dagger"] is False
    store = StudyStore.open(out / "study.db")
    trials = store.trials(config.study)
    lean = tiny_config(teacher_factory=config.teacher_factory, oracle_dagger=False)
    assert trials["kind"].value_counts().to_dict() == expected_trials(lean, len(task_set.tasks))
    assert expected_trials(lean, 16) == {"calibration": 96, "demonstration": 6, "rollout": 8, "evaluation": 12}
    assert "oracle" not in set(trials["condition"])
    # the three conditions are the full study's, outcome for outcome (the oracle ran after them there)
    full = full_store.trials(config.study, kind="evaluation")
    key = ["participant", "condition", "iteration", "goal_reached", "steps", "final_distance"]
    mine = trials[trials["kind"] == "evaluation"][key].reset_index(drop=True)
    theirs = full[full["condition"] != "oracle"][key].reset_index(drop=True)
    assert mine.equals(theirs)
    capsys.readouterr()
    assert main(["study", "summary", str(out), "--json"]) == 0
    conditions = json.loads(capsys.readouterr().out)["conditions"]
    assert conditions["oracle"]["participants"] == 0 and conditions["oracle"]["goal_count_mean"] is None
    assert all(conditions[c]["participants"] == 2 for c in ("bc", "dagger", "mindmeld"))
    assert main(["study", "summary", str(out)]) == 0  # the table has no row for a condition the study left out
    table = capsys.readouterr().out.split("\n\n")[0].splitlines()  # the costs follow after a blank line
    assert [line.split()[0] for line in table] == ["condition", "bc", "dagger", "mindmeld"]


def test_the_warm_trainable_option_reaches_every_participants_policy():
    config = tiny_config(warm_trainable="all")
    assert {config.policy_config(i).warm_trainable for i in range(3)} == {"all"}
    assert StudyConfig.from_dict(config.to_dict()) == config
    assert tiny_config().policy_config(0).warm_trainable == "last_conv"
    from mindmeld_lfd.errors import ConfigError

    with pytest.raises(ConfigError, match="warm_trainable"):
        tiny_config(warm_trainable="convs")


def test_a_bad_warm_trainable_is_one_line_and_status_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:  # argparse's own refusal of a choice
        main(["simulate", "mindmeld-study", "--out", str(tmp_path / "o"), "--warm-trainable", "convs"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--warm-trainable" in err and "last_conv" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("options", "says"),
    [
        (["--iterations", "0"], "--iterations must be an integer >= 1, got 0"),
        (["--policy-epochs", "0"], "--policy-epochs must be an integer >= 1, got 0"),
        (["--meld-epochs", "0"], "--meld-epochs must be an integer >= 1, got 0"),
        (["--policy-min-updates", "-1"], "--policy-min-updates must be an integer >= 0, got -1"),
        (["--time-limit", "-5"], "--time-limit must be > 0 seconds"),
    ],
)
def test_a_study_option_out_of_range_is_named_as_the_option_and_nothing_is_written(options, says, tmp_path, capsys):
    """A study with no iteration ran "complete" with no evaluation to report (it was accepted); each refusal
    names the option the user typed, not StudyConfig's field."""
    out = tmp_path / "o"
    assert main(["simulate", "mindmeld-study", "--out", str(out), *options]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err and "StudyConfig" not in err
    assert not out.exists()


def test_summary_of_a_store_holding_only_a_reciprocal_study_says_so(tmp_path, capsys):
    """It printed an empty bc / dagger / mindmeld / oracle table and exit status 0."""
    from mindmeld_lfd.store import StudyRecord

    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(StudyRecord("reciprocal-study", "reciprocal", {}, 0))
    before = (tmp_path / "study.db").read_bytes()
    assert main(["study", "summary", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'reciprocal-study'" in err and "is a reciprocal study" in err
    assert "mindmeld-lfd report" in err and (tmp_path / "study.db").read_bytes() == before


def test_summary_of_a_study_with_people_shows_no_oracle_row_or_compute_costs(tmp_path, capsys):
    """A study app's MIND MELD study (config without the simulated counts) listed an empty oracle-DAgger row and
    "costs: no participant has a cost event yet": neither exists for people."""
    from mindmeld_lfd.store import StudyRecord

    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(StudyRecord("people", "mindmeld", {"practice_seconds": 60.0, "iterations": 2}, 0))
    assert main(["study", "summary", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["condition", "bc", "dagger", "mindmeld"]
    assert main(["study", "summary", str(tmp_path), "--json"]) == 0  # the JSON keeps every condition's key
    assert json.loads(capsys.readouterr().out)["conditions"]["oracle"]["participants"] == 0


def test_summary_of_a_calibration_protocol_study_says_so(tmp_path, capsys, task_set):
    """It printed rows of bc / dagger / mindmeld with no people: the calibration protocol has no conditions."""
    from mindmeld_lfd.study import calibration

    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(calibration.study_record(task_set, "cal", 0))
    assert main(["study", "summary", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is a calibration-protocol study" in err and "mindmeld-lfd report" in err
