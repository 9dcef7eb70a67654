"""What a folder holds: the artifacts this package's commands write, told apart by the files each writer leaves.

Free of every layer (and of torch and pandas), so that any layer and the command line can say what a folder is
before they read or write it: the command line refuses to write one kind of artifact into a folder holding another
(``mindmeld_lfd.cli.outputs``), and loading a MIND MELD model from a policy folder says so
(``mindmeld_lfd.meld.model_files``). The file names are the writers' own (``tests/cli/test_cli_outputs.py`` checks
them against the writers' constants), in the order they are told apart:

* ``report``: ``report_config.json`` (and ``report.md``, ``report.html``, ``summary.json``, ``figures/``)
* ``study export``: ``study.json`` whose ``format`` is the export's (and one Parquet file per table)
* ``power simulation``: ``config.json`` with ``protocol`` ``reciprocal-power`` (``replications.csv``, ``power.md`` ...)
* ``Reciprocal study``: ``config.json`` with ``protocol`` ``reciprocal-study`` (``study.db``, ``software.json``)
* ``MIND MELD study``: ``config.json`` with ``protocol`` ``mindmeld-study`` (``study.db``, ``tasks/``, ``meld/`` ...)
* ``demo run``: ``config.json`` with the demo's options (``quick``, ...), beside everything the demo writes
* ``calibration simulation``: ``calibration.parquet`` + ``styles.parquet`` (``config.json`` names ``simulate calibration``)
* ``MIND MELD model``: ``config.json`` (the model's metadata: ``k``, ``participants`` ...) + ``weights.pt``, and
  ``coach.json`` with ``train --semantic`` (a folder left with its coach alone counts as one too)
* ``policy``: ``config.json`` (a policy's: ``image_shape``, ``rounds``) + ``weights.pt``
* ``study store``: ``study.db`` alone (the study app's store, ``serve --db``)
* ``task set``: ``tasks.json`` (and ``rollouts/``)

A config.json and weights.pt whose config is unreadable count as a (damaged) MIND MELD model, so that loading it
names the damage. A folder without its marker file but with nothing in it that its writer would not write -- a
report, an export or a task set interrupted before its marker (each writes it last), a model killed while saving
(its ``.partial`` files), or a report written before ``report_config.json`` existed -- counts as that kind (:data:`LEFTOVERS`), so that ``--overwrite`` can replace it.
Names beginning with a dot are not looked at.
"""

from __future__ import annotations

import json
from pathlib import Path

MODEL = "MIND MELD model"
POLICY = "policy"
CALIBRATION = "calibration simulation"
MINDMELD_STUDY = "MIND MELD study"
RECIPROCAL_STUDY = "Reciprocal study"
POWER = "power simulation"
STORE = "study store"
TASK_SET = "task set"
REPORT = "report"
EXPORT = "study export"
DEMO = "demo run"
OTHER = "other files"
"""A folder with files that are none of the artifacts above."""

