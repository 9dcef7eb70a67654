"""``report_config.json``: what a report was made from, written beside it (the options of ``mindmeld-lfd report``,
the item file's SHA-256, the software the statistics ran under)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

REPORT_CONFIG = "report_config.json"
"""What a report was made from, beside it: the command's options, the item file's SHA-256, the software."""
REPORT_CONFIG_FORMAT = "mindmeld-lfd report config 1"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def report_config(*, study_dir, out, study: str | None, chosen: str, kind: str, questionnaires=None,
                  json_output: bool = False, command: str = "", participants: str = "all",
                  store_url: str | None = None) -> dict:  # fmt: skip
    """``report_config.json``'s content: every option of ``report`` (the study folder and its store file, or
    ``--db``'s ``store_url`` with its password hidden and no folder, ``--out``,
    ``--study`` and the study it chose, ``--questionnaires`` with the file's SHA-256, or the package's item file
    and its SHA-256 when none was given, ``--json``, ``--participants``), the command line and :func:`software_versions` of this
    process (the report's statistics ran under them; the participants' own are in ``summary.json``)."""
    from importlib import resources

    from mindmeld_lfd.analysis.study import STORE_FILE
    from mindmeld_lfd.provenance import software_versions

    folder = None if study_dir is None else Path(study_dir).resolve()
    if questionnaires is None:
        package = resources.files("mindmeld_lfd.analysis").joinpath("data/questionnaires.json")
        items = {"file": None, "source": "the package's analysis/data/questionnaires.json",
                 "sha256": _sha256(package.read_bytes())}  # fmt: skip
    else:
        path = Path(questionnaires)
        items = {"file": str(path.resolve()), "given_as": str(questionnaires), "sha256": _sha256(path.read_bytes())}
    return {
        "format": REPORT_CONFIG_FORMAT,
        "command": command,
        "options": {
            "dir": None if folder is None else str(folder),
            "store": store_url if folder is None else str(folder / STORE_FILE),
            "out": str(Path(out).resolve()),
            "study": study,
            "questionnaires": None if questionnaires is None else str(questionnaires),
            "json": bool(json_output),
            "participants": participants,
        },
        "study": chosen,
        "kind": kind,
        "questionnaires": items,
        "software": software_versions(),
    }


def write_report_config(out_dir, config: dict) -> Path:
    """Write :func:`report_config`'s ``config`` as ``report_config.json`` into the report folder."""
    path = Path(out_dir) / REPORT_CONFIG
    path.write_text(json.dumps(config, indent=2) + "\n", encoding="utf-8")
    return path
