"""Benchmark: the study app's reliability at issue 14's scale, each part bounded in count and time.

Five measurements against a real server process (uvicorn) over loopback (``--parts``):

- **malformed**: ``--malformed`` bad socket messages (every tenth a foreign, revoked or malformed
  token) and as many bad HTTP requests; server errors (5xx or close code 1011), rows written,
  ``PRAGMA integrity_check``;
- **kill**: ``--kills`` times (within ``--kill-budget`` s), a server at time scale 40 is killed with
  SIGKILL while a bot is at a random tick of a trial and restarted on the same database; two bots at
  a time take participants from a pool; after each kill the integrity check, and every trial
  committed before it must be there unchanged; at the end none twice, every complete participant 16;
- **load**: ``--bots`` synthetic participants at real time (10 Hz) for ``--seconds``; per tick, how
  late it reaches the bot compared with its schedule (the trial's first tick + k x 100 ms), and any
  tick number missing from a trial (dropped);
- **capacity**: the load run with more and more bots (``--bots``, + ``--capacity-step``, ... up to
  ``--capacity-most``) until p99 passes 50 ms: the most held below it.
- **export**: the load run on a database ``--export-prefill`` bots have filled, with ``GET /api/export``
  asked back to back in its second half: tick lateness before and during the exports, in one run (its own
  section of BENCHMARKS.md, ``web_export``).

Run: ``.venv/bin/python -m bench.bench_web [--parts malformed,kill,load,capacity,export] [--kills 100]``;
``--print`` prints the section instead of writing BENCHMARKS.md; ``--json FILE`` keeps the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

from bench._record import record
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
from mindmeld_lfd.tasks.io import write_task_set
from mindmeld_lfd.web.bot import BotClient, BotResult, Experimenter, bot_teachers, run_bots, socket_url

COMMAND = ".venv/bin/python -m bench.bench_web"
TOKEN = "bench-experimenter-token"


class Server:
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


def _drive(server: Server, task_set, bots: int, seconds: float, first_teacher: int = 0) -> dict:
    """``bots`` new participants at the server's pace for ``seconds``: each tick's arrival time and lateness
    (against the trial's first tick + k x 100 ms), ticks received, tick numbers missing (dropped)."""
    import websockets

    links = Experimenter(server.url, TOKEN).create_participants(bots)
    teachers = bot_teachers(bots + first_teacher, 0, task_set)[first_teacher:]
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


def _percentiles(late_ms: np.ndarray) -> dict:
    return {
        "ticks_timed": int(late_ms.size),
        "p50_ms": float(np.percentile(late_ms, 50)),
        "p99_ms": float(np.percentile(late_ms, 99)),
        "max_ms": float(late_ms.max()),
    }


def load(tasks: Path, task_set, bots: int, seconds: float, tmp: Path) -> dict:
    server = Server(tmp / "load.db", tasks, 1.0, countdown=0.5)
    server.start()
    try:
        run = _drive(server, task_set, bots, seconds)
    finally:
        server.stop()
    stats = _percentiles(run["lateness_ms"])
    return {"bots": bots, "seconds": seconds, "ticks": run["ticks"], "dropped": run["dropped"],
            **{k: v for k, v in stats.items() if k != "ticks_timed"}}  # fmt: skip


def export_load(tasks: Path, task_set, bots: int, seconds: float, tmp: Path, prefill: int) -> dict:
    """The load run while the experimenter exports: ``prefill`` participants first complete the calibration
    protocol (bots at time scale 1000 on a server of their own), then ``bots`` new ones run at real time on the
    same database for ``seconds``; for the second half of it ``GET /api/export`` is asked back to back. Tick
    lateness is split by arrival: before the first export was asked (quiet) and while exports were being built; the
    first sixth of the run (sessions starting) is in neither."""
    db = tmp / "export.db"
    filler = Server(db, tasks, 1000.0)
    filler.start()
    try:
        links = Experimenter(filler.url, TOKEN).create_participants(prefill)
        results = asyncio.run(run_bots(filler.url, links, bot_teachers(prefill, 0, task_set), reconnect_for=60.0))
    finally:
        filler.stop()
    if not all(r.complete for r in results):
        raise SystemExit(f"the prefill did not complete: {[r.gave_up for r in results if not r.complete]}")
    server = Server(db, tasks, 1.0, countdown=0.5)
    server.start()
    exports: list[tuple[float, int]] = []  # (seconds to build and download, bytes)
    window: dict[str, float] = {}
    refused = 0

    def export_loop(start_at: float, stop_at: float) -> None:
        nonlocal refused
        time.sleep(max(0.0, start_at - time.monotonic()))
        window["start"] = time.monotonic()
        headers = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=server.url, headers=headers, timeout=300, trust_env=False) as client:
            while time.monotonic() < stop_at:
                asked = time.monotonic()
                response = client.get("/api/export")
                if response.status_code == 429:
                    refused += 1
                    time.sleep(0.5)
                    continue
                response.raise_for_status()
                exports.append((time.monotonic() - asked, len(response.content)))
        window["end"] = time.monotonic()

    try:
        began = time.monotonic()
        thread = threading.Thread(target=export_loop, args=(began + seconds / 2, began + seconds), daemon=True)
        thread.start()
        run = _drive(server, task_set, bots, seconds, first_teacher=prefill)
        thread.join(timeout=330)
    finally:
        server.stop()
    if "start" not in window or not exports:
        raise SystemExit("no export finished during the load run; give it more --seconds")
    settled = began + seconds / 6  # the bots' first seconds (connections, first trials) are left out of both rows
    quiet = (run["arrivals"] >= settled) & (run["arrivals"] < window["start"])
    during = (run["arrivals"] >= window["start"]) & (run["arrivals"] <= window["end"])
    trials = sqlite3.connect(db).execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    return {
        "bots": bots,
        "seconds": seconds,
        "prefill_participants": prefill,
        "trials_in_database": int(trials),
        "dropped": run["dropped"],
        "exports": len(exports),
        "refused_429": refused,
        "export_s_median": float(np.median([e[0] for e in exports])),
        "export_mb": round(exports[-1][1] / 1e6, 2),
        "quiet": _percentiles(run["lateness_ms"][quiet]),
        "exporting": _percentiles(run["lateness_ms"][during]),
    }


