"""analysis.software: participants grouped by the software of their latest begin event, and the report's line."""

import json

import pandas as pd

from mindmeld_lfd.analysis.software import software_changes, software_groups, software_text

OLD = {"numpy": "2.4.6", "scipy": "1.17.1", "torch": "2.13.0", "pandas": "3.1.2"}
NEW = {**OLD, "numpy": "2.5.0"}


def _events(rows):
    return pd.DataFrame([{"participant": p, "kind": kind, "payload": json.dumps(payload)} for p, kind, payload in rows])


def test_each_participant_counts_under_its_latest_begin_and_the_groups_are_named():
    events = _events(
        [
            ("p1", "begin", {"reset": False}),  # begun before versions were kept, then redone under NEW
            ("p1", "feedback", {"software": OLD}),  # only begin events count
            ("p1", "begin", {"reset": True, "software": NEW}),
            ("p2", "begin", {"reset": False, "software": OLD}),
            ("p3", "begin", {"reset": False, "software": OLD}),
            ("p4", "begin", {"reset": False}),
        ]
    )
    groups = software_groups(events)
    assert groups == [
        {"software": OLD, "participants": ["p2", "p3"]},  # the largest group first
        {"software": NEW, "participants": ["p1"]},
        {"software": None, "participants": ["p4"]},
    ]
    text = software_text(groups)
    assert text.startswith("The participants began under 3 different software versions")
    assert "numpy 2.4.6, scipy 1.17.1, torch 2.13.0, pandas 3.1.2 (2 participants)" in text
    assert "numpy 2.5.0" in text and "versions not recorded (1 participant)" in text


def test_one_group_is_one_plain_line_and_no_begin_events_say_nothing():
    groups = software_groups(_events([("p1", "begin", {"software": OLD}), ("p2", "begin", {"software": OLD})]))
    assert software_text(groups) == (
        "Software each participant began with: numpy 2.4.6, scipy 1.17.1, torch 2.13.0, pandas 3.1.2 (2 participants)."
    )
    assert software_groups(_events([("p1", "feedback", {})])) == [] and software_text([]) == ""
    old_store = software_groups(_events([("p1", "begin", {"reset": False}), ("p2", "begin", {"reset": False})]))
    assert software_text(old_store) == "Software versions not recorded: the 2 participants began before they were kept."
    assert software_groups(None) == []


def test_a_hand_written_begin_event_that_is_not_an_object_counts_as_not_recorded():
    events = pd.DataFrame({"participant": ["p1", "p2"], "kind": ["begin", "begin"], "payload": ["null", "[1, 2]"]})
    assert software_groups(events) == [{"software": None, "participants": ["p1", "p2"]}]


def test_a_resume_under_other_software_is_named_until_the_participant_begins_again():
    events = _events(
        [
            ("p1", "begin", {"software": OLD}),
            ("p1", "software", {"software": NEW}),  # resumed by an upgraded server
            ("p2", "begin", {"software": OLD}),
            ("p2", "software", {"software": NEW}),
            ("p2", "begin", {"reset": True, "software": NEW}),  # then redone from the start: all NEW
        ]
    )
    assert software_changes(events) == {"p1": ["numpy 2.4.6 -> 2.5.0"]}
    text = software_text(software_groups(events), software_changes(events))
    assert text.endswith(" p1 was resumed under other software (numpy 2.4.6 -> 2.5.0).")
    assert software_changes(None) == {}
