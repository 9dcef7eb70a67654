"""Kill-and-resume: a study run killed with SIGKILL mid-participant and rerun loses and duplicates nothing."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mindmeld_lfd
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.mindmeld_study import expected_trials
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.tasks.io import write_task_set

ARGS = [
    "--participants", "2,2", "--iterations", "1", "--seed", "2", "--policy-epochs", "1",
    "--policy-min-updates", "10", "--meld-epochs", "2", "--time-limit", "3", "--no-progress",
]  # fmt: skip
"""One iteration per condition: the kill still lands mid-participant (t001 is killed once its first evaluation is
committed, its other conditions still to run; t002 has not begun), and the rerun has every condition of both to run."""


def _command(out: Path) -> list[str]:
    return [sys.executable, "-m", "mindmeld_lfd.cli", "simulate", "mindmeld-study", "--out", str(out), *ARGS]


def _env() -> dict:
    src = str(Path(mindmeld_lfd.__file__).resolve().parents[1])
    return {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _wait_mid_participant(process, database: Path, participant: str, timeout: float = 240.0) -> None:
    """Until ``participant`` has an evaluation trial but is not complete (the process must still be running)."""
    deadline = time.monotonic() + timeout
    store = None
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"the study ended (rc {process.returncode}) before {participant} was seen mid-run")
        if store is None and database.exists():
            try:
                store = StudyStore.open(database)
            except Exception:
                store = None
        if store is not None and "mindmeld-study" in store.studies():
            trials = store.trials("mindmeld-study", participant=participant, kind="evaluation")
            if len(trials):
                return
        time.sleep(0.05)
    raise AssertionError(f"{participant} had no evaluation trial within {timeout} s")


@pytest.mark.slow
def test_sigkill_mid_study_then_rerun_completes_without_loss_or_duplicates(tmp_path, task_set):
    tasks = tmp_path / "tasks"
    write_task_set(task_set, tasks)
    out = tmp_path / "out"
    command = [*_command(out), "--tasks", str(tasks)]
    process = subprocess.Popen(command, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_mid_participant(process, out / "study.db", "t001")
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL
    store = StudyStore.open(out / "study.db")
    study = "mindmeld-study"
    people = store.participants(study).set_index("participant")["status"].to_dict()
    assert people == {"c001": "complete", "c002": "complete", "t001": "in_progress", "t002": "pending"}
    before = store.trials(study)
    calibration_ids = sorted(before.loc[before["participant"].isin(["c001", "c002"]), "trial_id"])
    assert len(calibration_ids) == 2 * len(task_set.tasks)
    # killed mid-participant: some of t001's evaluations are committed, the rest (of its 4 conditions) are not
    assert 1 <= ((before["participant"] == "t001") & (before["kind"] == "evaluation")).sum() < 4

    # the rerun fans the remaining participants out over two loky workers
    rerun = subprocess.run([*command, "--workers", "2"], env=_env(), capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert "4 of 4 participants complete" in rerun.stdout
    after = store.trials(study)
    config = StudyConfig(calibration_participants=2, test_participants=2, iterations=1, seed=2, time_limit=3.0)
    assert after["kind"].value_counts().to_dict() == expected_trials(config, len(task_set.tasks))
    assert not after.duplicated(["participant", "kind", "condition", "iteration", "task"]).any()
    # the complete participants were skipped (their trials are the same rows), the cut-off one redone
    assert sorted(after.loc[after["participant"].isin(["c001", "c002"]), "trial_id"]) == calibration_ids
    assert (store.participants(study)["status"] == "complete").all()
    events = store.events(study)
    begins = events[(events["participant"] == "t001") & (events["kind"] == "begin")]
    assert [json.loads(payload)["reset"] for payload in begins["payload"]] == [False, True]