def kills(tasks: Path, task_set, repetitions: int, tmp: Path, budget: float = 1800.0, lanes: int = 2) -> dict:
    """``repetitions`` SIGKILLs of a server at time scale 40, each while a bot is mid-trial, within ``budget`` s.

    ``lanes`` bots run at once; each lane takes the next participant of a pool when its participant
    completes, so the kills never run out of trials to interrupt. After every kill: ``PRAGMA
    integrity_check``, and every trial committed before the kill must still be there, unchanged.
    """
    db = tmp / "kill.db"
    server = Server(db, tasks, 40.0)
    server.start()
    pool = max(lanes, repetitions // 4 + lanes)
    links = Experimenter(server.url, TOKEN).create_participants(pool)
    teachers = bot_teachers(pool, 1, task_set)
    deadline = time.monotonic() + budget
    results: list = []

    async def lane(j: int):
        for k in range(j, pool, lanes):
            if time.monotonic() > deadline:
                return
            (result,) = await run_bots(
                server.url, [links[k]], [teachers[k]], reconnect_for=120.0, deadline=deadline
            )  # fmt: skip
            results.append(result)

    async def all_lanes():
        await asyncio.gather(*(lane(j) for j in range(lanes)))

    thread = threading.Thread(target=lambda: asyncio.run(all_lanes()), daemon=True)
    thread.start()
    rng = np.random.default_rng(0)
    headers = {"Authorization": f"Bearer {TOKEN}"}
    done_at_kill, integrity, restarts, changed, mid_trial = [], [], [], 0, 0
    before: dict = {}
    done = 0
    for _ in range(repetitions):
        if time.monotonic() > deadline - 60:
            break
        at_tick = int(rng.integers(3, 80))
        end = time.monotonic() + 30
        while time.monotonic() < end:
            try:
                rows = httpx.get(server.url + "/api/participants", headers=headers, timeout=2, trust_env=False).json()
                if any((p["tick"] or 0) >= at_tick for p in rows["participants"]):
                    mid_trial += 1
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.01)
        server.kill()
        done += 1
        with sqlite3.connect(db) as connection:
            integrity.append(connection.execute("PRAGMA integrity_check").fetchone()[0])
            rows = connection.execute("SELECT id, participant_id, task, started_at, ended_at FROM trials").fetchall()
        now = {r[0]: r[1:] for r in rows}
        changed += sum(1 for key, value in before.items() if now.get(key) != value)
        before = now
        done_at_kill.append(len(now))
        restarts.append(server.start())
    thread.join(timeout=max(1.0, deadline - time.monotonic() + 120))
    server.stop()
    with StudyStore.open(db) as store:
        trials = store.trials("mindmeld-calibration")
    keys = list(zip(trials["participant"], trials["task"]))
    complete = [r for r in results if r.complete]
    per = trials.groupby("participant").size()
    short = sum(1 for r in complete if per.get(r.participant, 0) != len(task_set.tasks))
    return {
        "kills": done,
        "kills_mid_trial": mid_trial,
        "participants_complete": len(complete),
        "trials": len(trials),
        "lost": changed + short,
        "duplicated": len(keys) - len(set(keys)),
        "integrity_ok": sum(v == "ok" for v in integrity),
        "restart_s": float(np.median(restarts)),
        "trials_at_kills": done_at_kill[:5] + ["..."] + done_at_kill[-3:] if len(done_at_kill) > 8 else done_at_kill,
        "seconds": round(budget - (deadline - time.monotonic()), 1),
    }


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
        link = Experimenter(server.url, TOKEN).create_participants(1)[0]
        codes: dict[int, int] = {}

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
            participants = len(store.participants("mindmeld-calibration"))
            trials = len(store.trials("mindmeld-calibration"))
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
    }


