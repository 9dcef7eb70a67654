"""Benchmark: the simulated MIND MELD study's cost, its linearity in participants, and paper scale.

Runs ``mindmeld-lfd simulate mindmeld-study`` (a subprocess each, as a user would, so worker start-up
counts) at 6 / 12 / 24 test participants with a light policy training and 2 iterations (bounded), the
same 6-participant study on ``--backend ray``, and a probe of one test participant with the default
policy training. Each run has its own oracle cache (no run reuses another's labels). From the store's
``cost`` events it reports the per-participant breakdown (wall and CPU seconds of oracle, policy
training, rollouts, MIND MELD, calibration, store), the test phase's wall against the number of
participants (linear fit), and extrapolates the default-training probe to paper scale (76 + 42, 12
iterations, 2 workers): per-round costs other than training scaled by the number of rounds, training
by the Adam steps the policy takes in each round (``lfd.policy.adam_steps``: warm rounds ``warm_updates``,
the two cold ``pi_0`` fits epochs / min_updates / batch_size), MIND MELD's training by people x epochs.

Run: ``.venv/bin/python -m bench.bench_study [--sizes 6,12,24] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bench._record import BENCHMARKS, record
from mindmeld_lfd.lfd import PolicyConfig
from mindmeld_lfd.lfd.policy import adam_steps
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.costs import SECTIONS, participant_costs
from mindmeld_lfd.study.study_config import StudyConfig

LIGHT = {"policy_epochs": 3, "policy_min_updates": 60}
"""The light policy training of the linearity runs (the default is 30 epochs, >= 600 Adam steps)."""
PAIRS = (("a", "local"), ("a", "ray"), ("b", "ray"), ("b", "local"))
"""The Ray comparison's runs, in order (ABBA)."""
PAPER = {"calibration": 76, "test": 42, "iterations": 12, "meld_epochs": 50}


