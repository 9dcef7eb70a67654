"""The toy-experiment half of ``bench_meld`` (issues 5 and 15): our defaults on the authors' toy data beside
the original (:mod:`bench.meld_peer`, a separate process), the time-to-quality ratio, and the original's full run
to 0.964. ``python -m bench.bench_meld --toy`` / ``--full-peer`` run it."""

from __future__ import annotations

import json
import os
import statistics
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from bench._clock import cpu_seconds
from bench.meld_peer import (
    FULL_RUN,
    TARGET,
    FullRun,
    PeerEpoch,
    full_run,
    pace,
    peer_script,
    read_log,
    run_peer,
    save_full_run,
)

TOY = Path(__file__).resolve().parents[2] / "shared" / "data" / "toy_mindmeld"
if not TOY.exists():
    TOY = Path("/work/shared/data/toy_mindmeld")
# Toy-specific options (everything else is MindMeldConfig()'s default): the toy's styles shift labels by 3
# steps, so the authors' window (half-width 5) suffices and costs 11 LSTM steps instead of 17; smaller batches
# give more updates on its smaller data set (45k windows), and the cosine schedule converges within the budget.
# The toy's three discrete style types (3-step delay, 3-step anticipation, none) times a gain are fitted
# best by the MLP coupling. min_window_passes=0 keeps their 60 epochs (the defaults' schedule would raise them).
TOY_OPTIONS = {
    "half_width": 5,
    "batch_size": 256,
    "lr_schedule": "cosine",
    "max_epochs": 60,
    "min_window_passes": 0,
    "style_coupling": "mlp",
}
ORIGINAL_PRETRAINED = {"mae_reduction": 0.920, "percent_better": 0.545}
"""The authors' shipped pretrained toy model, as they report it (not rerun here)."""


def toy_run(seed: int, options: dict | None = None) -> dict:
    """Train on ``toy_train`` with ``options`` (default ``TOY_OPTIONS``; ``{}`` = the package defaults) and
    training seed ``seed``; score ``toy_test``. ``seconds`` is the fit's wall time, ``cpu`` its CPU time."""
    from mindmeld_lfd.meld import MindMeld, MindMeldConfig
    from mindmeld_lfd.meld.evaluate import label_improvement, percent_better
    from mindmeld_lfd.meld.windows import make_windows
    from mindmeld_lfd.tasks.dataset import read_dataset

    train = read_dataset(TOY / "toy_train.parquet")
    test = read_dataset(TOY / "toy_test.parquet")
    config = MindMeldConfig(seed=seed, progress=False, **(TOY_OPTIONS if options is None else options))
    started, cpu = time.perf_counter(), cpu_seconds()
    model = MindMeld(config).fit(train)
    seconds, cpu = time.perf_counter() - started, cpu_seconds() - cpu
    windows = make_windows(test, model.half_width_)
    corrected = model.correct_windows(windows, np.stack([model.embeddings_[p] for p in windows.participant]))
    # the authors scored windows l..l+9 at their centre l+5: steps 5 .. len-6 of each trial
    centre = (windows.position >= 5) & (windows.position <= windows.length - 6)
    every = label_improvement(windows.centre, corrected, windows.truth)
    return {
        "seed": seed,
        "options": "toy options" if options is None else "defaults" if not options else str(options),
        "coupling": model.coupling_,
        "half_width": model.half_width_,
        "selection": None if model.selection_ is None else model.selection_.describe(),
        "seconds": seconds,
        "cpu": cpu,
        "epochs": model.history_.epochs,
        "best_epoch": model.history_.best_epoch,
        "batch_size": model.schedule_["batch_size"],
        "mae": label_improvement(windows.centre[centre], corrected[centre], windows.truth[centre]).improvement_mae,
        "percent_better": percent_better(windows.centre[centre], corrected[centre], windows.truth[centre]),
        "every_mae": every.improvement_mae,
        "every_mse": every.improvement_mse,
        "every_n": every.n,
    }


def _toy_rows(runs: list[dict], what: str) -> list[str]:
    lines = [
        f"| mindmeld-lfd ({what}, training seed {r['seed']}; {r['coupling']} coupling"
        + (f", half-width {r['half_width']}" if "half_width" in r else "")  # runs before it was kept lack it
        + f") | {r['mae']:.3f} | "
        f"{r['percent_better']:.3f} | {r['epochs']} (best {r['best_epoch']}) | {r['seconds']:.1f} s | {r['cpu']:.1f} s |"
        for r in runs
    ]
    if len(runs) > 1:
        lines.append(
            f"| **mindmeld-lfd ({what}), median of {len(runs)} seeds** | "
            f"**{statistics.median(r['mae'] for r in runs):.3f}** | "
            f"{statistics.median(r['percent_better'] for r in runs):.3f} | | "
            f"**{statistics.median(r['seconds'] for r in runs):.1f} s** | "
            f"**{statistics.median(r['cpu'] for r in runs):.1f} s** |"
        )
    return lines


