"""The export part: real-time bots on a database other bots have filled while the experimenter asks for
``GET /api/export`` back to back; tick lateness before the first export and while exports are built."""

from __future__ import annotations

import asyncio
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import numpy as np

from bench.web.harness import TOKEN, Server, create_bots, drive, participant_kinds, percentiles
from mindmeld_lfd.web.bot import run_bots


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
        links = create_bots(filler.url, prefill, 0)
        results = asyncio.run(run_bots(filler.url, links, 0, task_set, reconnect_for=60.0))  # the people of seed 0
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
        run = drive(server, task_set, bots, seconds, first_teacher=prefill)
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
        "quiet": percentiles(run["lateness_ms"][quiet]),
        "exporting": percentiles(run["lateness_ms"][during]),
        "participants": participant_kinds(db),
    }
