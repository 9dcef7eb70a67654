"""The participant socket: a synthetic teacher over it records exactly what it records in simulation."""

import asyncio
import json
import logging
import threading
import time

import httpx
import numpy as np
import pytest
from web_helpers import AUTH, create, next_message, run_over_socket, socket_address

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
        "condition_order": "",  # the calibration protocol gives nobody a condition
        "population_seed": None,  # a person: no synthetic population
        "status": "complete",
        "done": 16,
        "total": 16,
        "connected": False,
        "task": None,
        "tick": None,
        "synthetic": False,  # created on the experimenter API without the flag: a person's link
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


class _SlowToFinish:
    """``protocol.run`` wrapped: each session thread, once its protocol stops, waits for ``gate`` (at most 20 s)
    before it ends -- as one training a policy when its participant reloads -- and the threads running at once
    are counted (``peak``)."""

    def __init__(self, run):
        self.run, self.gate, self.lock = run, threading.Event(), threading.Lock()
        self.running = self.peak = self.calls = 0

    def __call__(self, participant, person):
        with self.lock:
            self.running += 1
            self.calls += 1
            self.peak = max(self.peak, self.running)
        try:
            self.run(participant, person)
        finally:
            self.gate.wait(20.0)
            with self.lock:
                self.running -= 1


def _post_participant(url):
    response = httpx.post(url + "/api/participants", json={"count": 1}, headers=AUTH, timeout=30, trust_env=False)
    assert response.status_code == 201, response.text
    return response.json()["participants"][0]


@pytest.fixture
def held_session(live_server, monkeypatch):
    """``(url, state, link, slow)``: one participant of a live server whose session threads are held at their end
    (:class:`_SlowToFinish`) until ``slow.gate`` is set -- at the latest when the test ends."""
    url, state = live_server
    link = _post_participant(url)
    slow = _SlowToFinish(state.protocol.run)
    monkeypatch.setattr(state.protocol, "run", slow)
    yield url, state, link, slow
    slow.gate.set()


def test_connections_at_once_for_one_participant_never_run_two_sessions(held_session):
    """A reload while the old session's thread is still busy, then another: the newest connection wins, every
    older one is closed with 4409, the newest starts only once the old thread has ended; one thread at a time."""
    import websockets

    url, state, link, slow = held_session
    state.hub.TELL_AFTER = 0.0  # a waiting connection is told so at once (this app only)

    async def scenario():
        seen = {}
        address = socket_address(url, link["token"])
        async with websockets.connect(address) as a:
            seen["a"] = [(await next_message(a))["type"], (await next_message(a)).get("task")]
            async with websockets.connect(address) as b:
                seen["b"] = [(await next_message(b))["type"]]
                seen["a"].append((await next_message(a)).get("code"))  # replaced
                seen["b"].append((await next_message(b)).get("step"))  # waits: a's thread is still busy
                async with websockets.connect(address) as c:
                    seen["c"] = [(await next_message(c))["type"]]
                    seen["b"].append((await next_message(b)).get("code"))  # replaced while it waited
                    seen["c"].append((await next_message(c)).get("step"))
                    seen["running while c waits"] = slow.running
                    slow.gate.set()  # a's thread ends: c's turn
                    seen["c"].append((await next_message(c)).get("task"))
                    seen["live"] = list(state.hub.live())
        return seen

    seen = asyncio.run(scenario())
    assert slow.peak == 1 and slow.calls == 2  # a's session and c's, never at once; b's never started
    assert seen["running while c waits"] == 1 and seen["live"] == ["p001"]
    assert seen["a"] == ["hello", "task_01", 4409]
    assert seen["b"] == ["hello", "waiting", 4409]
    assert seen["c"] == ["hello", "waiting", "task_01"]
    events = state.store.events(state.study)
    assert events["kind"].tolist().count("begin") == 1  # begun once, by a's session


