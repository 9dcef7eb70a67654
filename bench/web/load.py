"""The load and capacity parts: real-time bots (10 Hz) on a fresh server, tick lateness and drops; then more
and more of them until p99 lateness passes 50 ms."""

from __future__ import annotations

from pathlib import Path

from bench.web.harness import Server, drive, participant_kinds, percentiles


def load(tasks: Path, task_set, bots: int, seconds: float, tmp: Path) -> dict:
    server = Server(tmp / "load.db", tasks, 1.0, countdown=0.5)
    server.start()
    try:
        run = drive(server, task_set, bots, seconds)
    finally:
        server.stop()
    stats = percentiles(run["lateness_ms"])
    return {"bots": bots, "seconds": seconds, "ticks": run["ticks"], "dropped": run["dropped"],
            **{k: v for k, v in stats.items() if k != "ticks_timed"},
            "participants": participant_kinds(tmp / "load.db")}  # fmt: skip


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
