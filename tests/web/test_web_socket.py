"""The participant socket: a synthetic teacher over it records exactly what it records in simulation."""

import json
import time

import numpy as np
import pytest
from web_helpers import AUTH, create, run_over_socket

from mindmeld_lfd.teachers import Population, Truth, record_calibration


def _teacher(task_set, index=0, seed=7):
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    return Population(index + 1, seed=seed).teacher(index, truth)


def test_a_synthetic_teacher_over_the_socket_records_what_the_simulation_records(make_client, task_set):
    client = make_client()
    link = create(client)[0]
    result, close = run_over_socket(client, link["token"], _teacher(task_set))
    assert close["code"] == 1000 and result.complete and result.trials_saved == 16
    assert result.ticks == sum(t.rollout.length for t in task_set.tasks)
    store = client.app.state.study.store
    ticks = store.ticks("mindmeld-calibration", kind="calibration")
    expected, _ = record_calibration(Population(1, seed=7), task_set, seed=0)
    merged = ticks.merge(expected, left_on=["task", "tick"], right_on=["task", "step"])
    assert len(merged) == len(expected) == len(ticks)
    np.testing.assert_array_equal(merged["label"], merged["label_0"])  # lock-step: every tick its own answer
    np.testing.assert_array_equal(merged["optimal"], merged["truth_0"])
    progress = client.get("/api/participants", headers=AUTH).json()["participants"][0]
    assert progress == {
        "participant": "p001",
        "group": "calibration",
        "status": "complete",
        "done": 16,
        "total": 16,
        "connected": False,
        "task": None,
        "tick": None,
    }


def test_a_reconnect_resumes_at_the_task_in_progress_without_duplicates(make_client, task_set):
    client = make_client()
    link = create(client)[0]
    first = task_set.tasks[0].rollout.length + task_set.tasks[1].rollout.length
    result, close = run_over_socket(client, link["token"], _teacher(task_set), stop_after_ticks=first + 20)
    assert close is None  # left in the middle of task_03
    store = client.app.state.study.store
    for _ in range(200):  # the server notices the socket is gone (bounded wait)
        if not client.app.state.study.hub.live():
            break
        time.sleep(0.01)
    assert sorted(store.trials("mindmeld-calibration")["task"]) == ["task_01", "task_02"]
    result, close = run_over_socket(client, link["token"], _teacher(task_set))
    assert close["code"] == 1000 and result.trials_saved == 14
    trials = store.trials("mindmeld-calibration")
    assert len(trials) == 16 and trials["task"].is_unique
    expected, _ = record_calibration(Population(1, seed=7), task_set, seed=0)
    got = store.ticks("mindmeld-calibration")
    task_3 = got[got["task"] == "task_03"]["label"].to_numpy()
    np.testing.assert_array_equal(task_3, expected[expected["task"] == "task_03"]["label_0"].to_numpy())


def test_an_unknown_or_revoked_token_is_closed_with_4401(make_client, task_set):
    client = make_client()
    link = create(client)[0]
    for token in ("", "x" * 43, "a" * 5000, link["token"] + "x"):
        with client.websocket_connect(f"/ws?token={token}") as ws:
            close = ws.receive()
            assert close["type"] == "websocket.close" and close["code"] == 4401
    renewed = client.post(f"/api/participants/{link['participant']}/link", headers=AUTH).json()
    assert renewed["participant"] == "p001" and renewed["token"] != link["token"]
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        assert ws.receive()["code"] == 4401
    with client.websocket_connect(f"/ws?token={renewed['token']}") as ws:
        assert json.loads(ws.receive()["text"])["type"] == "hello"


def test_a_second_connection_replaces_the_first(make_client, task_set):
    client = make_client()
    link = create(client)[0]
    with client.websocket_connect(f"/ws?token={link['token']}") as old:
        assert json.loads(old.receive_text())["type"] == "hello"
        assert json.loads(old.receive_text())["task"] == "task_01"
        with client.websocket_connect(f"/ws?token={link['token']}") as new:
            assert json.loads(new.receive_text())["type"] == "hello"
            close = old.receive()
            assert close["type"] == "websocket.close" and close["code"] == 4409
            assert json.loads(new.receive_text())["task"] == "task_01"


def test_real_time_holds_the_last_wheel_and_does_not_wait_for_answers(make_client, task_set):
    client = make_client(time_scale=1.0)
    link = create(client)[0]
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        assert json.loads(ws.receive_text())["lock_step"] is False
        assert json.loads(ws.receive_text())["type"] == "trial"
        ws.send_text(json.dumps({"type": "wheel", "wheel": 123.0}))
        ws.send_text('{"type": "start"}')
        assert json.loads(ws.receive_text())["type"] == "countdown"
        ticks = [json.loads(ws.receive_text()) for _ in range(3)]  # never answered: the server steps on at 10 Hz
        assert [t["tick"] for t in ticks] == [0, 1, 2]
        channel = client.app.state.study.hub.live()["p001"].channel
        assert channel.wheel == 123.0 and channel.answered == -1


@pytest.mark.parametrize(
    "message, code",
    [
        ('{"type": "wheel", "wheel": 5.0, "tick": 3}', 1008),  # an answer to a tick not shown yet
        (b"\x00\x01", 1003),
        ('{"type": "wheel", "wheel": 540.01}', 1007),
    ],
)
def test_a_message_out_of_step_or_shape_closes_the_socket_with_a_reason(make_client, task_set, message, code):
    client = make_client()
    link = create(client)[0]
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        ws.receive_text(), ws.receive_text()
        ws.send_text('{"type": "start"}')
        assert json.loads(ws.receive_text())["type"] == "countdown"
        assert json.loads(ws.receive_text())["tick"] == 0
        ws.send_bytes(message) if isinstance(message, bytes) else ws.send_text(message)
        close = ws.receive()
        assert close["type"] == "websocket.close" and close["code"] == code and close["reason"]
    assert len(client.app.state.study.store.trials("mindmeld-calibration")) == 0


def test_too_many_messages_close_the_socket(make_client, task_set):
    client = make_client(rate_limit=20.0)
    link = create(client)[0]
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        ws.receive_text(), ws.receive_text()
        for _ in range(25):
            ws.send_text('{"type": "wheel", "wheel": 1.0}')
        close = ws.receive()
        assert (
            close["type"] == "websocket.close" and close["code"] == 1008 and "20 messages per second" in close["reason"]
        )
