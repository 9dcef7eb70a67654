"""Benchmark: the power of the Reciprocal study's design under the learning-teacher model (issue 13).

One simulated study at nine people per condition is one draw: whether its Tukey Cooperative vs None
contrast lands under .05 is partly luck. This runs ``mindmeld-lfd simulate reciprocal-power`` (R
replications, each the whole study with new people) for a few teacher settings and study sizes, and
writes the share of replications that found what the paper found into BENCHMARKS.md:

* ``default``: the default learners, 27 and 54 people (9 and 18 per condition), over/under only (the paper);
* ``both``: the default learners, 27 people, both dimensions coached (the issue's delay target);
* ``step2x``: learners that move twice as far per message (``--learner-step 0.24``), 27 people: how strongly
  people would have to respond for the paper's design to find Cooperative vs None reliably;
* ``dtw``: the default learners, 27 people, every round's DTW style measured (``--dtw``), so Friedman's test of
  the DTW over/under magnitude round 1 vs 4 (the paper's Appendix) joins the family;
* ``semantic`` (with ``--semantic-model DIR``, a ``train --semantic`` model with its ``coach.json``): the default
  learners, 27 people, coached from the semantic space as in the paper.

Inputs: a run folder written by ``mindmeld-lfd demo`` (``model/`` with or without ``coach.json``,
``calibration.parquet``, ``tasks/``). Each variant's folder under ``--out`` is resumable (rerun the command).

Run: ``.venv/bin/python -m bench.reciprocal_power --run runs/demo``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

VARIANTS = {
    "default": ["--participants", "27,54"],
    "both": ["--participants", "27", "--dimensions", "both"],
    "step2x": ["--participants", "27", "--learner-step", "0.24"],
    "dtw": ["--participants", "27", "--dtw"],
    "semantic": ["--participants", "27"],
}


def _command(run: Path, out: Path, name: str, args) -> list[str]:
    model = Path(args.semantic_model) if name == "semantic" else run / "model"
    command = [sys.executable, "-m", "mindmeld_lfd.cli", "simulate", "reciprocal-power", "--model", str(model)]
    if not (model / "coach.json").exists():
        command += ["--calibration", str(run / "calibration.parquet")]
    command += ["--tasks", str(run / "tasks"), "--out", str(out / name), "--replications", str(args.replications)]
    return command + ["--seed", str(args.seed), "--jobs", str(args.jobs), *VARIANTS[name]]


def main(argv=None) -> None:
    from bench._record import record

    parser = argparse.ArgumentParser()
    parser.add_argument("--run", default="runs/demo", help="run folder of `mindmeld-lfd demo`")
    parser.add_argument("--out", default="runs/reciprocal_power")
    parser.add_argument("--replications", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--variants", default=None, help=f"comma-separated of {', '.join(VARIANTS)} (default: all)")
    parser.add_argument("--semantic-model", default=None, help="a `train --semantic` model for the semantic variant")
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    run, out = Path(args.run), Path(args.out)
    tables, seconds = [], {}
    names = (
        args.variants.split(",") if args.variants else [v for v in VARIANTS if v != "semantic" or args.semantic_model]
    )
    if "semantic" in names and not args.semantic_model:
        parser.error("the semantic variant needs --semantic-model DIR")
    for name in names:
        started = time.perf_counter()
        subprocess.run(_command(run, out, name, args), check=True)
        seconds[name] = time.perf_counter() - started
        tables.append(pd.read_csv(out / name / "power.csv").assign(variant=name))
    table = pd.concat(tables, ignore_index=True)
    lines = [
        f"Run folder `{run}` (its MIND MELD model and task set"
        + (f"; semantic: `{args.semantic_model}`" if args.semantic_model else "")
        + f"), {args.replications} replications per variant and "
        f"size, seeds {args.seed}-{args.seed + args.replications - 1}; wall per variant: "
        + ", ".join(f"{k} {v:.0f} s" for k, v in seconds.items())
        + " (resumed variants count only what ran now).",
        "",
        "*as paper*: share of replications whose test came out as in the paper (significant at .05 in the paper's "
        "direction = the power; `rm-anova none`: not significant), Wilson 95 % interval. Synthetic learning "
        "teachers, not people.",
        "",
        "| variant | people | dimension | test | as paper | 95 % interval | median p | mean effect |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples(index=False):
        lines.append(
            f"| {r.variant} | {r.participants} | {r.dimension} | {r.test} | {r.as_paper:.0%} | "
            f"{r.low:.0%}-{r.high:.0%} | {r.median_p:.3g} | {r.mean_effect:+.3f} |"
        )
    body = "\n".join(lines)
    print(body)
    if not args.no_record:
        record(
            "reciprocal_power",
            "Reciprocal MIND MELD: power of the study design under the learning teachers",
            f".venv/bin/python -m bench.reciprocal_power --run {run} --replications {args.replications}"
            + (f" --semantic-model {args.semantic_model}" if args.semantic_model else ""),
            body,
        )


if __name__ == "__main__":
    main()
