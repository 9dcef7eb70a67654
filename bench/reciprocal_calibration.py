"""Benchmark: the learning teachers' response to advice against the paper's people (issue 13).

The learners of the simulated Reciprocal study (``teachers/learning.py``) are this package's assumption. The
paper reports how its 27 people moved (Reciprocal Sec. V-a, Table II): per condition the mean (SD) of
``|eps_o/u|`` at round 1 and round 4 and of ``delta_eps = |eps_1| - |eps_4|``. Its embedding's units are not
ours, so the comparison is made unit-free: every figure divided by the pooled within-condition SD of
``|eps|`` at round 1 (the spread of where people start), plus each condition's ratio of round-4 to round-1
means. For each learner setting this runs R replications of the 27-person study (seeds ``seed .. seed+R-1``,
the same people across settings) and prints those figures beside the paper's, and the RMS of the
differences over the nine unit-free figures (Delta-eps mean and SD and the round-4/round-1 ratio per condition).
A setting may also move where the study's people start (the fifth value: the mean of their log gains; the
calibration people, whose quartiles the coach uses, stay centred on the perfect gain).

Run: ``.venv/bin/python -m bench.reciprocal_calibration --run runs/demo [--replications 10]
[--setting NAME=STEP,COMPLIANCE_LOW,COMPLIANCE_HIGH[,DRIFT[,LOG_GAIN_MEAN]] ...] [--no-record]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

PAPER = {
    "cooperative": {"first": (0.47, 0.20), "last": (0.14, 0.07), "delta": (0.33, 0.2)},
    "adversarial": {"first": (0.37, 0.20), "last": (0.67, 0.11), "delta": (-0.30, 0.2)},
    "none": {"first": (0.31, 0.25), "last": (0.30, 0.22), "delta": (0.01, 0.2)},
}
"""Reciprocal Sec. V-a and Table II: per condition, mean and SD of |eps_o/u| at round 1 and 4 and of Delta-eps."""
CONDITIONS = ("cooperative", "adversarial", "none")
DEFAULT_SETTINGS = ("default=0.12,0.6,1.0",)


def unit_free(summary: dict) -> dict:
    """Per condition: Delta-eps mean and SD and the round-4 SD in units of the pooled round-1 SD, and the ratio
    of the round-4 to the round-1 mean; ``summary`` is :data:`PAPER`'s shape."""
    pooled = math.sqrt(np.mean([summary[c]["first"][1] ** 2 for c in CONDITIONS]))
    out = {}
    for c in CONDITIONS:
        s = summary[c]
        out[f"{c} first mean / sd1"] = s["first"][0] / pooled
        out[f"{c} delta mean / sd1"] = s["delta"][0] / pooled
        out[f"{c} delta sd / sd1"] = s["delta"][1] / pooled
        out[f"{c} last sd / sd1"] = s["last"][1] / pooled
        out[f"{c} last / first"] = s["last"][0] / s["first"][0]
    return out


SCORED = ("delta mean / sd1", "delta sd / sd1", "last / first")
"""The unit-free figures the RMS difference is taken over."""


def study_summary(rounds: pd.DataFrame) -> dict:
    """:data:`PAPER`'s shape from one simulated study's rounds frame (over/under)."""
    from mindmeld_lfd.analysis.reciprocal import delta_epsilon

    frame = delta_epsilon(rounds, "over_under")
    out = {}
    for c in CONDITIONS:
        part = frame[frame["condition"] == c]
        out[c] = {
            "first": (part["epsilon_first"].mean(), part["epsilon_first"].std(ddof=1)),
            "last": (part["epsilon_last"].mean(), part["epsilon_last"].std(ddof=1)),
            "delta": (part["delta_epsilon"].mean(), part["delta_epsilon"].std(ddof=1)),
        }
    return out


def rms_difference(figures: dict, paper: dict) -> float:
    keys = [k for k in paper if k.split(" ", 1)[1] in SCORED]
    return math.sqrt(np.mean([(figures[k] - paper[k]) ** 2 for k in keys]))


def parse_setting(text: str):
    from mindmeld_lfd.teachers.learning import LearnerDistribution
    from mindmeld_lfd.teachers.style_model import PopulationDistribution

    name, _, values = text.partition("=")
    step, low, high, *rest = (float(v) for v in values.split(","))
    learners = LearnerDistribution(log_gain_step_median=step, compliance_low=low, compliance_high=high)
    if rest:
        learners = replace(learners, log_gain_drift=rest[0])
    population = PopulationDistribution(log_gain_mean=rest[1]) if len(rest) > 1 else PopulationDistribution()
    return name, learners, population


