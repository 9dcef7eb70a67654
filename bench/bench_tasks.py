"""Benchmark: `mindmeld-lfd tasks build` from a cold label-oracle cache and warm rebuilds.

Goals: a cold build within 60 s (issue 3) and within 6x the warm rebuild (issue 9).
The cold build computes each calibration scene's cost-to-go field and the label options of every state;
a warm rebuild regenerates the scripted rollouts (pure simulation) and reads every
label from the cache. Run: ``.venv/bin/python -m bench.bench_tasks``.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench._record import record
from mindmeld_lfd.cli import main as cli_main
from mindmeld_lfd.tasks.calibration import CalibrationConfig, generate_rollout

COMMAND = ".venv/bin/python -m bench.bench_tasks"
WARM_REPEATS = 3


def _timed_build(out: Path, cache: Path) -> float:
    started = time.perf_counter()
    # the warm builds replace the cold one's task set
    status = cli_main(["tasks", "build", "--out", str(out), "--seed", "0", "--cache-dir", str(cache), "--overwrite"])
    elapsed = time.perf_counter() - started
    if status != 0:
        raise SystemExit(f"tasks build failed with status {status}")
    return elapsed


def main() -> None:
    config = CalibrationConfig(seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cold = _timed_build(tmp / "tasks", tmp / "cache")
        warm = [_timed_build(tmp / "tasks", tmp / "cache") for _ in range(WARM_REPEATS)]
        started = time.perf_counter()
        rollouts = [generate_rollout(i, config) for i in range(len(config.plan))]
        simulate = time.perf_counter() - started
    states = sum(r.length for r, _, _ in rollouts)
    warm_median = statistics.median(warm)
    body = "\n".join(
        [
            f"16 calibration rollouts, {states} labelled states, seed 0; the oracle cache in a fresh temporary folder.",
            "",
            "| run | wall time (s) |",
            "|---|---|",
            f"| cold cache (cost-to-go fields + the label options of every state) | {cold:.1f} |",
            f"| warm rebuild, median of {WARM_REPEATS} ({', '.join(f'{w:.2f}' for w in warm)}) | {warm_median:.2f} |",
            f"| of which: scripted rollouts alone (simulation with seeded rejection draws) | {simulate:.2f} |",
            "",
            f"Cold / warm = {cold / warm_median:.1f}x (goal <= 6x: {'met' if cold <= 6 * warm_median else 'NOT met'}). "
            f"Goal: cold within 60 s — {'met' if cold <= 60 else 'NOT met'}. The warm rebuild is the rollout simulation plus file writing;"
            " labels all come from the cache.",
        ]
    )
    record("tasks", "Calibration task set build (`tasks build`)", COMMAND, body)
    print(body)


if __name__ == "__main__":
    sys.exit(main())
