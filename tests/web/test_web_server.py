"""The real server (uvicorn in a process of its own) with bots over real sockets; killed with SIGKILL mid-trial."""

import asyncio
import json
import sqlite3
import subprocess
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from web_helpers import AUTH, EXPERIMENTER, Server, command, environment

from mindmeld_lfd.store import StudyStore, export_study
from mindmeld_lfd.teachers import Population, record_calibration
from mindmeld_lfd.web.bot import Experimenter, run_bots

pytestmark = pytest.mark.slow


@pytest.fixture
def server_factory():
    servers = []

    def make(*args):
        server = Server(*args)
        servers.append(server)
        return server

    yield make
    for server in servers:
        server.stop()


def _integrity(db) -> str:
    with sqlite3.connect(db) as connection:
        return connection.execute("PRAGMA integrity_check").fetchone()[0]


def test_two_bots_complete_the_calibration_protocol_and_the_export_has_2_x_16_trials(
    server_factory, task_dir, tmp_path
):
    server = server_factory(tmp_path / "study.db", task_dir, 1000)
    server.start()
    run = subprocess.run(
        command(
            "bot",
            "--url",
            server.url,
            "--participants",
            2,
            "--protocol",
            "mindmeld-calibration",
            "--token",
            EXPERIMENTER,
            "--seed",
            4,
            "--tasks",
            task_dir,
            "--timeout",
            120,
        ),  # fmt: skip
        env=environment(),
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["complete"] == 2 and summary["trials_saved"] == 32 and summary["connections"] == 2
    with StudyStore.open(tmp_path / "study.db") as store:
        paths = export_study(store, "mindmeld-calibration", tmp_path / "export")
    import pandas as pd

    trials = pd.read_parquet(tmp_path / "export" / "all_trials.parquet")
    assert "study.json" in {Path(p).name for p in paths.values()}
    assert len(trials) == 32 and trials.groupby("participant").size().to_dict() == {"p001": 16, "p002": 16}
    assert set(trials["kind"]) == {"calibration"} and set(trials["condition"]) == {"none"}


def test_bots_run_the_full_mindmeld_study_against_a_real_server(server_factory, task_dir, tmp_path):
    """``bot --protocol mindmeld-study``: 2 calibration bots (MIND MELD is fitted on them), then 1 test bot; tiny
    iteration counts and a fast policy so the whole study takes seconds."""
    server = server_factory(tmp_path / "study.db", task_dir, 1000)
    server.args = (*server.args, "--protocol", "mindmeld-study", "--iterations", 1, "--policy-epochs", 1,
                   "--policy-min-updates", 10, "--meld-epochs", 2, "--time-limit", 3, "--practice-seconds", 2)  # fmt: skip
    server.start(timeout=120)
    run = subprocess.run(
        command("bot", "--url", server.url, "--participants", 1, "--protocol", "mindmeld-study", "--token",
                EXPERIMENTER, "--seed", 4, "--tasks", task_dir, "--timeout", 300),  # fmt: skip
        env=environment(), capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["participants"] == 3 and summary["complete"] == 3
    assert summary["trials_saved"] == 17 + 17 + 24
    assert summary["surveys"] == 2 + 2 + 2 + 3 * 3  # pre-surveys for all, 3 questionnaires after each condition
    with StudyStore.open(tmp_path / "study.db") as store:
        people = store.participants("mindmeld-study")
        trials = store.trials("mindmeld-study")
    assert people.set_index("participant")["group"].to_dict() == {"p001": "calibration", "p002": "calibration",
                                                                  "p003": "test"}  # fmt: skip
    assert (people["status"] == "complete").all() and len(trials) == 58
    wrong = subprocess.run(
        command("bot", "--url", server.url, "--protocol", "mindmeld-calibration", "--token", EXPERIMENTER,
                "--tasks", task_dir),  # fmt: skip
        env=environment(), capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert wrong.returncode == 2 and "runs --protocol mindmeld-study" in wrong.stderr


def test_bad_bot_options_are_one_line_and_status_2(server_factory, task_dir, tmp_path):
    server = server_factory(tmp_path / "study.db", task_dir, 1000)
    server.start()
    wrong = subprocess.run(
        command("bot", "--url", server.url, "--token", "not-the-experimenter-token", "--tasks", task_dir),
        env=environment(), capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert wrong.returncode == 2 and wrong.stderr.strip().count("\n") == 0
    assert "refused the experimenter token" in wrong.stderr
    bad_url = subprocess.run(command("bot", "--url", "ftp://x", "--token", "t"), env=environment(),
                             capture_output=True, text=True, timeout=60)  # fmt: skip
    assert bad_url.returncode == 2 and bad_url.stderr.startswith("mindmeld-lfd: error:")
    bad_scale = subprocess.run(command("serve", "--db", tmp_path / "x.db", "--time-scale", "nan", "--tasks", task_dir),
                               env=environment(), capture_output=True, text=True, timeout=60)  # fmt: skip
    assert bad_scale.returncode == 2 and "--time-scale" in bad_scale.stderr


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_a_server_killed_mid_trial_and_restarted_loses_and_duplicates_nothing(
    backend, server_factory, task_dir, task_set, tmp_path, request
):
    db = tmp_path / "study.db" if backend == "sqlite" else request.getfixturevalue("postgres_url")
    server = server_factory(db, task_dir, 40)  # 400 ticks/s per participant: a task lasts 0.2-0.5 s
    server.start()
    experimenter = Experimenter(server.url, EXPERIMENTER)
    links = experimenter.create_participants(2)
    experimenter.close()
    results = []
    bots = threading.Thread(
        target=lambda: results.extend(
            asyncio.run(run_bots(server.url, links, 9, task_set, reconnect_for=60.0, deadline=time.monotonic() + 240))
        ),  # fmt: skip
        daemon=True,
    )
    bots.start()
    kills, kept = 0, {}
    for target in (3, 8):  # kill twice: once each participant has done `target` tasks and is mid-trial
        end = time.monotonic() + 60
        while time.monotonic() < end:
            try:
                rows = httpx.get(server.url + "/api/participants", headers=AUTH, timeout=2, trust_env=False).json()
            except httpx.HTTPError:
                rows = None
            if rows and all(p["done"] >= target and (p["tick"] or 0) >= 5 for p in rows["participants"]):
                break
            time.sleep(0.02)
        else:
            raise AssertionError(f"the bots did not reach {target} tasks within 60 s")
        server.kill()
        kills += 1
        assert backend != "sqlite" or _integrity(db) == "ok"
        with StudyStore.open(db) as store:
            before = store.trials("mindmeld-calibration")
        assert before.set_index(["participant", "task"]).index.is_unique
        for row in before.itertuples():  # what was committed before a kill stays exactly as it was
            kept.setdefault((row.participant, row.task), (row.trial_id, row.started_at))
        server.start()
    bots.join(timeout=240)
    assert not bots.is_alive() and kills == 2
    assert [r.complete for r in results] == [True, True]
    assert all(r.connections >= 3 for r in results)  # reconnected after each kill
    # ... and closed only by the kills: the listing polled above never made a session fail (its snapshot once
    # leaked into the sessions' threads, closing them with 1011 'server error' on PostgreSQL)
    assert [code for r in results for code, _ in r.closes if code == 1011] == []
    assert backend != "sqlite" or _integrity(db) == "ok"
    with StudyStore.open(db) as store:
        trials = store.trials("mindmeld-calibration")
        ticks = store.ticks("mindmeld-calibration")
    assert len(trials) == 32 and trials.set_index(["participant", "task"]).index.is_unique
    for row in trials.itertuples():
        if (row.participant, row.task) in kept:
            assert kept[(row.participant, row.task)] == (row.trial_id, row.started_at)
    expected, _ = record_calibration(Population(2, seed=9), task_set, seed=0)
    merged = ticks.merge(expected, left_on=["participant", "task", "tick"], right_on=["participant", "task", "step"])
    assert len(merged) == len(ticks) == len(expected)  # every tick of every trial, none lost, none twice
    np.testing.assert_array_equal(merged["label"], merged["label_0"])
