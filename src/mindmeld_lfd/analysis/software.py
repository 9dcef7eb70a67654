"""Which software each participant's data was computed with: the versions in their ``begin`` events.

:meth:`StudyStore.begin_participant <mindmeld_lfd.store.StudyStore.begin_participant>` records this process's
versions (:mod:`mindmeld_lfd.provenance`) each time a participant begins, simulated or in the study app; a
participant counts under the versions of their latest begin. The reports print the groups, so a study whose
participants ran under different releases of numpy or torch says so.
"""

from __future__ import annotations

import json

import pandas as pd

from mindmeld_lfd.provenance import versions_line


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
        payload = json.loads(payload) if isinstance(payload, str) else payload
        latest[participant] = payload.get("software") if isinstance(payload, dict) else None
    groups: dict[str, dict] = {}
    for participant in sorted(latest):
        key = json.dumps(latest[participant], sort_keys=True)
        groups.setdefault(key, {"software": latest[participant], "participants": []})["participants"].append(
            participant
        )
    return sorted(groups.values(), key=lambda g: -len(g["participants"]))


def software_text(groups: list[dict]) -> str:
    """One sentence for a report's study section (empty when nothing was recorded)."""

    def describe(group: dict) -> str:
        software = group["software"]
        what = "versions not recorded" if software is None else versions_line(software)
        n = len(group["participants"])
        return f"{what} ({n} participant{'' if n == 1 else 's'})"

    if not groups:
        return ""
    if len(groups) == 1:
        return f"Software each participant began with: {describe(groups[0])}."
    return (
        f"The participants began under {len(groups)} different software versions, which may differ in float "
        f"rounding: {'; '.join(describe(g) for g in groups)}. `summary.json` lists who ran under which."
    )
