"""A simulated study's folder: its ``config.json`` written once and checked on every rerun (resume), and
``software.json``, the versions of the software each part of the study ran with."""

from __future__ import annotations

import json
import sys
from datetime import UTC, datetime
from pathlib import Path

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.provenance import software_versions, version_changes

CONFIG_FILE = "config.json"
SOFTWARE_FILE = "software.json"


def write_or_check_config(
    directory: Path, wanted: dict, what: str = "study", added: dict | None = None, ignore=(), instead=None
) -> None:
    """Write ``wanted`` as ``directory/config.json``, or check that the one there equals it (:func:`check_config`).

    A rerun with the same options resumes the study; one with other options is refused with the
    keys that differ, so two configs never share a store. ``what`` names the study in the message.
    ``added``: options introduced after a study may have begun, with the value a study written without
    them ran with (a stored config lacking such a key equals that value, so an upgrade does not block a resume).
    ``ignore``, ``instead``: keys not compared (as in :func:`check_config`).
    """
    path = Path(directory) / CONFIG_FILE
    resumed = check_config(directory, wanted, what, added, ignore, instead)
    if not resumed:
        path.write_text(json.dumps(json.loads(json.dumps(wanted)), indent=2) + "\n", encoding="utf-8")
    record_software(directory, what, resumed=resumed)


def check_config(
    directory, wanted: dict, what: str = "study", added: dict | None = None, ignore=(), instead=None
) -> bool:
    """Refuse (writing nothing) a ``directory/config.json`` that differs from ``wanted`` in a key not in ``ignore``;
    return whether there is one (a folder without one passes). ``added`` as in :func:`write_or_check_config`.
    ``instead``: ``{key: keys}``, a key compared instead of ``keys`` where the stored config records it (the
    Reciprocal study's ``inputs`` instead of its folders as given); a config written before it was recorded
    compares ``keys`` as it did, and one that records it compares the entries it recorded (an input recorded since,
    the teacher factory's file say, is not compared for a folder begun before)."""
    path = Path(directory) / CONFIG_FILE
    if not path.is_file():
        return False
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ConfigError(f"{path} is not valid JSON ({exc}); remove it or choose another --out folder") from None
    if not isinstance(stored, dict):
        raise ConfigError(f"{path} is not a {what}'s config (a JSON object); remove it or choose another --out folder")
    skipped = set(ignore) | {k for key, keys in (instead or {}).items() if stored.get(key) is not None for k in keys}
    stored, wanted = {**(added or {}), **stored}, json.loads(json.dumps(wanted))
    for key in instead or {}:
        if isinstance(stored.get(key), dict) and isinstance(wanted.get(key), dict):
            stored[key] = {**wanted[key], **stored[key]}  # what it did not record is not compared
    differ = sorted(k for k in (set(stored) | set(wanted)) - skipped if stored.get(k) != wanted.get(k))
    if differ:
        named = [line for key in differ for line in config_differences(key, stored.get(key), wanted.get(key))]
        raise ConfigError(
            f"{directory} holds a {what} with another config (differs in: {', '.join(named)}); rerun with the "
            "same options to resume it, or choose another --out folder"
        )
    return True


def kept_error(error, directory, kept: str):
    """``error`` (a :class:`~mindmeld_lfd.errors.MindMeldError` seen mid-study) with what happens to the folder
    said: ``kept`` (what of the study is kept) stays in ``directory``, resumable, or it is deleted to start over. A
    teacher factory's file is recorded by its content, so the message says that an edited one is refused."""
    message = (
        f"{error}; {kept} in {directory}: rerun with the same options to resume it (with the teacher factory's file "
        f"as it was: an edited one is refused, so that no study mixes people of two versions), or delete {directory} "
        "to start over"
    )
    try:
        return type(error)(message)
    except Exception:
        return ConfigError(message)


def record_software(directory: Path, what: str = "study", resumed: bool = False) -> None:
    """Note this process's software versions in ``directory/software.json``.

    The file is ``{"runs": [{"started": ISO time, "software": {...}}, ...]}``: the first run writes it, and a
    resume under other versions (:func:`~mindmeld_lfd.provenance.version_changes`) appends an entry and warns on
    stderr, since the parts before and after may differ in float rounding. A resume under the same versions
    leaves it as it is. A folder ``resumed`` without the file (a study begun before it was kept) gets a first
    entry with ``null`` time and software for the part that ran under unknown versions, and a warning.
    """
    path = Path(directory) / SOFTWARE_FILE
    current = software_versions()
    runs = []
    if path.is_file():
        try:
            runs = json.loads(path.read_text(encoding="utf-8"))["runs"]
            last = runs[-1]["software"]
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            raise ConfigError(
                f"{path} is not a software record ({type(exc).__name__}: {exc}); it should be "
                '{"runs": [{"started": ..., "software": {...}}]}: restore it, or remove it to start a new record'
            ) from None
        changes = version_changes(last, current)
        if not changes:
            return
        print(
            f"mindmeld-lfd: warning: {directory}: this {what} resumes under other software ({'; '.join(changes)}); "
            f"the parts before and after may differ in float rounding (both recorded in {SOFTWARE_FILE})",
            file=sys.stderr,
        )
    elif resumed:
        runs = [{"started": None, "software": None}]
        print(
            f"mindmeld-lfd: warning: {directory}: this {what} began before its software versions were recorded; "
            f"{SOFTWARE_FILE} now records them from this run on",
            file=sys.stderr,
        )
    runs.append({"started": datetime.now(UTC).isoformat(timespec="seconds"), "software": current})
    path.write_text(json.dumps({"runs": runs}, indent=2) + "\n", encoding="utf-8")


def config_differences(key: str, stored, given) -> list[str]:
    """How a setting differs, as a refused rerun or restart names it: ``key (stored X, given Y)``, or for two mappings
    (the coach's summary, say) each differing entry as ``key.entry (...)``, so that a long value's difference is not
    cut off."""
    if isinstance(stored, dict) and isinstance(given, dict):
        return [
            line
            for entry in sorted(set(stored) | set(given), key=str)
            if stored.get(entry) != given.get(entry)
            for line in config_differences(f"{key}.{entry}", stored.get(entry), given.get(entry))
        ]
    return [f"{key} (stored {short_value(stored)}, given {short_value(given)})"]


def short_value(value) -> str:
    """``repr(value)``, cut to 40 characters for a message."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
