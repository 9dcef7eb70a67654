"""The malformed part: bad socket messages, foreign, revoked and malformed tokens, and bad HTTP requests
against one server; server errors (5xx, close code 1011), rows written, ``PRAGMA integrity_check``."""

from __future__ import annotations

import asyncio
import sqlite3
from pathlib import Path

import httpx

from bench.web.harness import STUDY, TOKEN, Server, participant_kinds
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.web.bot import Experimenter, socket_url

BAD_MESSAGES = [
    "{", "[]", "null", '{"type": "wheel"}', '{"type": "wheel", "wheel": "1"}', '{"type": "wheel", "wheel": NaN}',
    '{"type": "wheel", "wheel": Infinity}', '{"type": "wheel", "wheel": 541}', '{"type": "wheel", "wheel": true}',
    '{"type": "wheel", "wheel": 1, "tick": -1}', '{"type": "wheel", "wheel": 1, "x": 1}', '{"type": "go"}',
    '{"type": "wheel", "wheel": 1, "tick": 99}', '{"type": "wheel", "wheel": ' + "9" * 3000 + "}",
]  # fmt: skip
BAD_BODIES = [b"{", b"[]", b'{"count": "1"}', b'{"count": NaN}', b'{"count": 0}', b'{"count": 1, "x": 0}', b"{" * 20000]


def malformed(tasks: Path, count: int, tmp: Path) -> dict:
    import websockets

    db = tmp / "malformed.db"
    server = Server(db, tasks, 1000.0)
    server.start()
    try:
        link = Experimenter(server.url, TOKEN).create_participants(1, synthetic=True)[0]  # a client, not a person
        revoked = link["token"]
        link = {**link, "token": Experimenter(server.url, TOKEN).new_link(link["participant"])["token"]}
        foreign = ["x" * 43, revoked, "", "%00" * 10, "a" * 5000]
        codes: dict[int, int] = {}

        async def run():
            for i in range(count):
                if i % 10 == 9:  # a foreign, replayed (revoked) or malformed token
                    token = foreign[(i // 10) % len(foreign)]
                    try:
                        async with websockets.connect(socket_url(server.url, token), max_size=1 << 16) as ws:
                            while True:
                                await ws.recv()
                    except websockets.ConnectionClosed:
                        pass
                    except websockets.InvalidStatus as error:  # an HTTP answer instead of a socket
                        codes[error.response.status_code] = codes.get(error.response.status_code, 0) + 1
                        continue
                    codes[ws.close_code] = codes.get(ws.close_code, 0) + 1
                    continue
                async with websockets.connect(socket_url(server.url, link["token"])) as ws:
                    for _ in range(2):  # hello, trial
                        await ws.recv()
                    await ws.send('{"type": "start"}')
                    for _ in range(2):  # countdown, tick 0
                        await ws.recv()
                    await ws.send(BAD_MESSAGES[i % len(BAD_MESSAGES)])
                    try:
                        while True:
                            await ws.recv()
                    except websockets.ConnectionClosed:
                        pass
                    codes[ws.close_code] = codes.get(ws.close_code, 0) + 1

        asyncio.run(run())
        statuses: dict[int, int] = {}
        with httpx.Client(base_url=server.url, trust_env=False, timeout=10) as client:
            for i in range(count):
                foreign = i % 5 == 4
                response = client.post(
                    "/api/participants",
                    content=BAD_BODIES[i % len(BAD_BODIES)],
                    headers={
                        "Authorization": "Bearer " + ("x" * 30 if foreign else TOKEN),
                        "Content-Type": "application/json",
                    },
                )
                statuses[response.status_code] = statuses.get(response.status_code, 0) + 1
        with StudyStore.open(db) as store:
            participants = len(store.participants(STUDY))
            trials = len(store.trials(STUDY))
        with sqlite3.connect(db) as connection:
            integrity = connection.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        server.stop()
    return {
        "socket_messages": count,
        "close_codes": dict(sorted(codes.items())),
        "http_requests": count,
        "statuses": dict(sorted(statuses.items())),
        "server_errors": codes.get(1011, 0) + sum(n for c, n in {**codes, **statuses}.items() if 500 <= c < 600),
        "participants_written": participants - 1,
        "trials_written": trials,
        "integrity": integrity,
        "participants": participant_kinds(db),
    }
