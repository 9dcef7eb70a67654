"""Which software each participant's data was computed with: the versions in their ``begin`` events.

:meth:`StudyStore.begin_participant <mindmeld_lfd.store.StudyStore.begin_participant>` records this process's
versions (:mod:`mindmeld_lfd.provenance`) each time a participant begins, simulated or in the study app; a
participant counts under the versions of their latest begin. A person resumed in the study app under other
versions gets a ``software`` event (:meth:`~mindmeld_lfd.store.StudyStore.note_software`), listed by
:func:`software_changes`. The reports print both, so a study whose participants ran under different releases of
numpy or torch says so.
"""

from __future__ import annotations

import json

import pandas as pd

from mindmeld_lfd.provenance import version_changes, versions_line


def _software(payload) -> dict | None:
    """The ``software`` of an event payload (JSON text from the store or its export); None when it has none."""
    payload = json.loads(payload) if isinstance(payload, str) else payload
    return payload.get("software") if isinstance(payload, dict) else None


def software_groups(events: pd.DataFrame | None) -> list[dict]:
    """``[{"software": {...} or None, "participants": [...]}, ...]``, largest group first.

    ``None``: participants whose latest ``begin`` event carries no versions (begun before they were kept).
    Participants with no ``begin`` event are not listed.
    """
    if events is None or not len(events):
        return []
    begins = events[events["kind"] == "begin"]
    latest = {}
    for participant, payload in zip(begins["participant"], begins["payload"]):  # in time order: the last wins
        latest[participant] = _software(payload)
    groups: dict[str, dict] = {}
    for participant in sorted(latest):
        key = json.dumps(latest[participant], sort_keys=True)
        groups.setdefault(key, {"software": latest[participant], "participants": []})["participants"].append(
            participant
        )
    return sorted(groups.values(), key=lambda g: -len(g["participants"]))


def software_changes(events: pd.DataFrame | None) -> dict[str, list[str]]:
    """``{participant: ["numpy 2.4.6 -> 2.5.0", ...]}``: what changed at each ``software`` event since their latest
    ``begin`` (a resume under other versions); participants without one are left out."""
    if events is None or not len(events):
        return {}
    changes: dict[str, list[str]] = {}
    last: dict[str, dict | None] = {}
    for participant, kind, payload in zip(events["participant"], events["kind"], events["payload"]):
        if kind not in ("begin", "software"):
            continue
        software, before = _software(payload), last.get(participant)
        if kind == "begin":
            changes.pop(participant, None)
        else:
            moved = version_changes(before, software or {}) if before else ["versions before not recorded"]
            changes.setdefault(participant, []).extend(moved)
        last[participant] = software
    return changes


def software_record(events: pd.DataFrame | None) -> dict:
    """``{"software": software_groups(events), "software_changes": software_changes(events)}``: what a report's
    ``summary.json`` carries and :func:`software_text` says."""
    return {"software": software_groups(events), "software_changes": software_changes(events)}


def software_text(groups: list[dict], changes: dict[str, list[str]] | None = None) -> str:
    """One or two sentences for a report's study section (empty when nothing was recorded)."""
    resumed = "".join(
        f" {participant} was resumed under other software ({'; '.join(moved)})."
        for participant, moved in (changes or {}).items()
    )

    def describe(group: dict) -> str:
        software = group["software"]
        what = "versions not recorded" if software is None else versions_line(software)
        n = len(group["participants"])
        return f"{what} ({n} participant{'' if n == 1 else 's'})"

    if not groups:
        return ""
    if len(groups) == 1 and groups[0]["software"] is None:
        n = len(groups[0]["participants"])
        return f"Software versions not recorded: the {n} participants began before they were kept.{resumed}"
    if len(groups) == 1:
        return f"Software each participant began with: {describe(groups[0])}.{resumed}"
    return (
        f"The participants began under {len(groups)} different software versions, which may differ in float "
        f"rounding: {'; '.join(describe(g) for g in groups)}. `summary.json` lists who ran under which.{resumed}"
    )