def capacity(tasks: Path, task_set, seconds: float, tmp: Path, start: int = 16, step: int = 16, most: int = 128):
    """More and more real-time bots (``start``, ``start + step``, ...) until tick lateness p99 passes 50 ms."""
    runs = []
    for bots in range(start, most + 1, step):
        folder = tmp / f"capacity-{bots}"
        folder.mkdir()
        run = load(tasks, task_set, bots, seconds, folder)
        runs.append(run)
        if run["p99_ms"] >= 50.0 or run["dropped"] > 0:
            break
    held = [r["bots"] for r in runs if r["p99_ms"] < 50.0]
    return {"runs": runs, "most_at_p99_50ms": max(held) if held else 0}


PARTS = ("load", "kill", "malformed", "capacity", "export")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bots", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--kills", type=int, default=100)
    parser.add_argument("--kill-budget", type=float, default=1800.0, help="wall seconds the kills may take")
    parser.add_argument("--malformed", type=int, default=1000)
    parser.add_argument("--capacity-step", type=int, default=16)
    parser.add_argument("--capacity-most", type=int, default=128)
    parser.add_argument("--export-prefill", type=int, default=16,
                        help="export part: participants who complete the protocol before the load run")  # fmt: skip
    parser.add_argument("--parts", default=",".join(PARTS), help=f"which of {','.join(PARTS)} to run")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    parser.add_argument("--print", action="store_true", help="print the section instead of writing BENCHMARKS.md")
    args = parser.parse_args(argv)
    parts = [p for p in args.parts.split(",") if p]
    if not set(parts) <= set(PARTS):
        parser.error(f"--parts must name some of {PARTS}, got {args.parts!r}")
    load_before = os.getloadavg()
    figures: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        task_set = build_task_set(CalibrationConfig(seed=0), cache_dir=tmp / "cache")
        write_task_set(task_set, tmp / "tasks")
        for part in parts:
            started = time.monotonic()
            if part == "load":
                figures[part] = load(tmp / "tasks", task_set, args.bots, args.seconds, tmp)
            elif part == "kill":
                figures[part] = kills(tmp / "tasks", task_set, args.kills, tmp, budget=args.kill_budget)
            elif part == "malformed":
                figures[part] = malformed(tmp / "tasks", args.malformed, tmp)
            elif part == "export":
                figures[part] = export_load(tmp / "tasks", task_set, args.bots, args.seconds, tmp, args.export_prefill)
            else:
                figures[part] = capacity(tmp / "tasks", task_set, args.seconds, tmp, args.bots, args.capacity_step,
                                         args.capacity_most)  # fmt: skip
            figures[part]["wall_s"] = round(time.monotonic() - started, 1)
            figures[part]["load_average"] = [round(v, 2) for v in os.getloadavg()]
            if args.json:  # after each part: a long run that fails later keeps what it measured
                Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    figures["load_average_before"] = [round(v, 2) for v in load_before]
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    print(json.dumps(figures, indent=2))
    rows = []
    if "load" in figures:
        lo = figures["load"]
        rows.append(
            f"| {lo['bots']} bots at real time (10 Hz) for {lo['seconds']:g} s, {lo['ticks']} ticks | {lo['dropped']} dropped; tick lateness p50 {lo['p50_ms']:.1f} ms, p99 {lo['p99_ms']:.1f} ms, max {lo['max_ms']:.1f} ms (load average {lo['load_average'][0]}) | 16 bots: 0 dropped, p99 < 20 ms |"
        )  # noqa: E501
    if "capacity" in figures:
        ca = figures["capacity"]
        steps = ", ".join(f"{r['bots']}: {r['p99_ms']:.1f}" for r in ca["runs"])
        rows.append(
            f"| the most real-time bots at p99 < 50 ms (bots: p99 ms) | {ca['most_at_p99_50ms']} ({steps}; load average {ca['load_average'][0]}) | report it |"
        )  # noqa: E501
    if "kill" in figures:
        ki = figures["kill"]
        rows.append(
            f"| SIGKILL mid-trial and restart, {ki['kills']} times ({ki['kills_mid_trial']} at a tick >= 3 of a trial), 2 bots at a time, {ki['seconds']:g} s | {ki['participants_complete']} participants complete, {ki['trials']} trials, {ki['lost']} lost or changed, {ki['duplicated']} duplicated, integrity ok {ki['integrity_ok']}/{ki['kills']}; restart {ki['restart_s']:.1f} s median (load average {ki['load_average'][0]}) | 100 repetitions: 0 lost, 0 duplicated |"
        )  # noqa: E501
    if "malformed" in figures:
        ma = figures["malformed"]
        rows.append(
            f"| {ma['socket_messages']} malformed socket messages or tokens + {ma['http_requests']} malformed HTTP requests | {ma['server_errors']} server errors (5xx / 1011), {ma['participants_written']} participants and {ma['trials_written']} trials written, integrity {ma['integrity']}; closes {ma['close_codes']}, statuses {ma['statuses']} | 1,000: 0 server errors |"
        )  # noqa: E501
    body = (
        "| measurement | result | issue 14's target |\n|---|---|---|\n"
        + "\n".join(rows)
        + """

Lateness is measured at the bot (all bots in one process beside the server, on a 2-core machine shared
with other jobs): when tick k of a trial arrives, compared with tick 0's arrival + k x 100 ms.
"""
    )
    command = COMMAND + " " + " ".join(argv or sys.argv[1:])
    if rows:
        print(body)
        if not args.print:
            record("web", "Study app reliability", command, body)
    if "export" in figures:
        ex = figures["export"]
        qu, du = ex["quiet"], ex["exporting"]
        export_body = f"""| | ticks timed | tick lateness p50 | p99 | max |
|---|---|---|---|---|
| quiet (from 1/6 of the run until the first export was asked) | {qu["ticks_timed"]} | {qu["p50_ms"]:.1f} ms | {qu["p99_ms"]:.1f} ms | {qu["max_ms"]:.1f} ms |
| exporting (`GET /api/export` back to back) | {du["ticks_timed"]} | {du["p50_ms"]:.1f} ms | {du["p99_ms"]:.1f} ms | {du["max_ms"]:.1f} ms |

{ex["bots"]} bots at real time (10 Hz) for {ex["seconds"]:g} s on a database that {ex["prefill_participants"]} bots had
filled first ({ex["trials_in_database"]} trials at the end); in the second half {ex["exports"]} exports were built and downloaded
({ex["export_mb"]} MB each, {ex["export_s_median"]:.1f} s median; {ex["refused_429"]} asked while one was being built: 429).
{ex["dropped"]} ticks dropped. Load average {ex["load_average"][0]} at the end. The export is built in a process of its
own (`store/export_process.py`), so the server's event loop keeps the ticks' pace; both rows come from one run.
"""  # noqa: E501
        print(export_body)
        if not args.print:
            record("web_export", "Study app: ticks while the experimenter exports", command, export_body)
    bad = [
        "kill" in figures and (figures["kill"]["lost"] or figures["kill"]["duplicated"]),
        "malformed" in figures and figures["malformed"]["server_errors"],
        "load" in figures and figures["load"]["dropped"],
        "export" in figures and figures["export"]["dropped"],
    ]
    return 1 if any(bad) else 0


if __name__ == "__main__":
    sys.exit(main())