def _run(out: Path, calibration: int, test: int, args, backend="local", training=LIGHT, workers=None) -> dict:
    command = [sys.executable, "-m", "mindmeld_lfd.cli", "simulate", "mindmeld-study", "--out", str(out)]
    command += ["--participants", f"{calibration},{test}", "--iterations", str(args.iterations)]
    command += ["--workers", str(workers or args.workers), "--backend", backend, "--seed", "0"]
    command += ["--meld-epochs", str(args.meld_epochs), "--tasks", str(args.tasks), "--no-progress"]
    command += ["--cache-dir", str(out / "oracle_cache")]
    for name, value in training.items():
        command += [f"--{name.replace('_', '-')}", str(value)]
    started = time.perf_counter()
    subprocess.run(command, check=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    wall = time.perf_counter() - started
    (out / "bench_wall.json").write_text(json.dumps({"wall": wall}))
    return {"wall": wall, **_read(out)}


def _reread(out: Path) -> dict:
    return {**json.loads((out / "bench_wall.json").read_text()), **_read(out)}


def _read(out: Path) -> dict:
    store = StudyStore.open(out / "study.db")
    events = store.events(StudyConfig().study)
    costs = participant_costs(events)
    times = events.assign(time=pd.to_datetime(events["time"], utc=True))
    phases = {}
    for group, prefix in (("calibration", "c"), ("test", "t")):
        mine = times[times["participant"].str.startswith(prefix)]
        phases[group] = (mine["time"].max() - mine["time"].min()).total_seconds()
    rounds = []
    for payload in events.loc[events["kind"] == "cost", "payload"]:
        rounds += json.loads(payload).get("rounds", [])
    meld = json.loads((out / "meld" / "complete").read_text())
    return {"costs": costs, "phases": phases, "rounds": pd.DataFrame(rounds), "meld_fit": meld}


def meld_fit_paper() -> float | None:
    """MIND MELD's training at 76 people x 12 tasks, 50 epochs, as bench_meld measured it (its BENCHMARKS.md
    section), or None when that section is not there."""
    text = BENCHMARKS.read_text(encoding="utf-8") if BENCHMARKS.is_file() else ""
    found = re.search(r"\| training 76 x 12 within \d+ s \| (\d+(?:\.\d+)?) s", text)
    return float(found.group(1)) if found else None


def extrapolate(probe: dict, runs: dict, workers: int, kind: str = "cpu") -> dict:
    """Paper scale from the default-training probe (one test participant) and the linearity runs, in ``kind``
    (``cpu``: CPU seconds, what an idle machine's wall would be with one core per worker; ``wall``: as measured)."""
    config = PolicyConfig()
    test = probe["costs"][probe["costs"]["group"] == "test"].iloc[0]
    rounds = probe["rounds"]
    first = rounds.groupby("condition").first()
    initial = int((first["dataset_size"] - first["labels_added"]).mean())
    # every round starts from pi_0's (or the oracle's pi_0's) weights: warm; the two pi_0 fits are cold
    cold = 2 * adam_steps(initial, config, warm=False)
    steps = sum(adam_steps(int(n), config, warm=True) for n in rounds["dataset_size"]) + cold
    training = float(test[f"{kind}_policy_training"])
    per_step = training / steps
    added = float(rounds["labels_added"].mean())
    paper_rounds = 4 * PAPER["iterations"]
    paper_steps = cold + 4 * sum(
        adam_steps(int(initial + r * added), config, warm=True) for r in range(1, PAPER["iterations"] + 1)
    )
    # rounds' own seconds less their training; the rounds' sections are wall seconds: scale them to kind
    scale = float(test[f"total_{kind}"]) / float(test["total_wall"])
    in_rounds = float((rounds["round_s"] - rounds["policy_training_s"]).sum()) * scale
    training_outside = training - float(rounds["policy_training_s"].sum()) * scale
    store = float(test[f"{kind}_store"])
    fixed = float(test[f"total_{kind}"]) - float(rounds["round_s"].sum()) * scale - store - training_outside
    participant = {
        "policy training (Adam steps x s per step)": per_step * paper_steps,
        "rounds less training (rollouts, oracle, MIND MELD), per round x 48": in_rounds / len(rounds) * paper_rounds,
        "store writes, per round x 48": store / len(rounds) * paper_rounds,
        "once per person (calibration tasks, embedding, demonstrations)": max(fixed, 0.0),
    }
    costs = runs["costs"]
    calibration = float(costs[costs["group"] == "calibration"][f"total_{kind}"].mean())
    meld_fit = meld_fit_paper()
    people = PAPER["calibration"] * calibration + PAPER["test"] * sum(participant.values())
    return {
        "seconds_per_adam_step": per_step,
        "adam_steps_probe": steps,
        "adam_steps_paper_participant": paper_steps,
        "participant": participant,
        "participant_total": sum(participant.values()),
        "training_share": per_step * paper_steps / sum(participant.values()),
        "calibration_participant": calibration,
        "meld_fit": meld_fit,
        "total": people / workers + (meld_fit or 0.0),
        "labels_added_per_round": added,
        "initial_states": initial,
    }


def _ray_pairs(root: Path, n: int, args) -> list[dict] | None:
    """Local, ray, ray, local back to back (a load that drifts weighs on both alike); None without Ray."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        print("ray not installed: the Ray runs are skipped")
        return None
    pairs = []
    for ab, backend in PAIRS:
        pairs.append(_run(root / f"{backend}-{n}-{ab}", args.calibration, n, args, backend=backend))
        print(f"{backend}, {n} test participants: {pairs[-1]['wall']:.1f} s", flush=True)
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="6,12,24", help="test participants of the linearity runs")
    parser.add_argument("--calibration", type=int, default=8, help="calibration participants of the runs")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--meld-epochs", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray runs")
    parser.add_argument("--only-ray", action="store_true", help="only the Ray comparison's runs (then the report)")
    parser.add_argument("--out", default=None, help="folder for the runs (default: a temporary one)")
    parser.add_argument("--report-only", action="store_true", help="re-read the runs in --out, run nothing")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    root = Path(args.out or tempfile.mkdtemp(prefix="bench_study_"))
    root.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
    from mindmeld_lfd.tasks.io import write_task_set

    args.tasks = root / "tasks"
    if not (args.tasks / "tasks.json").exists():
        write_task_set(build_task_set(CalibrationConfig(seed=0)), args.tasks)
    runs = {}
    if args.only_ray:
        _ray_pairs(root, sizes[0], args)
    if args.report_only or args.only_ray:
        names = [f"{b}-{sizes[0]}-{ab}" for ab, b in PAIRS]
        ray = [_reread(root / n) for n in names] if all((root / n).is_dir() for n in names) else None
        probe = _reread(root / "probe")
        probe["calibration_people"], probe["meld_epochs"] = 4, args.meld_epochs
        runs = {n: _reread(root / f"local-{n}") for n in sizes}
        body = _report(args, sizes, runs, ray, probe, load_before, os.getloadavg())
        print(body)
        record("study", "Simulated MIND MELD study at scale (issue 11 / 12)", "python -m bench.bench_study", body)
        return
    for n in sizes:
        runs[n] = _run(root / f"local-{n}", args.calibration, n, args)
        print(f"{n} test participants: {runs[n]['wall']:.1f} s", flush=True)
    ray = None if args.no_ray else _ray_pairs(root, sizes[0], args)
    probe = _run(root / "probe", 4, 1, args, training={}, workers=1)
    probe["calibration_people"], probe["meld_epochs"] = 4, args.meld_epochs
    load_after = os.getloadavg()
    body = _report(args, sizes, runs, ray, probe, load_before, load_after)
    print(body)
    record("study", "Simulated MIND MELD study at scale (issue 11 / 12)", "python -m bench.bench_study", body)


def _breakdown(costs: pd.DataFrame) -> list[str]:
    test = costs[costs["group"] == "test"]
    total = test["total_wall"].mean()
    lines = ["| section | wall s | CPU s | share of wall |", "|---|---|---|---|"]
    for s in SECTIONS:
        wall, cpu = test[f"wall_{s}"].mean(), test[f"cpu_{s}"].mean()
        lines.append(f"| {s} | {wall:.2f} | {cpu:.2f} | {wall / total:.0%} |")
    lines.append(f"| **total** | {total:.2f} | {test['total_cpu'].mean():.2f} | |")
    return lines


def _efficiency(run: dict, workers: int) -> float:
    """The test phase's wall over its participants' wall divided among the workers (1 = no orchestration cost)."""
    test = run["costs"][run["costs"]["group"] == "test"]
    return run["phases"]["test"] / (test["total_wall"].sum() / workers)


def _ray_lines(args, n: int, pairs: list[dict]) -> list[str]:
    backends = [b for _, b in PAIRS]
    lines = [
        f"**Ray vs local** ({n} test participants, {args.workers} workers / CPUs, one machine; runs back to back in "
        "the order local, ray, ray, local):",
        "",
        "| backend | run wall s | start-up + setup s | test phase wall s | test phase / (participants' wall / workers) "
        "| CPU s per test participant |",
        "|---|---|---|---|---|---|",
    ]
    for backend, r in zip(backends, pairs, strict=True):
        test = r["costs"][r["costs"]["group"] == "test"]
        setup = r["wall"] - r["phases"]["calibration"] - r["meld_fit"]["wall_s"] - r["phases"]["test"]
        lines.append(
            f"| {backend} | {r['wall']:.1f} | {setup:.1f} | {r['phases']['test']:.1f} | "
            f"{_efficiency(r, args.workers):.3f} | {test['total_cpu'].mean():.2f} |"
        )
    mean = {b: np.mean([r["wall"] for bb, r in zip(backends, pairs, strict=True) if bb == b]) for b in ("local", "ray")}
    eff = {
        b: np.mean([_efficiency(r, args.workers) for bb, r in zip(backends, pairs, strict=True) if bb == b])
        for b in ("local", "ray")
    }
    lines += [
        "",
        f"Run wall, mean of two: ray {mean['ray']:.1f} s vs local {mean['local']:.1f} s "
        f"({mean['ray'] / mean['local'] - 1:+.0%}); the test phase's orchestration factor ray {eff['ray']:.3f} vs "
        f"local {eff['local']:.3f} ({eff['ray'] / eff['local'] - 1:+.1%}; this ratio is measured within each run, "
        "so the machine's load weighs less on it than on the walls).",
    ]
    return lines


def _report(args, sizes, runs, ray, probe, load_before, load_after) -> str:
    lines = [
        f"Load average (1/5/15 min) before {load_before[0]:.1f}/{load_before[1]:.1f}/{load_before[2]:.1f}, "
        f"after {load_after[0]:.1f}/{load_after[1]:.1f}/{load_after[2]:.1f} on {os.cpu_count()} cores "
        "(shared with other jobs: wall figures are pessimistic; CPU seconds compare).",
        "",
        f"**Linearity** ({args.calibration} calibration participants, {args.iterations} iterations, light policy "
        f"training {LIGHT}, MIND MELD {args.meld_epochs} epochs, {args.workers} workers, `test_1`, seed 0):",
        "",
        "| test participants | run wall s | start-up + setup s | calibration phase s | MIND MELD fit s | "
        "test phase wall s | s per test participant (phase / n) | CPU s per test participant | "
        "sum of participants' wall / workers |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    xs, ys = [], []
    for n in sizes:
        r = runs[n]
        test = r["costs"][r["costs"]["group"] == "test"]
        phase = r["phases"]["test"]
        xs.append(n)
        ys.append(phase)
        setup = r["wall"] - r["phases"]["calibration"] - r["meld_fit"]["wall_s"] - phase
        lines.append(
            f"| {n} | {r['wall']:.1f} | {setup:.1f} | {r['phases']['calibration']:.1f} | "
            f"{r['meld_fit']['wall_s']:.1f} | {phase:.1f} | {phase / n:.2f} | {test['total_cpu'].mean():.2f} | "
            f"{test['total_wall'].sum() / args.workers:.1f} |"
        )
    slope, intercept = np.polyfit(xs, ys, 1)
    fitted = np.polyval([slope, intercept], xs)
    r2 = 1 - np.sum((np.array(ys) - fitted) ** 2) / max(np.sum((np.array(ys) - np.mean(ys)) ** 2), 1e-12)
    cpu = [runs[n]["costs"].query("group == 'test'")["total_cpu"].mean() for n in sizes]
    lines += [
        "",
        f"Test phase wall = {intercept:.1f} s + {slope:.2f} s x participants (R^2 = {r2:.3f}); CPU seconds per "
        f"test participant {cpu[-1] / cpu[0]:.2f}x at {sizes[-1]} vs {sizes[0]} participants.",
        "",
        f"Per test participant at {sizes[-1]} participants (light training), mean:",
        "",
        *_breakdown(runs[sizes[-1]]["costs"]),
    ]
    if ray is not None:
        lines += ["", *_ray_lines(args, sizes[0], ray)]
    e = extrapolate(probe, runs[sizes[-1]], args.workers, "cpu")
    w = extrapolate(probe, runs[sizes[-1]], args.workers, "wall")
    test = probe["costs"][probe["costs"]["group"] == "test"].iloc[0]
    lines += [
        "",
        f"**Default policy training** (probe: 4 + 1 participants, {args.iterations} iterations, one worker; "
        f"{e['adam_steps_probe']} Adam steps in its {len(probe['rounds']) + 2} fits):",
        "",
        *_breakdown(probe["costs"]),
        "",
        f"{e['seconds_per_adam_step'] * 1000:.1f} ms CPU ({w['seconds_per_adam_step'] * 1000:.1f} ms wall) per Adam "
        f"step; policy training is {float(test['cpu_policy_training']) / float(test['total_cpu']):.0%} of the "
        "participant's CPU seconds.",
        "",
        f"**Paper scale, extrapolated** (76 + 42, 12 iterations, {args.workers} workers; a test participant's "
        f"rounds add {e['labels_added_per_round']:.0f} states each to its {e['initial_states']} initial ones, so "
        f"{e['adam_steps_paper_participant']} Adam steps per participant). CPU seconds are what an idle machine "
        "with a core per worker would take; wall is at this run's load:",
        "",
        "| part | CPU s | wall s |",
        "|---|---|---|",
        *(f"| test participant: {k} | {v:.0f} | {w['participant'][k]:.0f} |" for k, v in e["participant"].items()),
        f"| **test participant, total** | {e['participant_total']:.0f} | {w['participant_total']:.0f} |",
        f"| calibration participant | {e['calibration_participant']:.1f} | {w['calibration_participant']:.1f} |",
        "| MIND MELD training, 76 x 12 tasks, 50 epochs (bench_meld's measured figure) | "
        + (f"{e['meld_fit']:.0f} | {e['meld_fit']:.0f} |" if e["meld_fit"] else "not measured | |"),
        f"| **study on {args.workers} workers** | **{e['total']:.0f} ({e['total'] / 60:.0f} min)** | "
        f"{w['total']:.0f} ({w['total'] / 60:.0f} min) |",
        "",
        f"Policy training is {e['training_share']:.0%} of a test participant's CPU seconds at paper scale; the "
        "target is 20 min (issue 11) / 25 min with the report (issue 12).",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
