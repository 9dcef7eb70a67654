"""What every part of the study app benchmark shares: a ``serve`` process on a free loopback port, started,
killed and stopped; real-time bots driving it, timing each tick's arrival; the lateness percentiles."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from mindmeld_lfd.web.bot import BotClient, BotResult, Experimenter, bot_teachers, socket_url

TOKEN = "bench-experimenter-token"
STUDY = "mindmeld-calibration"
"""The study each part's server runs (``serve``'s default protocol and its study name)."""


def create_bots(url: str, count: int, seed: int) -> list[dict]:
    """``count`` new participants for bots of population ``seed``, created as ``mindmeld-lfd bot`` creates them:
    stored as synthetic teachers with their population's seed (a ``synthetic`` event), never as people."""
    return Experimenter(url, TOKEN).create_participants(count, synthetic=True, population_seed=seed)


def participant_kinds(db: Path) -> dict:
    """``{"total", "synthetic"}``: the participants of the part's database and how many of them the store marks
    synthetic (every one: a benchmark has no people)."""
    from mindmeld_lfd.store import StudyStore

    with StudyStore.open(db) as store:
        people = store.participants(STUDY)
    return {"total": int(len(people)), "synthetic": int(people["synthetic"].sum())}


class Server:
    """A ``mindmeld_lfd.cli serve`` process on a free loopback port, experimenter token :data:`TOKEN`."""

    def __init__(self, db: Path, tasks: Path, time_scale: float, countdown: float = 0.0):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.args = [sys.executable, "-m", "mindmeld_lfd.cli", "serve", "--db", str(db), "--tasks", str(tasks),
                     "--port", str(self.port), "--experimenter-token", TOKEN, "--time-scale", str(time_scale),
                     "--countdown", str(countdown)]  # fmt: skip
        self.process = None

    def start(self) -> float:
        started = time.monotonic()
        self.log = tempfile.NamedTemporaryFile("w+", prefix="bench_web_server_", suffix=".log", delete=False)
        self.process = subprocess.Popen(self.args, stderr=self.log)
        while time.monotonic() - started < 300:
            if self.process.poll() is not None:
                self.log.seek(0)
                raise SystemExit(f"the server exited with {self.process.returncode}: {self.log.read()[-2000:]}")
            try:
                if httpx.get(self.url + "/api/health", timeout=1, trust_env=False).status_code == 200:
                    return time.monotonic() - started
            except httpx.HTTPError:
                time.sleep(0.05)
        raise SystemExit(f"the server did not start within 300 s (log {self.log.name})")

    def kill(self) -> None:
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=30)

    def stop(self) -> None:
        if self.process and self.process.poll() is None:
            self.process.terminate()
            self.process.wait(timeout=30)


def drive(server: Server, task_set, bots: int, seconds: float, first_teacher: int = 0) -> dict:
    """``bots`` new participants at the server's pace for ``seconds``: each tick's arrival time and lateness
    (against the trial's first tick + k x 100 ms), ticks received, tick numbers missing (dropped)."""
    import websockets

    links = create_bots(server.url, bots, 0)
    teachers = bot_teachers(bots + first_teacher, 0, task_set)[first_teacher:]  # the people of seed 0
    arrivals, lateness, dropped, ticks = [], [], 0, 0

    async def one(link, teacher):
        nonlocal dropped, ticks
        client = BotClient(teacher, BotResult(link["participant"]))
        end = time.monotonic() + seconds
        async with websockets.connect(socket_url(server.url, link["token"])) as ws:
            first, last_tick = None, -1
            while time.monotonic() < end:
                try:
                    text = await asyncio.wait_for(ws.recv(), timeout=max(0.01, end - time.monotonic()))
                except TimeoutError:
                    break
                now = time.monotonic()
                message = json.loads(text)
                if message["type"] == "tick":
                    k = message["tick"]
                    if k == 0:
                        first = now
                    elif first is not None:
                        arrivals.append(now)
                        lateness.append(now - (first + 0.1 * k))
                    dropped += max(0, k - last_tick - 1)
                    last_tick, ticks = k, ticks + 1
                elif message["type"] == "trial":
                    first, last_tick = None, -1
                for reply in client.on_message(message):
                    await ws.send(reply)

    async def all_bots():
        await asyncio.gather(*(one(link, teacher) for link, teacher in zip(links, teachers)))

    asyncio.run(all_bots())
    return {"arrivals": np.asarray(arrivals), "lateness_ms": np.asarray(lateness) * 1000, "ticks": ticks,
            "dropped": dropped}  # fmt: skip


def percentiles(late_ms: np.ndarray) -> dict:
    """Tick lateness (ms) summarised: how many ticks were timed, p50, p99 and the largest (NaN for no tick: on a
    loaded machine the bots may not have reached a window, the quiet one before the first export, say)."""
    if late_ms.size == 0:
        return {"ticks_timed": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    return {
        "ticks_timed": int(late_ms.size),
        "p50_ms": float(np.percentile(late_ms, 50)),
        "p99_ms": float(np.percentile(late_ms, 99)),
        "max_ms": float(late_ms.max()),
    }
