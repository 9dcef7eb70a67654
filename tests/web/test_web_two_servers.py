"""Two real server processes on one database (two ``serve`` on one SQLite file; two sites on one PostgreSQL
database): enrolments sent to both at once never give one pseudonym twice."""

import asyncio
import json
import subprocess
import time
from collections import Counter

import httpx
import pytest
from web_helpers import AUTH, Server, command, environment

from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.calibration import DEFAULT_STUDY
from mindmeld_lfd.web.tokens import LINK_EVENT, token_hash

pytestmark = pytest.mark.slow

REQUESTS = 12
"""Enrolment requests, half to each server, all sent at once."""


@pytest.fixture
def two_servers():
    """Two ``serve`` processes on one database, started side by side (each start takes seconds)."""
    servers = []

    def start(db, tasks):
        servers.extend(Server(db, tasks, 1000) for _ in range(2))
        for server in servers:
            server.process = subprocess.Popen(command(*server.args), env=environment(), stderr=subprocess.PIPE,
                                              text=True)  # fmt: skip
        for server in servers:
            _wait_until_up(server, timeout=120.0)
        return servers

    yield start
    for server in servers:
        server.stop()


def _wait_until_up(server: Server, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert server.process.poll() is None, server.process.stderr.read()
        try:
            if httpx.get(server.url + "/api/health", timeout=1.0, trust_env=False).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise AssertionError(f"the server at {server.url} did not answer within {timeout} s")


async def _enrol_at_once(urls: list[str]) -> list[tuple[str, int, list[dict]]]:
    """REQUESTS enrolments (1, 2 or 3 participants each), alternately to each server, all at once."""
    async with httpx.AsyncClient(timeout=60.0, trust_env=False) as client:

        async def one(i):
            url = urls[i % len(urls)]
            response = await client.post(f"{url}/api/participants", json={"count": 1 + i % 3}, headers=AUTH)
            return url, response.status_code, response.json().get("participants", [])

        return await asyncio.gather(*(one(i) for i in range(REQUESTS)))


def _check_enrolments(db: str, results) -> None:
    assert [status for _, status, _ in results] == [201] * REQUESTS
    given = [p["participant"] for _, _, people in results for p in people]
    wanted = sum(1 + i % 3 for i in range(REQUESTS))  # 24
    assert len(given) == wanted
    assert Counter(given).most_common(1)[0][1] == 1, Counter(given).most_common(3)  # no name given twice
    assert sorted(given) == [f"p{n:03d}" for n in range(1, wanted + 1)]  # and no gap
    with StudyStore.open(db) as store:
        stored = store.participants(DEFAULT_STUDY)["participant"].tolist()
        events = store.events(DEFAULT_STUDY)
    assert sorted(stored) == sorted(given)  # each in the store once
    links = events[events["kind"] == LINK_EVENT]
    assert links.groupby("participant").size().to_dict() == dict.fromkeys(given, 1)  # one link each: no two people
    hashes = {row.participant: json.loads(row.payload)["token_sha256"] for row in links.itertuples()}
    assert {p["participant"]: token_hash(p["token"]) for _, _, people in results for p in people} == hashes


def _hello(url: str, token: str) -> dict:
    """The first message of a participant's socket (``hello``, or a close)."""
    import websockets
    from web_helpers import next_message, socket_address

    async def first():
        async with websockets.connect(socket_address(url, token), open_timeout=10.0) as ws:
            return await next_message(ws, timeout=10.0)

    return asyncio.run(first())


def test_two_sqlite_servers_never_enrol_one_name_twice(tmp_path, task_dir, two_servers):
    db = str(tmp_path / "study.db")
    servers = two_servers(db, str(task_dir))
    results = asyncio.run(_enrol_at_once([s.url for s in servers]))
    _check_enrolments(db, results)
    # a link works on the server that gave it (and on the other: tests/web/test_web_links_across_servers.py)
    url, _, people = results[0]
    assert _hello(url, people[0]["token"])["participant"] == people[0]["participant"]


def test_two_postgresql_sites_never_enrol_one_name_twice(postgres_url, task_dir, two_servers):
    servers = two_servers(postgres_url, str(task_dir))
    results = asyncio.run(_enrol_at_once([s.url for s in servers]))
    _check_enrolments(postgres_url, results)
