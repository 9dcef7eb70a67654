"""The experimenter's listing (``GET /api/participants``) carries each participant's stored condition order, so the
experimenter page shows a condition column and how many people each condition has."""

from web_helpers import AUTH

from mindmeld_lfd.study.counterbalance import condition_orders
from mindmeld_lfd.web.protocol_inputs import StudyOptions

STUDY = "mindmeld-study"


def _create(client, body):
    response = client.post("/api/participants", json=body, headers=AUTH)
    assert response.status_code == 201, response.text
    return [p["participant"] for p in response.json()["participants"]]


def test_the_listing_carries_each_participants_counterbalanced_order(make_client, tmp_path):
    client = make_client(protocol=STUDY, study=STUDY, study_options=StudyOptions(iterations=1), seed=3)
    calibration = _create(client, {"count": 2, "group": "calibration"})
    people = _create(client, {"count": 3, "group": "test"})
    test = people + _create(client, {"count": 2, "group": "test", "synthetic": True})  # bots get orders too
    store = client.app.state.study.store
    store.begin_participant(STUDY, test[0])
    store.mark_complete(STUDY, test[0])
    listing = client.get("/api/participants", headers=AUTH).json()["participants"]
    by_name = {p["participant"]: p for p in listing}
    assert [p["participant"] for p in listing] == calibration + test == [f"p00{i}" for i in range(1, 8)]
    # the test group in order of enrolment: the counterbalancing sequence of seed 3, across the two requests
    expected = {name: ",".join(order) for name, order in zip(test, condition_orders(5, seed=3))}
    expected |= {name: "" for name in calibration}  # no condition: the calibration group
    assert {p: row["condition_order"] for p, row in by_name.items()} == expected
    assert all(sorted(expected[name].split(",")) == ["bc", "dagger", "mindmeld"] for name in test)
    # beside the status and the bot flag it is listed with
    assert by_name[test[0]]["status"] == "complete" and by_name[test[1]]["status"] == "pending"
    assert [by_name[name]["synthetic"] for name in test] == [False, False, False, True, True]
    # the same strings `study status` counts by_condition
    counted = store.status(STUDY)["participants"]["by_condition"]
    assert sum(c["pending"] + c["in_progress"] + c["complete"] for c in counted.values()) == 7
    assert counted["none"] == {"pending": 2, "in_progress": 0, "complete": 0, "synthetic": 0}
    first = expected[test[0]]
    assert counted[first]["complete"] == 1
    assert sum(c["synthetic"] for c in counted.values()) == 2


def test_the_experimenter_page_has_a_condition_column_and_counts(make_client):
    page = make_client().get("/experimenter.html").text
    assert "<th>group</th><th>condition</th><th>person or bot</th>" in page
    assert '<p id="conditions"></p>' in page and "esc(p.condition_order || NO_CONDITION)" in page
