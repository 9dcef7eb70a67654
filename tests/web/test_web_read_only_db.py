"""``serve`` on a study database it cannot write: status 2 and one line naming the file, nothing served."""

import shutil
import subprocess

import pytest
from web_helpers import serve_in_process

from mindmeld_lfd.store import StudyStore


def test_serve_refuses_a_read_only_database(tmp_path, task_dir, monkeypatch, capsys):
    if shutil.which("chattr") is None:
        pytest.skip("no chattr here")
    db = tmp_path / "study.db"
    StudyStore.create(db).close()
    if subprocess.run(["chattr", "+i", str(db)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not allowed here (needs root and a filesystem that has it)")
    try:
        capsys.readouterr()
        status, served = serve_in_process(monkeypatch, "--db", db, "--tasks", task_dir)
        err = capsys.readouterr().err
    finally:
        subprocess.run(["chattr", "-i", str(db)], check=True)
    assert status == 2 and served == []
    assert err.startswith(f"mindmeld-lfd: error: the study database {db} is read-only") and err.count("\n") == 1
