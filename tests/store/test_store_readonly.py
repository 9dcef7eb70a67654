"""A study database that cannot be written is refused when opened for writing, with one line naming the file."""

import contextlib
import shutil
import subprocess

import pytest
from store_fixtures import STUDY, participant, study_record

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import StudyStore


@contextlib.contextmanager
def immutable(path):
    """``chattr +i path`` for the block (even root cannot write it, nor create files in a folder so marked)."""
    if shutil.which("chattr") is None:
        pytest.skip("no chattr here")
    if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not allowed here (needs root and a filesystem that has it)")
    try:
        yield path
    finally:
        subprocess.run(["chattr", "-i", str(path)], check=True)


def _study_file(path):
    with StudyStore.create(path) as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p001")])
    return path


def test_a_read_only_file_is_refused_for_writing_and_still_read(tmp_path):
    db = _study_file(tmp_path / "study.db")
    before = db.read_bytes()
    with immutable(db):
        with pytest.raises(StoreError) as refused:
            StudyStore.create(db)
        message = str(refused.value)
        assert message.startswith(f"the study database {db} is read-only") and "\n" not in message
        assert "make it writable" in message
        with StudyStore.open(db) as store:  # a reader (export, analysis) still reads it
            assert store.participants(STUDY)["participant"].tolist() == ["p001"]
    assert db.read_bytes() == before  # the probe changed nothing
    with StudyStore.create(db) as store:  # writable again: opened, and written
        store.add_participants(STUDY, [participant("p002")])
        assert len(store.participants(STUDY)) == 2


def test_a_read_only_folder_is_named_as_the_problem(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    db = _study_file(folder / "study.db")
    assert sorted(p.name for p in folder.iterdir()) == ["study.db"]  # closed: no -wal or -shm left beside it
    with immutable(folder):
        for opening in (StudyStore.open, StudyStore.create):
            with pytest.raises(StoreError) as refused:
                opening(db)
            message = str(refused.value)
            assert message.startswith(f"cannot open the study database {db}: its folder {folder} is not writable")
            assert "study.db-wal and study.db-shm" in message
        with pytest.raises(StoreError, match=f"cannot create the study database .*new.db: its folder {folder}"):
            StudyStore.create(folder / "new.db")
    assert sorted(p.name for p in folder.iterdir()) == ["study.db"]