def test_a_connection_that_waits_too_long_for_an_older_session_is_told_to_retry(held_session):
    import websockets

    url, state, link, slow = held_session
    state.hub.wait = 0.3  # this app only

    async def scenario():
        seen = {}
        address = socket_address(url, link["token"])
        async with websockets.connect(address) as a:
            seen["a"] = [(await next_message(a))["type"], (await next_message(a)).get("task")]
            async with websockets.connect(address) as b:
                seen["b"] = [(await next_message(b))["type"], await next_message(b)]
            seen["a"].append((await next_message(a)).get("code"))
        slow.gate.set()
        async with websockets.connect(address) as c:  # the retry, once the old thread has ended
            seen["c"] = [(await next_message(c))["type"], (await next_message(c)).get("task")]
        return seen

    seen = asyncio.run(scenario())
    assert seen["a"] == ["hello", "task_01", 4409]
    assert seen["b"][0] == "hello" and seen["b"][1]["code"] == 1013 and "try again" in seen["b"][1]["reason"]
    assert seen["c"] == ["hello", "task_01"]
    assert slow.peak == 1 and slow.calls == 2


class _Errors(logging.Handler):
    """The records at ERROR or above of the loggers it is attached to."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.records = []

    def emit(self, record):
        self.records.append(record)


def test_a_client_that_goes_away_is_no_error_and_an_error_of_ours_still_is(live_server, monkeypatch):
    """A protocol that sends all the time (as real-time ticks do): clients that close the socket, or drop the
    connection, while messages are on their way log nothing at ERROR; a send that fails for a bug of ours does."""
    import websockets
    from pydantic import BaseModel

    from mindmeld_lfd.web.messages import NoticeMessage

    class Broken(BaseModel):
        def model_dump_json(self, **options):
            raise ValueError("a bug of ours")

    url, state = live_server
    errors = _Errors()
    for name in ("uvicorn.error", "mindmeld_lfd"):  # uvicorn's logger does not propagate to the root
        monkeypatch.setattr(logging.getLogger(name), "handlers", [*logging.getLogger(name).handlers, errors])
    chatty = {"broken": False}

    def run(participant, person):
        channel = person.teacher.channel
        for i in range(2000):  # at most 10 s; channel.sleep raises SessionClosed once the socket is gone
            channel.send(Broken() if chatty["broken"] and i == 3 else NoticeMessage(step="test", text=str(i)))
            channel.sleep(0.005)

    monkeypatch.setattr(state.protocol, "run", run)
    links = [_post_participant(url) for _ in range(3)]

    def ended(records=0):  # bounded: the sessions end once their sockets are gone (and the error is logged)
        end = time.monotonic() + 20
        while (state.hub.live() or len(errors.records) < records) and time.monotonic() < end:
            time.sleep(0.01)

    async def leave(token, how):
        async with websockets.connect(socket_address(url, token)) as ws:
            kinds = [(await next_message(ws))["type"] for _ in range(5)]
            if how == "abort":
                ws.transport.abort()  # a lost network or a killed browser: no close frame
            else:
                await ws.close()  # a reload or a closed tab: the close handshake
        return kinds

    closed = asyncio.run(leave(links[0]["token"], "close"))
    aborted = asyncio.run(leave(links[1]["token"], "abort"))
    ended()
    assert closed == aborted == ["hello"] + ["notice"] * 4
    assert [r.getMessage() for r in errors.records] == []
    chatty["broken"] = True

    async def broken(token):
        async with websockets.connect(socket_address(url, token)) as ws:
            return [(await next_message(ws)).get("type") for _ in range(6)]

    got = asyncio.run(broken(links[2]["token"]))
    ended(records=1)  # and an error of the first two, logged late, would be counted here too
    assert got[:4] == ["hello", "notice", "notice", "notice"] and got[-1] == "close"
    assert len(errors.records) == 1 and "Exception in ASGI application" in errors.records[0].getMessage()
    assert errors.records[0].exc_info[0] is ValueError


def test_a_sessions_thread_sending_after_the_server_loop_closed_drops_the_message_quietly():
    """A session thread still training when the server shuts down sends into a closed loop: dropped, not raised (it
    used to end the thread in a 'session failed' traceback); into a running loop the message arrives."""
    from mindmeld_lfd.web.socket import _sender

    loop = asyncio.new_event_loop()
    try:
        outbox = asyncio.Queue()
        send = _sender(loop, outbox)
        thread = threading.Thread(target=send, args=("a notice",))
        thread.start()
        thread.join(10)
        loop.run_until_complete(asyncio.sleep(0))  # runs the put the thread scheduled
        assert outbox.get_nowait() == "a notice"
    finally:
        loop.close()
    send("after the shutdown")  # no RuntimeError('Event loop is closed')
    assert outbox.empty()
