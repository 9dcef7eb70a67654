"""MIND MELD benchmarks (issues 5 and 15).

``--toy``: the original authors' toy experiment (40 synthetic subjects): train on
``toy_train`` with the package defaults (``MindMeldConfig()``, what ``mindmeld-lfd train``
gives a user), evaluate on ``toy_test`` (same subjects, new trajectories, so the learned
embeddings are used), scored on window centres like the authors; beside the original
(``--peer DIR``, run as a separate process in the same run with the same threads,
:mod:`bench.meld_peer`), as a time-to-quality ratio. ``--toy-options`` adds the
toy-specific ``TOY_OPTIONS`` per seed (the toy half lives in :mod:`bench.meld_toy`). ``--full-peer``: the original trained to 0.964 once,
for its epochs to quality (about 20 minutes idle).

``--population``: a simulated population (issue 4's default style distribution:
noise, lag, dead-band included), 76 training and 42 held-out participants on the
12 non-practice calibration tasks: in-sample and held-out label improvement,
embedding semantics (Spearman of CV linear projections vs true log gain and
delay), training time, embed time per new participant, correction throughput.

``--replicates SEEDS``: the population's accuracy on several independent draws
(population seed = training seed; 1 is refused, it chose the defaults), with a
per-person linear filter beside it, and the mean. A run without options runs all
three (replicates 0,2,3).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bench._clock import cpu_seconds
from bench._record import record
from bench.meld_peer import DEFAULT_PEER, FULL_RUN, load_full_run
from bench.meld_toy import TOY_MEASURED, bench_full_peer, measure_toy, render_toy
from mindmeld_lfd.meld.baseline import personal_linear_baseline

CACHE = Path(__file__).resolve().parents[1] / "runs" / "bench_meld"


def _labels_version() -> str:
    """Hash of the code that makes a population's labels (the oracle's, the tasks', the teachers'), so a
    cached population is rebuilt whenever any of it changes."""
    import hashlib

    import mindmeld_lfd
    from mindmeld_lfd.expert.label_cache import code_version

    root = Path(mindmeld_lfd.__file__).parent
    digest = hashlib.sha256(code_version().encode())
    for path in sorted([*(root / "tasks").glob("*.py"), *(root / "teachers").glob("*.py")]):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def population(seed: int, n: int = 118, cache: Path = CACHE):
    """A simulated population (cached under ``cache``, default runs/bench_meld): (dataset, styles,
    non-practice tasks). The benchmark uses seed 0; the defaults experiment (bench.meld_defaults) seed 1."""
    from mindmeld_lfd.tasks.dataset import from_frame, read_dataset, write_dataset

    folder = Path(cache) / f"population_{n}_seed{seed}_{_labels_version()}"
    if not (folder / "calibration.parquet").exists():
        from mindmeld_lfd.tasks.calibration import build_task_set
        from mindmeld_lfd.teachers.population import simulate_population_calibration

        task_set = build_task_set()
        frame, styles = simulate_population_calibration(n, seed, task_set)
        folder.mkdir(parents=True, exist_ok=True)
        write_dataset(from_frame(frame), folder / "calibration.parquet")
        styles.to_parquet(folder / "styles.parquet", index=False)
        pd.Series([t.name for t in task_set.practice_tasks]).to_csv(folder / "practice.csv", index=False)
    dataset = read_dataset(folder / "calibration.parquet")
    practice = set(pd.read_csv(folder / "practice.csv").iloc[:, 0].astype(str))
    return dataset, pd.read_parquet(folder / "styles.parquet"), [t for t in dataset.tasks() if t not in practice]


def fit_population(seed: int, overrides: dict | None = None):
    """Population ``seed`` split into participants 1-76 (train) and 77-118 (held out), and MIND MELD fitted on
    the first with training seed ``seed``: ``(model, fit_seconds, fit_cpu_seconds, train, test, styles)``."""
    from mindmeld_lfd.meld import MindMeld, MindMeldConfig

    dataset, styles, tasks = population(seed)
    people = dataset.participants
    train = dataset.subset(participants=people[:76], tasks=tasks)
    test = dataset.subset(participants=people[76:], tasks=tasks)
    started, cpu = time.perf_counter(), cpu_seconds()
    model = MindMeld(MindMeldConfig(seed=seed, progress=False).replace(**(overrides or {}))).fit(train)
    return model, time.perf_counter() - started, cpu_seconds() - cpu, train, test, styles


def bench_population(seed: int, overrides: dict | None = None) -> str:
    from mindmeld_lfd.meld.report import evaluate_population, report_markdown, write_meld_report

    model, fit_seconds, fit_cpu, train, test, styles = fit_population(seed, overrides)
    people = train.participants
    report = evaluate_population(model, train, test, styles)
    write_meld_report(report, CACHE / "population_report", styles)

    embed_times = []
    for person in test.participants[:5]:
        part = test.subset(participants=[person], tasks=test.tasks(person)[: len(test.tasks(person)) // 2])
        started = time.perf_counter()
        model.embed(part)
        embed_times.append(time.perf_counter() - started)
    labels = train.subset(participants=people[:1]).table["label_0"].to_numpy()
    labels = np.tile(labels, max(1, 100_000 // len(labels)))[:100_000, None]
    started = time.perf_counter()
    model.correct(labels, model.mean_embedding_)
    throughput = len(labels) / (time.perf_counter() - started)

    def rho(frame, style):
        row = frame[frame["style"] == style]
        return float(row["spearman"].iloc[0]) if len(row) else float("nan")

    checks = [
        (
            "held-out pooled MAE improvement >= 60 %",
            report.held_out.improvement_mae >= 0.60,
            f"{report.held_out.improvement_mae:.1%}",
        ),
        (
            "in-sample pooled MAE improvement >= 65 %",
            report.in_sample.improvement_mae >= 0.65,
            f"{report.in_sample.improvement_mae:.1%}",
        ),
        (
            "|Spearman| CV projection vs true log gain >= 0.8",
            abs(rho(report.style_in_sample, "log_gain")) >= 0.8,
            f"{rho(report.style_in_sample, 'log_gain'):+.3f}",
        ),
        (
            "|Spearman| CV projection vs true delay >= 0.8",
            abs(rho(report.style_in_sample, "tau")) >= 0.8,
            f"{rho(report.style_in_sample, 'tau'):+.3f}",
        ),
        (
            "training 76 x 12 within 90 s on 2 cores (issue 15; was 180 s)",
            fit_seconds <= 90,
            f"{fit_seconds:.0f} s wall, {fit_cpu:.0f} s CPU, load average "
            f"{'/'.join(f'{v:.1f}' for v in os.getloadavg())} ({model.history_.epochs} epochs, best "
            f"{model.history_.best_epoch}"
            + (f"; {model.selection_.pilot_epochs} pilot epochs of the other coupling" if model.selection_ else "")
            + ")",
        ),
        (
            "embed one new participant < 2 s",
            statistics.median(embed_times) < 2,
            f"{statistics.median(embed_times):.2f} s (median of 5)",
        ),
        ("correct >= 50,000 labels/s", throughput >= 50_000, f"{throughput:,.0f} labels/s"),
    ]
    lines = ["| target | measured | met |", "|---|---|---|"]
    lines += [f"| {name} | {value} | {'yes' if ok else '**no**'} |" for name, ok, value in checks]
    if model.selection_ is not None:
        lines += ["", f"Coupling: {model.selection_.describe()}."]
    body = "\n".join(lines) + "\n\n" + report_markdown(report, None).replace("## ", "### ")
    return (
        f"Population: seed {seed}, 118 simulated teachers (default distribution), participants 1-76 train, "
        f"77-118 held out, 12 non-practice calibration tasks.\n\n{body}"
    )


def bench_replicates(seeds: list[int], overrides: dict | None = None) -> str:
    """The population benchmark's accuracy on several independent population draws (seed s: population s,
    training seed s; seed 1 is the defaults' validation population and is refused): one row per draw and
    the mean, since one draw of 42 held-out people is a noisy estimate of the target."""
    from mindmeld_lfd.meld.report import evaluate_population

    if 1 in seeds:
        raise SystemExit("bench_meld: population seed 1 chose the defaults (bench.meld_defaults); leave it out")
    rows = []
    for seed in seeds:
        model, fit_seconds, _, train, test, styles = fit_population(seed, overrides)
        report = evaluate_population(model, train, test, styles, amortized=False, dtw=False)
        spearman = report.style_in_sample.set_index("style")["spearman"]
        delay = styles.set_index("participant")["tau"]
        rows.append(
            {
                "seed": seed,
                "held_out": report.held_out.improvement_mae,
                "linear": personal_linear_baseline(test, model.half_width_),
                "in_sample": report.in_sample.improvement_mae,
                "log_gain": float(spearman.get("log_gain", np.nan)),
                "tau": float(spearman.get("tau", np.nan)),
                "anticipating_train": int((delay.loc[train.participants] < -0.1).sum()),
                "anticipating_test": int((delay.loc[test.participants] < -0.1).sum()),
                "fit": fit_seconds,
                "coupling": model.coupling_,
                "selection": None if model.selection_ is None else model.selection_.describe(),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    frame = pd.DataFrame(rows)
    lines = [
        "| population seed | held-out MAE improvement | per-person linear filter, held-out | in-sample | "
        "Spearman log gain / delay (training) | anticipating people (tau < -0.1 s), train / held-out | fit | "
        "coupling |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.seed} | {r.held_out:.1%} | {r.linear:.1%} | {r.in_sample:.1%} | {r.log_gain:+.2f} / {r.tau:+.2f} | "
        f"{r.anticipating_train} / {r.anticipating_test} | {r.fit:.0f} s | {r.coupling} |"
        for r in frame.itertuples()
    ]
    mean, spread = frame.mean(numeric_only=True), frame.std(numeric_only=True)
    lines.append(
        f"| **mean of {len(frame)}** | **{mean.held_out:.1%}** (sd {spread.held_out:.1%}) | {mean.linear:.1%} | "
        f"**{mean.in_sample:.1%}** (sd {spread.in_sample:.1%}) | {mean.log_gain:+.2f} / {mean.tau:+.2f} | "
        f"| {mean.fit:.0f} s | |"
    )
    met = lambda ok: "met" if ok else "**not met**"  # noqa: E731
    lines += [
        "",
        f"Mean over the {len(frame)} draws: held-out >= 60 %: {met(mean.held_out >= 0.60)}; "
        f"in-sample >= 65 %: {met(mean.in_sample >= 0.65)}; |Spearman| >= 0.8 for log gain and delay: "
        f"{met(abs(mean.log_gain) >= 0.8 and abs(mean.tau) >= 0.8)}.",
        "Each draw: 118 teachers from the default distribution, participants 1-76 train, 77-118 held out "
        "(embedded from the first half of their tasks, scored on the rest). The per-person linear filter "
        "(`personal_linear_baseline`: ridge regression of d on the person's own label window, fitted on the "
        "same first half) uses no other person; it is the reference a population model has to beat.",
    ]
    selections = [f"seed {r['seed']}: {r['selection']}" for r in rows if r["selection"]]
    if selections:
        lines.append("Coupling chosen (`style_coupling='auto'`): " + "; ".join(selections) + ".")
    return "\n".join(lines)


COMMAND = ".venv/bin/python -m bench.bench_meld"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--toy", action="store_true")
    parser.add_argument("--population", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--toy-seeds",
        default="0,1,2",
        metavar="SEEDS",
        help="training seeds of --toy (comma-separated; default 0,1,2)",
    )
    parser.add_argument(
        "--peer",
        type=Path,
        default=DEFAULT_PEER,
        metavar="DIR",
        help="folder of the original MIND MELD toy model and its run_toy.py (default ../shared/peers/"
        "mindmeld_original beside the repository); --toy runs it beside ours",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads of both implementations (default 1)")
    parser.add_argument(
        "--peer-epochs", type=int, default=3, help="epochs of the original --toy times before and after our fits"
    )
    parser.add_argument(
        "--full-peer",
        action="store_true",
        help="train the original until test MAE reduction 0.964 (about 20 minutes idle) and record its epochs",
    )
    parser.add_argument("--full-peer-log", type=Path, metavar="FILE", help="with --full-peer: keep its output here")
    parser.add_argument(
        "--full-peer-from",
        type=Path,
        metavar="FILE",
        help="with --full-peer: record a run already made (the saved output of run_toy.py --target 0.964)",
    )
    parser.add_argument("--toy-options", action="store_true", help="--toy also trains with TOY_OPTIONS per seed")
    parser.add_argument("--jobs", type=int, default=1, help="--toy: fit this many seeds at once (processes)")
    parser.add_argument(
        "--toy-record",
        action="store_true",
        help="write the last --toy measurements (runs/bench_meld/toy_side_by_side.json) into BENCHMARKS.md",
    )
    parser.add_argument(
        "--replicates",
        default="",
        metavar="SEEDS",
        help="comma-separated population seeds (not 1) for the accuracy on several population "
        "draws (about 4 minutes each; a run without options uses 0,2,3)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=JSON",
        help="override a MindMeldConfig field for --population / --replicates (e.g. style_coupling='\"mlp\"'); "
        "results are printed, not recorded in BENCHMARKS.md",
    )
    args = parser.parse_args(argv)
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        try:
            overrides[key] = json.loads(value)
        except ValueError:
            overrides[key] = value
    if args.threads < 1 or args.peer_epochs < 2:
        parser.error("--threads must be >= 1 and --peer-epochs >= 2")
    run_all = not (args.toy or args.population or args.replicates or args.full_peer or args.toy_record)
    if args.full_peer:
        body = bench_full_peer(args.peer, args.threads, args.full_peer_log, args.full_peer_from)
        print(body)
        record(
            "meld_original",
            "The original MIND MELD toy model trained to 0.964 (issue 15)",
            f"{COMMAND} --full-peer" + (f" --threads {args.threads}" if args.threads != 1 else ""),
            body,
        )
    if args.toy or run_all:
        measure_toy(
            [int(v) for v in args.toy_seeds.split(",") if v.strip()],
            args.peer,
            args.threads,
            args.peer_epochs,
            args.toy_options,
            args.jobs,
        )
    if args.toy or run_all or args.toy_record:
        if not TOY_MEASURED.is_file():
            raise SystemExit(f"bench_meld: {TOY_MEASURED} is missing; run --toy first")
        measured = json.loads(TOY_MEASURED.read_text())
        if not FULL_RUN.is_file():
            raise SystemExit(
                f"bench_meld: the measurements are in {TOY_MEASURED}; once --full-peer has recorded the original's "
                "epochs to 0.964, `--toy-record` writes them into BENCHMARKS.md"
            )
        body = render_toy(measured, load_full_run())
        print(body)
        seeds = ",".join(str(r["seed"]) for r in measured["runs"]["defaults"])
        options = (
            (f" --toy-seeds {seeds}" if seeds != "0,1,2" else "")
            + (f" --threads {measured['threads']}" if measured["threads"] != 1 else "")
            + (f" --jobs {measured['jobs']}" if measured["jobs"] != 1 else "")
            + (" --toy-options" if measured["toy_options"] else "")
        )
        record(
            "meld_toy",
            "MIND MELD on the authors' toy data, beside the original (issues 5, 15)",
            f"{COMMAND} --toy{options}",
            body,
        )
    if args.population or run_all:
        body = bench_population(args.seed, overrides)
        print(body)
        if overrides:
            print(f"(overrides {overrides}: not recorded)")
        else:
            record(
                "meld_population",
                "MIND MELD on a simulated population (issue 5)",
                f"{COMMAND} --population" + (f" --seed {args.seed}" if args.seed else ""),
                body,
            )
    if args.replicates or run_all:
        seeds = args.replicates or "0,2,3"
        body = bench_replicates([int(v) for v in seeds.split(",") if v.strip()], overrides)
        print(body)
        if overrides:
            print(f"(overrides {overrides}: not recorded)")
        else:
            record(
                "meld_replicates",
                "MIND MELD on several population draws (issue 5)",
                f"{COMMAND} --replicates {seeds}",
                body,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
