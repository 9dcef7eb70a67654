"""The kill part: a server at time scale 40 killed with SIGKILL while a bot is mid-trial and restarted on the
same database, again and again; integrity, and every trial committed before a kill unchanged after it."""

from __future__ import annotations

import asyncio
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import numpy as np

from bench.web.harness import STUDY, TOKEN, Server, create_bots, participant_kinds
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.web.bot import run_bots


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
    links = create_bots(server.url, pool, 1)  # the people of seed 1, as the lanes run them
    deadline = time.monotonic() + budget
    results: list = []

    async def lane(j: int):
        for k in range(j, pool, lanes):
            if time.monotonic() > deadline:
                return
            (result,) = await run_bots(  # the person of links[k]'s pseudonym in the population of seed 1
                server.url, [links[k]], 1, task_set, reconnect_for=120.0, deadline=deadline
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
        trials = store.trials(STUDY)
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
        "participants": participant_kinds(db),
    }