TOY_MEASURED = Path(__file__).resolve().parents[1] / "runs" / "bench_meld" / "toy_side_by_side.json"
"""What ``--toy`` measured, kept until ``--toy-record`` can render it (when ``--full-peer`` was still running)."""


def measure_toy(seeds: list[int], peer: Path, threads: int, peer_epochs: int, toy_options: bool, jobs: int) -> dict:
    """The package defaults (``MindMeldConfig()``, nothing overridden but the thread count, as ``mindmeld-lfd
    train`` uses) per training seed, beside the original run as a separate process with the same threads: its
    cost per epoch measured now (``peer_epochs`` epochs before and after our fits); with ``toy_options`` also
    ``TOY_OPTIONS`` per seed; ``jobs`` > 1 fits the seeds in that many processes at once."""
    from concurrent.futures import ProcessPoolExecutor

    from mindmeld_lfd.meld import MindMeldConfig

    peer_script(peer)  # a missing peer is said before anything runs
    load_start = os.getloadavg()
    before = run_peer(peer, peer_epochs, threads)
    threads_option = {} if threads == MindMeldConfig().num_threads else {"num_threads": threads}
    plans = [("defaults", seed, dict(threads_option)) for seed in seeds]
    if toy_options:
        plans += [("toy options", seed, {**TOY_OPTIONS, **threads_option}) for seed in seeds]
    runs = {what: [] for what, _, _ in plans}
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for (what, _, _), result in zip(plans, pool.map(toy_run, *zip(*[(s, o) for _, s, o in plans])), strict=True):
            runs[what].append(result)
            print(json.dumps(result), flush=True)
    after = run_peer(peer, peer_epochs, threads)
    measured = {
        "runs": runs,
        "peer": [[asdict(line) for line in lines] for lines in (before, after)],
        "threads": threads,
        "peer_epochs": peer_epochs,
        "jobs": jobs,
        "load": [list(load_start), list(os.getloadavg())],
        "toy_options": toy_options,
    }
    TOY_MEASURED.parent.mkdir(parents=True, exist_ok=True)
    TOY_MEASURED.write_text(json.dumps(measured))
    return measured


