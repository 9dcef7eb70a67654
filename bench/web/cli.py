"""The study app benchmark's command line: the options, each part asked for in turn on one calibration task set,
the figures printed (and kept with ``--json``), the BENCHMARKS.md sections recorded; exit 1 on a lost,
duplicated or dropped tick or trial, or a server error."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import bench.web
from bench._record import record
from bench.web.export import export_load
from bench.web.kill import kills
from bench.web.load import capacity, load
from bench.web.malformed import malformed
from bench.web.report import export_section, reliability_section
from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
from mindmeld_lfd.tasks.io import write_task_set

# the command BENCHMARKS.md names: the old module forwards here, so the recorded figures stay reproducible by it
COMMAND = ".venv/bin/python -m bench.bench_web"
PARTS = ("load", "kill", "malformed", "capacity", "export")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=bench.web.__doc__.splitlines()[0])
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
    body = reliability_section(figures)
    command = COMMAND + " " + " ".join(argv or sys.argv[1:])
    if body is not None:
        print(body)
        if not args.print:
            record("web", "Study app reliability", command, body)
    if "export" in figures:
        export_body = export_section(figures["export"])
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
