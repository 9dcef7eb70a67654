"""Write one benchmark's figures into its own section of BENCHMARKS.md.

Each benchmark owns a section between ``<!-- bench:NAME -->`` and
``<!-- /bench:NAME -->``; re-running it replaces only that section, under a file
lock so benchmarks run side by side do not clobber each other. Hand-written notes
go after a :data:`NOTES` line inside the section: a rerun keeps them (below the
new figures), so what a person learned about a run is not lost when it is redone.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import os
import platform
import re
from pathlib import Path

from mindmeld_lfd.provenance import software_versions, versions_line

BENCHMARKS = Path(__file__).resolve().parent.parent / "BENCHMARKS.md"
NOTES = "<!-- notes: hand-written, kept when the section is regenerated -->"
HEADER = (
    "# Benchmarks\n\nEvery figure below was written by the command shown above it; re-run that "
    "command to regenerate its section. Machines here are shared and noisy: compare the ratios "
    "measured side by side in one run, not absolute figures across runs.\n"
)


def machine_line() -> str:
    """The machine, the numerical libraries' versions (:mod:`mindmeld_lfd.provenance`) and the date."""
    return (
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{versions_line(software_versions())}, {_dt.date.today().isoformat()}"
    )


def record(name: str, title: str, command: str, body: str, path: Path = BENCHMARKS) -> None:
    """Replace (or append) section ``name`` of BENCHMARKS.md (``path``), keeping its notes (:data:`NOTES`)."""
    path = Path(path)
    path.touch(exist_ok=True)
    with open(path, "r+", encoding="utf-8") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        text = handle.read() or HEADER
        pattern = re.compile(rf"<!-- bench:{re.escape(name)} -->.*?<!-- /bench:{re.escape(name)} -->", re.S)
        old = pattern.search(text)
        notes = ""
        if old and NOTES in old.group(0):
            notes = "\n\n" + NOTES + old.group(0).split(NOTES, 1)[1].rsplit(f"<!-- /bench:{name} -->", 1)[0].rstrip()
        section = (
            f"<!-- bench:{name} -->\n## {title}\n\n`{command}`  \n_{machine_line()}_\n\n"
            f"{body.strip()}{notes}\n<!-- /bench:{name} -->"
        )
        text = pattern.sub(lambda _: section, text) if old else text.rstrip() + "\n\n" + section
        handle.seek(0)
        handle.write(text.rstrip() + "\n")
        handle.truncate()