def render_toy(measured: dict, full: FullRun) -> str:
    """The side-by-side table and ratios of what :func:`measure_toy` measured, with the original's epochs to
    quality from its full run."""
    runs, threads, peer_epochs, jobs = measured["runs"], measured["threads"], measured["peer_epochs"], measured["jobs"]
    before, after = ([PeerEpoch(**line) for line in lines] for lines in measured["peer"])
    load_start, load_end = measured["load"]
    now = pace([before, after])
    epochs = full.epochs_to_target or full.epochs_run  # not reached: the epochs run so far, a lower bound
    bound = "" if full.epochs_to_target else ">= "
    peer_seconds = epochs * now.seconds
    peer_cpu = None if now.cpu is None else epochs * now.cpu
    lines = [
        "| implementation | test MAE reduction (window centres) | PERCENT Better | epochs | time to quality (wall) "
        "| (CPU) |",
        "|---|---|---|---|---|---|",
    ]
    for what, done in runs.items():
        lines += _toy_rows(done, what)
    peer_last = after[-1]
    lines += [
        f"| original (authors' code, this run: {now.epochs} epochs measured, {now.seconds:.2f} s / epoch wall, "
        + (f"{now.cpu:.2f} s CPU" if now.cpu is not None else "CPU unknown")
        + f"; x {bound}{epochs} epochs to {full.target} from the full run of {full.date}"
        + ("" if full.epochs_to_target else f", which had reached {full.final_mae_reduction:.3f} when recorded")
        + f") | {full.final_mae_reduction:.3f} | | {bound}{epochs} | {bound}{peer_seconds:.0f} s | "
        + (f"{bound}{peer_cpu:.0f} s |" if peer_cpu is not None else "- |"),
        f"| original, shipped pretrained model (authors' figure) | {ORIGINAL_PRETRAINED['mae_reduction']:.3f} | "
        f"{ORIGINAL_PRETRAINED['percent_better']:.3f} | - | - | - |",
        "",
        f"Same run, same machine, {threads} torch thread(s) on both sides"
        + (f" (our {sum(len(v) for v in runs.values())} fits in {jobs} processes at once)" if jobs > 1 else "")
        + "; load average (1/5/15 min) "
        f"{'/'.join(f'{v:.1f}' for v in load_start)} at the start, {'/'.join(f'{v:.1f}' for v in load_end)} at "
        f"the end. The original's time to quality = its epochs to {full.target} in the full run x its cost per "
        f"epoch measured in this run ({peer_epochs} epochs before our fits and {peer_epochs} after; its test MAE "
        f"reduction after {peer_last.epoch} epochs: {peer_last.mae_reduction:.3f}); ours = the whole fit (pilot, "
        "training to early stopping, embedding refinement) with the quality it ended at. CPU figures hold better "
        "than wall figures on a loaded machine.",
        "",
    ]
    for what, done in runs.items():
        mae = statistics.median(r["mae"] for r in done)
        wall = peer_seconds / statistics.median(r["seconds"] for r in done)
        cpu = None if peer_cpu is None else peer_cpu / statistics.median(r["cpu"] for r in done)
        worst = min(r["mae"] for r in done)
        lines += [
            f"**{what}**: time-to-quality ratio (original / ours, medians): **{bound}{wall:.1f}x** wall"
            + (f", **{bound}{cpu:.1f}x** CPU" if cpu is not None else "")
            + f"; median test MAE reduction {mae:.4f} (target >= {TARGET}: {'met' if mae >= TARGET else 'NOT met'}),"
            f" lowest seed {worst:.4f} (target >= 0.955: {'met' if worst >= 0.955 else 'NOT met'}); ratio target "
            f">= 15x (goal 25x): {'met' if min(wall, cpu or wall) >= 15 else 'NOT shown' if bound else 'NOT met'} on "
            + ("the lower of wall and CPU." if cpu is not None else "wall time."),
            "All test steps (edges included), per seed: "
            + "; ".join(
                f"seed {r['seed']}: MAE reduction {r['every_mae']:.3f}, MSE reduction {r['every_mse']:.3f}, "
                f"batch {r['batch_size']}"
                for r in done
            )
            + f" ({done[0]['every_n']} steps).",
        ]
        selections = [f"seed {r['seed']}: {r['selection']}" for r in done if r["selection"]]
        if selections:
            lines.append("Coupling chosen by the defaults (`style_coupling='auto'`): " + "; ".join(selections) + ".")
        lines.append("")
    if measured["toy_options"]:
        lines.append(f"Toy options (the rest are the defaults): `{TOY_OPTIONS}`.")
    lines.append("Defaults: `MindMeldConfig()`" + (f" with `num_threads={threads}`." if threads != 1 else "."))
    return "\n".join(lines)


def bench_full_peer(peer: Path, threads: int, log: Path | None, from_log: Path | None) -> str:
    """Train the original until 0.964 (at most 400 epochs; or read such a run's saved output) and keep the
    epochs it needed in :data:`~bench.meld_peer.FULL_RUN`."""
    if from_log is not None:
        lines, load = read_log(from_log), None
        source = f"run_toy.py --epochs 400 --target {TARGET} --threads {threads}, its saved output {from_log.name}"
    else:
        lines = run_peer(peer, 400, threads, target=TARGET, log=log)
        source, load = f"run_toy.py --epochs 400 --target {TARGET} --threads {threads}", os.getloadavg()
    run = full_run(lines, threads, 0, TARGET, source, load)
    save_full_run(run)
    reached = (
        f"epoch {run.epochs_to_target}"
        if run.epochs_to_target
        else f"not reached in the {lines[-1].epoch} epochs run (recorded before the run reached it)"
    )
    curve = ", ".join(f"{line.epoch}: {line.mae_reduction:.3f}" for line in lines if line.epoch % 10 == 0)
    return (
        f"The original (authors' model and training step, `{source}`, seed 0, {threads} thread(s)), {run.date}: "
        f"test MAE reduction >= {TARGET} at **{reached}** ({run.final_mae_reduction:.4f}), after "
        f"{run.seconds_to_target:.0f} s of training on this machine that day"
        + (f" (load average at the end {'/'.join(f'{v:.1f}' for v in load)})" if load else "")
        + f". Test MAE reduction every 10 epochs: {curve}. `--toy` multiplies the epochs by the cost per epoch it "
        f"measures in its own run; the figures are kept in `bench/{FULL_RUN.name}`."
    )
