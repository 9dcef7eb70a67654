"""A study's export as one zip file, built in a Python process of its own (the study app's ``GET /api/export``).

Reading every tick back and writing Parquet takes seconds of CPU at study scale; inside the server it would
hold the GIL that the participants' real-time ticks need. :func:`export_zip_in_process` runs
``python -m mindmeld_lfd.store.export_process`` (the database URL goes on its stdin, never on a command line
another user can read), at a lower priority, and waits for it; the child opens a store of its own, so its
snapshot pins nothing of the server's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import mindmeld_lfd
from mindmeld_lfd.errors import MindMeldError, StoreError

NICE = 10
"""How much lower than the server the export runs (POSIX ``nice``): the participants' ticks come first."""
_SOURCE = str(Path(mindmeld_lfd.__file__).resolve().parents[1])


class ExportFailed(RuntimeError):
    """The export process failed for a reason that is no user's mistake (its stderr, the last lines, says why)."""


def write_zip(target: str, study: str, path: str | Path) -> Path:
    """Export ``study`` of the store at ``target`` (``export_study``) and zip the files, flat, into ``path``."""
    from mindmeld_lfd.store import StudyStore, export_study

    path = Path(path)
    with tempfile.TemporaryDirectory(dir=path.parent) as folder:
        with StudyStore.open(target) as store:
            export_study(store, study, folder)
        partial = path.with_name(path.name + ".partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for file in sorted(Path(folder).iterdir()):
                archive.write(file, file.name)
        os.replace(partial, path)
    return path


def export_zip_in_process(target: str, study: str, path: str | Path, *, timeout: float) -> Path:
    """:func:`write_zip` in a child process; waits at most ``timeout`` s (then the child is killed).

    A user's mistake in the child (a :class:`MindMeldError`: no such study, a database it cannot read) is raised
    here as :class:`StoreError` with the child's one line; anything else as :class:`ExportFailed`."""
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (_SOURCE, os.environ.get("PYTHONPATH")) if p)}
    request = json.dumps({"target": str(target), "study": study, "path": str(path)})
    try:
        done = subprocess.run(
            [sys.executable, "-m", "mindmeld_lfd.store.export_process"],
            input=request,
            capture_output=True,
            text=True,
            env=environment,
            timeout=timeout,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise ExportFailed(f"the export of study {study!r} took over {timeout:g} s and was stopped") from None
    if done.returncode == 2:
        raise StoreError(done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "the export was refused")
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-20:])
        raise ExportFailed(f"the export process of study {study!r} exited with {done.returncode}:\n{tail}")
    return Path(path)


def main() -> int:
    request = json.loads(sys.stdin.read())
    if hasattr(os, "nice"):
        os.nice(NICE)
    try:
        write_zip(request["target"], request["study"], request["path"])
    except MindMeldError as error:
        print(" ".join(str(error).split()), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
