"""Bots and people in one study: ``POST /api/participants`` takes ``"synthetic": true``, the progress API and page
show who is a bot, and ``mindmeld-lfd bot`` marks the participants it creates."""

import json

import pytest
from web_helpers import AUTH, EXPERIMENTER, create

STUDY = "mindmeld-calibration"


def _create(client, body):
    return client.post("/api/participants", json=body, headers=AUTH)


def test_the_api_stores_bots_as_synthetic_and_the_progress_shows_them(make_client):
    client = make_client()
    people = create(client, 2)
    response = _create(client, {"count": 3, "synthetic": True})
    assert response.status_code == 201, response.text
    bots = response.json()["participants"]
    more = _create(client, {"count": 1, "synthetic": False}).json()["participants"]
    assert [p["participant"] for p in people + bots + more] == ["p001", "p002", "p003", "p004", "p005", "p006"]
    stored = client.app.state.study.store.participants(STUDY).set_index("participant")["synthetic"]
    assert stored.to_dict() == {"p001": False, "p002": False, "p003": True, "p004": True, "p005": True, "p006": False}
    progress = client.get("/api/participants", headers=AUTH).json()["participants"]
    assert {p["participant"]: p["synthetic"] for p in progress} == stored.to_dict()
    page = client.get("/experimenter.html").text
    assert "<th>person or bot</th>" in page and 'p.synthetic ? "bot" : "person"' in page


@pytest.mark.parametrize("value", ["yes", 1, 0, None, [True], {"a": 1}])
def test_a_synthetic_flag_that_is_not_a_boolean_is_a_422_naming_it(make_client, value):
    client = make_client()
    response = _create(client, {"count": 1, "synthetic": value})
    assert response.status_code == 422, response.text
    (problem,) = response.json()["detail"]
    assert problem == {"loc": ["body", "synthetic"], "msg": "Input should be a valid boolean"}
    assert client.app.state.study.store.participants(STUDY).empty


def test_the_bot_command_creates_participants_marked_synthetic(live_server, task_dir, capsys):
    """Two bots of ``mindmeld-lfd bot`` run the calibration protocol over the socket beside a person created by
    the experimenter: the bots' participants are synthetic, the person is not."""
    from mindmeld_lfd.cli import main

    url, state = live_server
    person = state.store.enrol(STUDY, 1, lambda names: state.protocol.add(names, None))  # as the page creates one
    status = main(["bot", "--url", url, "--participants", "2", "--token", EXPERIMENTER, "--tasks", str(task_dir),
                   "--timeout", "120"])  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert status == 0 and summary["complete"] == 2 and [b["participant"] for b in summary["bots"]] == ["p002", "p003"]
    people = state.store.participants(STUDY).set_index("participant")
    assert person == ["p001"]
    assert people["synthetic"].to_dict() == {"p001": False, "p002": True, "p003": True}
    assert people.loc[["p002", "p003"], "status"].tolist() == ["complete", "complete"]
