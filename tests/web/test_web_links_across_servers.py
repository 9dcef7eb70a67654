"""A participant's link on two servers on one database: the latest link issued, on either server, is the only one
that works on both, and a session open on the other server with the old link is closed 4401 within
``LINK_CHECK`` s; a participant the store finds busy elsewhere (``ParticipantBusyError``) closes 1013 "running
elsewhere", and only that store refusal does."""

import asyncio
import logging
import time

import httpx
import pytest
import websockets
from test_web_two_servers import two_servers  # noqa: F401 - the fixture: two real ``serve`` processes
from web_helpers import AUTH, create, next_message, run_over_socket, socket_address

from mindmeld_lfd.errors import RecordError, StoreError
from mindmeld_lfd.study.calibration import DEFAULT_STUDY
from mindmeld_lfd.web.socket import LINK_CHECK

GRACE = 8.0
"""Wall seconds past LINK_CHECK a replaced link's session on the other server may take to close (a loaded machine)."""


async def _first(url: str, token: str) -> dict:
    """The first message of a participant's socket on ``url`` (``hello``, or a close)."""
    async with websockets.connect(socket_address(url, token), open_timeout=10.0) as ws:
        return await next_message(ws, timeout=10.0)


async def _links_across(a: str, b: str) -> dict:
    """Links issued on ``a`` used on ``b`` (both running): the numbers the test asserts."""
    seen: dict = {}
    async with httpx.AsyncClient(timeout=30.0, trust_env=False) as http:
        response = await http.post(f"{a}/api/participants", json={"count": 1}, headers=AUTH)
        assert response.status_code == 201, response.text
        (first,) = response.json()["participants"]
        response = await http.post(f"{b}/api/participants", json={"count": 1}, headers=AUTH)
        (second,) = response.json()["participants"]
        seen["b_link_on_a"] = (await _first(a, second["token"])).get("participant")
        async with websockets.connect(socket_address(b, first["token"]), open_timeout=10.0) as old:
            hello = await next_message(old, timeout=10.0)
            seen["a_link_on_b"] = hello.get("participant")
            seen["b_session"] = (await next_message(old, timeout=10.0))["type"]  # the first trial: it runs on b
            response = await http.post(f"{a}/api/participants/{first['participant']}/link", headers=AUTH)
            assert response.status_code == 200, response.text
            new = response.json()["token"]
            issued = time.monotonic()
            close = {"type": "silence"}
            for _ in range(50):  # the session on b shows nothing more until it is closed
                close = await next_message(old, timeout=LINK_CHECK + GRACE)
                if close["type"] in ("close", "silence"):
                    break
            seen["b_session_close"] = (close.get("code"), close.get("reason", ""))
            seen["b_session_closed_after"] = time.monotonic() - issued
        seen["old_on_b"] = (await _first(b, first["token"])).get("code")
        seen["old_on_a"] = (await _first(a, first["token"])).get("code")
        seen["new_on_b"] = (await _first(b, new)).get("participant")
        seen["new_on_a"] = (await _first(a, new)).get("participant")
    return seen


def _check_links_across(servers) -> None:
    a, b = (server.url for server in servers)
    seen = asyncio.run(_links_across(a, b))
    assert seen["a_link_on_b"] == "p001" and seen["b_link_on_a"] == "p002"  # a link works on the other server
    assert seen["b_session"] == "trial"
    code, reason = seen["b_session_close"]
    assert code == 4401 and "link was replaced" in reason, seen  # the session on the old link, on the other server
    assert seen["b_session_closed_after"] <= LINK_CHECK + GRACE, seen
    assert seen["old_on_b"] == 4401 and seen["old_on_a"] == 4401  # the old link works on neither
    assert seen["new_on_b"] == "p001" and seen["new_on_a"] == "p001"


@pytest.mark.slow
def test_a_link_issued_or_replaced_on_one_sqlite_server_counts_on_the_other(tmp_path, task_dir, two_servers):  # noqa: F811
    _check_links_across(two_servers(str(tmp_path / "study.db"), str(task_dir)))


@pytest.mark.slow
def test_a_link_issued_or_replaced_at_one_postgresql_site_counts_at_the_other(postgres_url, task_dir, two_servers):  # noqa: F811
    _check_links_across(two_servers(postgres_url, str(task_dir)))


def test_only_a_participant_busy_elsewhere_is_told_running_elsewhere(make_client, tmp_path, task_set, monkeypatch,
                                                                     caplog):  # fmt: skip
    """The store's ParticipantBusyError (another server on the database began the participant between this
    session's read and its begin) closes 1013 "running elsewhere" with a warning; another StoreError closes 1013
    "cannot go on now" with a warning naming it; a RecordError stays a server error (1011, its traceback logged)."""
    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.web.session import ELSEWHERE, STOPPED

    db = tmp_path / "busy.db"
    client = make_client(db=str(db))
    links = create(client, 3)
    store = client.app.state.study.store
    other = StudyStore.open(db)  # the other server's store
    begin = store.begin_participant
    caplog.set_level(logging.INFO, logger="mindmeld_lfd.web")
    refusals = {
        "p001": None,  # the other server was quicker: the store's own ParticipantBusyError
        "p002": StoreError("replaying 'task_01': 3 ticks asked, 2 stored"),
        "p003": RecordError("TrialRecord.steps must be >= 0, got -1"),
    }

    def raced_begin(name, participant, **options):
        if refusals[participant] is not None:
            raise refusals[participant]
        other.begin_participant(name, participant)
        return begin(name, participant, **options)

    monkeypatch.setattr(store, "begin_participant", raced_begin)
    closes = {}
    for link in links:
        result, close = run_over_socket(client, link["token"], None, max_messages=20)
        closes[link["participant"]] = (close["code"], close["reason"], result.ticks)
    other.close()
    assert closes == {"p001": (1013, ELSEWHERE, 0), "p002": (1013, STOPPED, 0),
                      "p003": (1011, "server error: RecordError", 0)}  # fmt: skip
    told = [r for r in caplog.records if r.name == "mindmeld_lfd.web" and r.levelno >= logging.WARNING]
    assert [(r.levelno, bool(r.exc_info)) for r in told] == [(logging.WARNING, False), (logging.WARNING, False),
                                                            (logging.ERROR, True)]  # fmt: skip
    assert "the store refused it (another server on" in told[0].getMessage() and "already in progress" in (
        told[0].getMessage()
    )
    assert told[1].getMessage().endswith("the store refused it: replaying 'task_01': 3 ticks asked, 2 stored")
    assert store.participant(DEFAULT_STUDY, "p001")[1] == "in_progress" and store.trials(DEFAULT_STUDY).empty
