"""Several processes writing one SQLite store, and a writer killed with SIGKILL: no committed trial lost or broken."""

import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from store_fixtures import STUDY, WRITER, participant, same_ticks, study_record, subprocess_env, trial

from mindmeld_lfd.store import StudyStore


def _check_store(path, expected: dict[str, int]) -> None:
    """Every trial of every participant is there once, with its exact ticks; the file passes integrity_check."""
    with sqlite3.connect(path) as connection:
        assert connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        orphans = connection.execute(
            "SELECT COUNT(*) FROM trials LEFT JOIN trial_ticks ON trial_ticks.trial_id = trials.id "
            "WHERE trial_ticks.trial_id IS NULL"
        ).fetchone()[0]
        assert orphans == 0  # no trial without its ticks
    with StudyStore.open(path) as store:
        frame = store.trials(STUDY)
        for name, count in expected.items():
            rows = frame[frame["participant"] == name]
            assert sorted(rows["iteration"]) == list(range(count)), name  # a prefix: nothing lost, nothing twice
            for row in rows.itertuples():
                meant = trial(name, row.iteration, n=row.steps)
                assert row.final_distance == meant.final_distance
                assert same_ticks(store.tick_series(row.trial_id), meant.ticks)


@pytest.mark.slow
def test_concurrent_writers_on_a_fresh_file_lose_nothing(tmp_path):
    path = tmp_path / "study.db"
    names, per_writer = ["w1", "w2", "w3"], 40
    # All three create the store, add the study and write at once: migration and writes must serialize.
    # The start is far enough off for three imports on a loaded machine, and each trial holds its
    # transaction a little (STORE_WRITER_PAUSE), so the writers overlap however the processes are scheduled.
    start = str(time.time() + 8.0)
    procs = [
        subprocess.Popen(
            [*WRITER, str(path), name, str(per_writer), "200", start],
            env={**subprocess_env(), "STORE_WRITER_PAUSE": "0.02"},
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
        )
        for name in names
    ]
    for proc in procs:
        _, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, stderr.decode()
    _check_store(path, dict.fromkeys(names, per_writer))
    with StudyStore.open(path) as store:
        # How the three interleave is up to SQLite's busy handler and the scheduler (on a loaded machine one
        # writer can hold the lock for all its trials), so only what must hold is checked: nothing lost.
        assert store.completed_participants(STUDY) == names
        assert store.status(STUDY)["trials"]["evaluation"] == 3 * per_writer


def test_a_writer_killed_mid_study_leaves_every_committed_trial_intact(tmp_path):
    path = tmp_path / "study.db"
    env = {**subprocess_env(), "STORE_WRITER_PAUSE": "0.04"}  # most of each trial's time is inside its transaction
    proc = subprocess.Popen([*WRITER, str(path), "k1", "100000", "3000"], env=env, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        committed = 0
        while committed < 12:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the writer committed too few trials in 60 s"
            time.sleep(0.05)
            if path.exists():
                try:
                    with sqlite3.connect(path, timeout=5) as connection:
                        committed = connection.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
                except sqlite3.OperationalError:  # the schema is not there yet
                    committed = 0
        time.sleep(0.013)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    with sqlite3.connect(path) as connection:
        count = connection.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    assert count >= 12
    _check_store(path, {"k1": count})
    with StudyStore.open(path) as store:
        # The runner's resume: the killed participant is in progress, is reset and redone without duplicates.
        assert store.participant(STUDY, "k1")[1] == "in_progress"
        store.begin_participant(STUDY, "k1", reset=True)
        for i in range(3):
            store.record_trial(STUDY, trial("k1", i, n=3000))
        store.mark_complete(STUDY, "k1")
    _check_store(path, {"k1": 3})


def test_a_second_store_on_the_file_keeps_the_writers_wal(tmp_path):
    """The server's export opens a second store on the live file. Checking that the file is SQLite must not open
    it with a plain handle: closing one drops this process's POSIX locks, SQLite's included, and the next
    process to close the database took itself for the last one and deleted the WAL under the writer
    ("database disk image is malformed" for the server's next trial)."""
    path = tmp_path / "study.db"
    with StudyStore.create(path) as writer:
        writer.add_study(study_record())
        writer.add_participants(STUDY, [participant("w1")])
        writer.begin_participant(STUDY, "w1")
        writer.record_trial(STUDY, trial("w1", 0))
        assert (tmp_path / "study.db-wal").exists()
        with StudyStore.open(path) as export, export.snapshot():  # what GET /api/export does in the server
            assert len(export.trials(STUDY)) == 1
        reader = "import sqlite3, sys; c = sqlite3.connect(sys.argv[1]); c.execute('SELECT 1 FROM trials'); c.close()"
        subprocess.run([sys.executable, "-c", reader, str(path)], check=True, timeout=60)  # e.g. `study status`
        assert (tmp_path / "study.db-wal").exists() and (tmp_path / "study.db-shm").exists()
        writer.record_trial(STUDY, trial("w1", 1))  # the writer goes on
    _check_store(path, {"w1": 2})