DESCRIPTIONS = {
    MODEL: "a MIND MELD model (config.json + weights.pt: `mindmeld-lfd train`)",
    POLICY: "a policy folder (lfd policy state)",
    CALIBRATION: "a calibration simulation (calibration.parquet, styles.parquet: `simulate calibration`)",
    MINDMELD_STUDY: "a simulated MIND MELD study (`simulate mindmeld-study`)",
    RECIPROCAL_STUDY: "a simulated Reciprocal study (`simulate reciprocal-study`)",
    POWER: "a power simulation (`simulate reciprocal-power`)",
    STORE: "a study store (study.db: the study app's, `serve --db`)",
    TASK_SET: "a task set (tasks.json: `tasks build`)",
    REPORT: "a report (report_config.json: `mindmeld-lfd report`)",
    EXPORT: "a study export (study.json: `study export`)",
    DEMO: "a demo run (`mindmeld-lfd demo`; its model is in model/)",
}
"""Each kind as a message says it."""

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "weights.pt"
STORE_FILE = "study.db"
TASKS_INDEX = "tasks.json"
REPORT_CONFIG = "report_config.json"
EXPORT_INFO = "study.json"
EXPORT_FORMAT = "mindmeld-lfd study export"
COACH_FILE = "coach.json"
CALIBRATION_FILES = ("calibration.parquet", "styles.parquet")
EXPORT_TABLES = (
    "trials",
    "all_trials",
    "participants",
    "ticks",
    "embeddings",
    "policies",
    "events",
    "surveys",
    "rounds",
)
"""The tables ``study export`` writes, one ``NAME.parquet`` each (``store.export.export_study``)."""
LEFTOVERS = {
    REPORT: {REPORT_CONFIG, "report.md", "report.html", "summary.json", "figures"},
    EXPORT: {EXPORT_INFO} | {f"{t}.parquet{partial}" for t in EXPORT_TABLES for partial in ("", ".partial")},
    TASK_SET: {TASKS_INDEX, "rollouts", "contact_sheet.png"},
    MODEL: {CONFIG_FILE, WEIGHTS_FILE, COACH_FILE, f"{CONFIG_FILE}.partial", f"{WEIGHTS_FILE}.partial"},
}
"""Kind -> every name its writer (or ``tasks render``'s default, beside a task set) leaves in a folder: a folder
holding only these names, not only ``figures/`` (its marker missing: the writer was interrupted, or is older than the
marker), counts as that kind. They are also what ``--overwrite`` removes before the command writes again
(``mindmeld_lfd.cli.outputs.clear_output_folder``)."""
SUBFOLDERS = {"figures": ".png", "rollouts": ".parquet"}
"""The names of :data:`LEFTOVERS` that are folders (a report's figures, a task set's rollout tables) -> the suffix of
the files the writer puts in them; the other names are files."""
PROTOCOLS = {"reciprocal-power": POWER, "reciprocal-study": RECIPROCAL_STUDY, "mindmeld-study": MINDMELD_STUDY}
"""A simulated study's ``config.json`` ``protocol`` -> its kind."""


def folder_kind(folder) -> str | None:
    """The kind of artifact ``folder`` holds (one of the constants above, :data:`OTHER` for unrelated files), or
    None when there is nothing there: no such path, not a folder, or a folder with no (visible) entries."""
    folder = Path(folder)
    if not folder.is_dir():
        return None
    names = {p.name for p in folder.iterdir() if not p.name.startswith(".")}
    if not names:
        return None
    if REPORT_CONFIG in names:
        return REPORT
    if EXPORT_INFO in names and _json(folder / EXPORT_INFO).get("format") == EXPORT_FORMAT:
        return EXPORT
    config = _json(folder / CONFIG_FILE) if CONFIG_FILE in names else {}
    if config.get("protocol") in PROTOCOLS:
        return PROTOCOLS[config["protocol"]]
    if {"quick", "calibration_participants", "study"} <= set(config):
        return DEMO
    if all(name in names for name in CALIBRATION_FILES) or config.get("command") == "simulate calibration":
        return CALIBRATION
    if CONFIG_FILE in names and WEIGHTS_FILE in names:
        return POLICY if {"image_shape", "rounds"} <= set(config) and "k" not in config else MODEL
    if COACH_FILE in names and not names - {COACH_FILE, CONFIG_FILE, WEIGHTS_FILE}:
        return MODEL  # what is left of one: its coach (``train --semantic``) without its model files
    if STORE_FILE in names:
        return STORE
    if TASKS_INDEX in names:
        return TASK_SET
    if names == {"figures"}:  # a lab's paper/figures/ as often as a report cut off among its figures: not taken
        return OTHER
    return next((kind for kind, written in LEFTOVERS.items() if names <= written), OTHER)


def describe(folder, kind: str | None = None) -> str:
    """What ``folder`` holds, as a message says it (``kind``: :func:`folder_kind`'s answer, if known)."""
    kind = folder_kind(folder) if kind is None else kind
    if kind is None:
        return "nothing"
    if kind != OTHER:
        return DESCRIPTIONS[kind]
    names = sorted(p.name + ("/" if p.is_dir() else "") for p in Path(folder).iterdir() if not p.name.startswith("."))
    more = f" and {len(names) - 4} more" if len(names) > 4 else ""
    return f"other files ({', '.join(names[:4])}{more})"


def _json(path: Path) -> dict:
    """``path`` read as a JSON object; an empty dict for anything else (unreadable, not JSON, not an object)."""
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}