def main(argv=None) -> None:
    from tqdm.auto import tqdm

    from bench._record import record
    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.reciprocal.coach import Coach
    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE
    from mindmeld_lfd.study.reciprocal_power import power_table, replication_tests
    from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig, simulate_reciprocal_study
    from mindmeld_lfd.tasks.dataset import read_dataset
    from mindmeld_lfd.tasks.io import load_task_set

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", default="runs/demo", help="run folder of `mindmeld-lfd demo`")
    parser.add_argument(
        "--model",
        default=None,
        help="model folder (default: RUN/model); without a coach.json one is fitted on "
        "RUN/calibration.parquet and saved there",
    )
    parser.add_argument("--replications", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument(
        "--setting",
        action="append",
        default=None,
        help="NAME=STEP,COMPLIANCE_LOW,COMPLIANCE_HIGH[,DRIFT[,LOG_GAIN_MEAN]] (LOG_GAIN_MEAN: where the study's "
        "people's log gains centre, 0 = the perfect gain, as the calibration people's)",
    )
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    run = Path(args.run)
    model_dir = Path(args.model) if args.model else run / "model"
    model = MindMeld.load(model_dir)
    if (model_dir / COACH_FILE).exists():
        coach = Coach.load(model_dir)
    else:  # `make demo` writes no coach: fitted on the demo's calibration data, as `--calibration` does
        coach = Coach(seed=args.seed).fit(model, read_dataset(run / "calibration.parquet"))
        coach.save(model_dir)
    tasks = list(load_task_set(run / "tasks").training_tasks)
    paper = unit_free(PAPER)
    settings = [parse_setting(s) for s in (args.setting or DEFAULT_SETTINGS)]
    columns, seconds, power = {"paper": paper}, {}, {}
    for name, learners, population in settings:
        started = time.perf_counter()
        per_replication, tests = [], []
        for r in tqdm(range(args.replications), desc=name, unit="study"):
            config = ReciprocalStudyConfig(
                seed=args.seed + r, learners=learners, population=population, measure_style=False
            )
            rounds, _ = simulate_reciprocal_study(model, coach, tasks, config, jobs=args.jobs)
            per_replication.append(unit_free(study_summary(rounds)))
            tests += [{"participants": 27, "replication": r, **t} for t in replication_tests(rounds, "over_under")]
        columns[name] = {k: float(np.mean([f[k] for f in per_replication])) for k in paper}
        shares = power_table(pd.DataFrame(tests)).set_index("test")
        power[name] = {t: f"{row.as_paper:.0%} ({row.low:.0%}-{row.high:.0%})" for t, row in shares.iterrows()}
        seconds[name] = time.perf_counter() - started
        print(f"{name}: RMS {rms_difference(columns[name], paper):.3f} ({seconds[name]:.0f} s)", flush=True)
    table = pd.DataFrame(columns)
    table.loc["RMS difference (scored rows)"] = [math.nan] + [rms_difference(columns[n], paper) for n, _, _ in settings]
    print(table.round(3).to_string())
    shares = pd.DataFrame(power)
    print(shares.to_string())
    if args.no_record:
        return
    described = "; ".join(
        f"`{n}`: step {d.log_gain_step_median:g}, compliance {d.compliance_low:g}-{d.compliance_high:g}, "
        f"drift {d.log_gain_drift:g}"
        + (f", study people's log gain mean {p.log_gain_mean:g}" if p.log_gain_mean else "")
        for n, d, p in settings
    )
    text = (
        f"Model `{model_dir}`, task set `{run / 'tasks'}`; 27 learning teachers, 4 rounds, over/under coached; "
        f"{args.replications} replications per setting (seeds {args.seed}-{args.seed + args.replications - 1}, the "
        f"same people in every setting); settings: {described}. Every figure is in units of the pooled round-1 SD "
        "of |eps| (or a ratio of means): the paper's from Sec. V-a / Table II, ours the mean over replications.\n\n"
        + table.to_markdown(floatfmt=".3f")
        + "\n\nThe same replications' tests (`study/reciprocal_power.py`): the share that came out as the paper's "
        "(significant at .05 in its direction; for None's round 1 vs 4, not significant), Wilson 95 % interval.\n\n"
        + shares.to_markdown()
    )
    command = "python -m bench.reciprocal_calibration " + " ".join(argv if argv is not None else sys.argv[1:])
    record("reciprocal_calibration", "Reciprocal MIND MELD: the learning teachers against the paper's people",
           command, text)  # fmt: skip


if __name__ == "__main__":
    main()
