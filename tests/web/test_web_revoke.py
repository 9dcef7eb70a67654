"""A new link revokes the old one: the session open on the old token is closed (4401), its trial not saved."""

import json
import time

from web_helpers import AUTH, create

from mindmeld_lfd.study.calibration import DEFAULT_STUDY
from mindmeld_lfd.teachers import Population, Truth
from mindmeld_lfd.web.bot import BotClient, BotResult


def _drive_until(ws, bot: BotClient, result: BotResult, ticks: int, max_messages: int = 5_000) -> None:
    for _ in range(max_messages):
        message = ws.receive()
        assert message["type"] != "websocket.close", message
        for reply in bot.on_message(json.loads(message["text"])):
            ws.send_text(reply)
        if result.ticks >= ticks:
            return
    raise AssertionError(f"not {ticks} ticks within {max_messages} messages")


def _close_of(ws, max_messages: int = 100) -> dict:
    for _ in range(max_messages):
        message = ws.receive()
        if message["type"] == "websocket.close":
            return message
    raise AssertionError(f"no close within {max_messages} messages")


def test_a_new_link_closes_the_session_open_on_the_old_one(make_client, task_set):
    client = make_client()
    state = client.app.state.study
    (link,) = create(client, 1)
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    result = BotResult("p001")
    bot = BotClient(Population(1, seed=3).teacher(0, truth), result)
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        bot.connected()
        _drive_until(ws, bot, result, ticks=30)  # lock-step: the session waits for the answer to tick 30 of task 1
        response = client.post("/api/participants/p001/link", headers=AUTH)
        assert response.status_code == 200
        close = _close_of(ws)
    assert close["code"] == 4401 and "link was replaced" in close["reason"]
    end = time.monotonic() + 10.0
    while state.hub.live() and time.monotonic() < end:  # the session's thread ends at its next step
        time.sleep(0.02)
    assert state.hub.live() == {}
    assert len(state.store.trials(DEFAULT_STUDY)) == 0  # task 1, cut at tick 30, was not saved
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:  # the old link is refused from now on
        assert _close_of(ws)["code"] == 4401
    new = response.json()["token"]
    with client.websocket_connect(f"/ws?token={new}") as ws:  # the new one resumes at task 1
        hello = json.loads(ws.receive_text())
        assert hello["participant"] == "p001" and hello["progress"]["done"] == 0
        assert json.loads(ws.receive_text())["type"] == "trial"


def test_a_connection_waiting_for_its_turn_is_refused_when_its_link_is_replaced():
    import asyncio

    from mindmeld_lfd.web.state import REVOKED, Hub, Turn

    class Busy:  # a session whose thread does not end (say, still training a policy)
        @staticmethod
        def start():
            pass

        class thread:
            @staticmethod
            def is_alive():
                return True

        class channel:
            sent = []

            @classmethod
            def send(cls, item):
                cls.sent.append(item)

            @staticmethod
            def close(reason):
                pass

    async def scenario():
        hub = Hub(wait=5.0)
        first = await hub.acquire("p001")
        assert isinstance(first, Turn) and hub.start(first, Busy) is None
        waiting = asyncio.create_task(hub.acquire("p001"))  # a second tab: waits for the busy session
        await asyncio.sleep(0.1)
        assert not waiting.done()
        assert hub.revoke("p001") is False  # stopped already (asked by the waiting connection)
        return await asyncio.wait_for(waiting, 2.0)

    assert asyncio.run(scenario()) is REVOKED


def test_a_link_replaced_while_its_connection_takes_its_turn_does_not_start(make_client, monkeypatch):
    client = make_client()
    state = client.app.state.study
    (link,) = create(client, 1)
    acquire = state.hub.acquire

    async def replaced_meanwhile(participant, **options):  # the new link comes after this token was checked
        state.registry.issue(participant)
        return await acquire(participant, **options)

    monkeypatch.setattr(state.hub, "acquire", replaced_meanwhile)
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        assert json.loads(ws.receive_text())["type"] == "hello"
        after = ws.receive()  # without the check after the turn: the session starts and sends its first trial
    assert after["type"] == "websocket.close" and after["code"] == 4401 and "link was replaced" in after["reason"]
    assert state.hub.live() == {} and len(state.store.trials(DEFAULT_STUDY)) == 0


def test_a_link_replaced_between_the_turn_s_check_and_its_start_closes_with_the_revoked_code(make_client, monkeypatch):
    """The new link comes while the connection is between its token check after taking its turn and the hub's
    start (a slow lookup): the hub refuses to start the turn, and the socket says why as a revocation (4401), not as
    a newer connection of the same link (4409)."""
    client = make_client()
    state = client.app.state.study
    (link,) = create(client, 1)
    lookup, calls, issued = state.registry.participant, [], []

    def slow(token):  # the second lookup is the check after hub.acquire: it answers, then the new link comes
        calls.append(token)
        answer = lookup(token)
        if len(calls) == 2:
            response = client.post("/api/participants/p001/link", headers=AUTH)
            issued.append(response.status_code)
        return answer

    monkeypatch.setattr(state.registry, "participant", slow)
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        assert json.loads(ws.receive_text())["type"] == "hello"
        close = _close_of(ws)
    assert issued == [200] and len(calls) == 2
    assert close["code"] == 4401 and "link was replaced" in close["reason"]
    assert state.hub.live() == {} and len(state.store.trials(DEFAULT_STUDY)) == 0
