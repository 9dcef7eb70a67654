"""Benchmark: Reciprocal MIND MELD on the driving domain (issue 13's targets), one column per MIND MELD model.

Inputs: a run folder with the calibration data, the unseen test people, their DTW style measures, their
true styles and the task set (what ``mindmeld-lfd demo`` writes: ``calibration.parquet``, ``test.parquet``,
``style_measures.parquet``, ``styles.parquet``, ``tasks/``) and one or more trained models
(``--models default=runs/demo/model,semantic=DIR,paper=DIR``: the default MIND MELD, ``train --semantic``,
``train --preset paper``). For each model:

1. MIND MELD itself: label improvement (MAE) on the unseen people, embedded from half their tasks and
   scored on the other half (what the package's extras over the paper's Eq. 2 buy).
2. The coach on the calibration participants: ``w*`` (Eq. 1), both boundaries through it (categories from
   the DTW measures), Spearman(|eps|, |DTW|); ``coach.json`` beside the model is used when there is one.
3. ``coach`` on the unseen people: does the advice direction (sign of eps_o/u) agree with the true
   over/under tendency (sign of log g) for people with |log g| > 0.15?
4. The simulated study into a study store (``OUT/NAME/study.db``, 27 learning teachers, 9 per condition,
   4 rounds of the 12 non-practice tasks) and its report read back from the store (``OUT/NAME/report``):
   delta epsilon per condition, the ANOVA and Tukey p values, tracking Spearman.
5. Why the "vs None" contrasts are weak or strong: the slope of signed eps on the true log-gain change,
   the noise of a re-estimated eps around it, the true movement per condition, Cohen's d and the group
   size a two-sample t test would need for 80 % power.

Run: ``.venv/bin/python -m bench.bench_reciprocal --run runs/demo --models default=runs/demo/model``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd


def _say(*parts):
    print(time.strftime("%H:%M:%S"), *parts, flush=True)


def _models(text: str) -> dict[str, Path]:
    out = {}
    for item in text.split(","):
        name, _, path = item.partition("=")
        out[name.strip()] = Path(path.strip())
    return out


def _why(rounds: pd.DataFrame, deltas: pd.DataFrame) -> dict:
    """Effect vs noise (module docstring, 5.)."""
    from statsmodels.stats.power import TTestIndPower

    ordered = rounds.sort_values(["participant", "round"])
    steps = ordered.groupby("participant")[["epsilon_over_under", "true_log_gain"]].diff().dropna()
    slope, intercept = np.polyfit(steps["true_log_gain"], steps["epsilon_over_under"], 1)
    noise = float(np.std(steps["epsilon_over_under"] - (slope * steps["true_log_gain"] + intercept), ddof=2))
    true = ordered.groupby("participant").agg(
        condition=("condition", "first"),
        first=("true_log_gain", "first"),
        last=("true_log_gain", "last"),
    )
    true["toward"] = true["first"].abs() - true["last"].abs()
    d = deltas.set_index("participant")["delta_epsilon"]
    out = {"slope": float(slope), "noise": noise, "true_toward": true.groupby("condition")["toward"].mean().to_dict()}
    out["true_first"] = true.assign(first=true["first"].abs()).groupby("condition")["first"].mean().to_dict()
    spoken = ordered[(ordered["condition"] == "cooperative") & ordered["message"].notna()]["message"]
    out["keep_share"] = float(spoken.str.contains("Keep it up").mean()) if len(spoken) else float("nan")
    from mindmeld_lfd.analysis.reciprocal import delta_epsilon_anova

    for last in range(2, int(rounds["round"].max()) + 1):
        tukey = delta_epsilon_anova(rounds[rounds["round"] <= last]).set_index("groups")["p"]
        for pair in ("cooperative vs none", "adversarial vs none"):
            out[f"tukey_{pair}_{last}"] = float(tukey[f"delta eps_over_under: {pair}"])
    none = d[true["condition"] == "none"]
    for condition in ("cooperative", "adversarial"):
        other = d[true["condition"] == condition]
        pooled = np.sqrt((other.var(ddof=1) + none.var(ddof=1)) / 2)
        effect = float(abs(other.mean() - none.mean()) / pooled)
        n = TTestIndPower().solve_power(effect_size=effect, alpha=0.05 / 3, power=0.8) if effect > 0 else np.inf
        out[f"d_{condition}"] = effect
        out[f"n_{condition}"] = float(n)
    return out


def _why_from_store(folder: Path) -> dict:
    from mindmeld_lfd.analysis.reciprocal import delta_epsilon, rounds_frame
    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.study.reciprocal_runner import STORE_FILE, STUDY

    with StudyStore.open(folder / STORE_FILE) as store, store.snapshot():
        rounds = rounds_frame(store.participants(STUDY), store.events(STUDY), store.embeddings(STUDY))
    return _why(rounds, delta_epsilon(rounds))


def bench_model(name, model_dir, run: Path, out: Path, args) -> dict:
    from mindmeld_lfd.analysis.reciprocal import delta_epsilon, rounds_frame
    from mindmeld_lfd.analysis.reciprocal_report import write_reciprocal_report
    from mindmeld_lfd.analysis.study import from_store
    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.meld.evaluate import evaluate
    from mindmeld_lfd.meld.identity import without_untrained_tasks
    from mindmeld_lfd.reciprocal.coach import Coach
    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE
    from mindmeld_lfd.reciprocal.figures import plot_semantic_space
    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.study.reciprocal_runner import STORE_FILE, STUDY, run_reciprocal_study
    from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig
    from mindmeld_lfd.tasks.dataset import read_dataset
    from mindmeld_lfd.tasks.io import load_task_set

    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    model = MindMeld.load(model_dir)
    calibration = read_dataset(run / "calibration.parquet")
    calibration = calibration.subset(participants=[p for p in calibration.participants if p in model.participants_])
    # the demo's model was trained on 12 of the 16 tasks (not the practice ones): its training data, as the coach's
    calibration, _ = without_untrained_tasks(model.fingerprints_, calibration)
    measures = pd.read_parquet(run / "style_measures.parquet")
    styles = pd.read_parquet(run / "styles.parquet").set_index("participant")
    test = read_dataset(run / "test.parquet")
    row = {
        "model": name,
        "coupling": model.coupling_,
        "preset": "paper" if model.config.refine_embeddings is False else "",
    }
    row["training_seconds"] = model.history_.seconds

    t0 = time.process_time()
    evaluation = evaluate(model, test, embed_tasks="half", membership="new")
    row["improvement_unseen"] = float(evaluation.improvement_mae)
    row["evaluate_cpu_seconds"] = time.process_time() - t0
    _say(name, "unseen improvement", row["improvement_unseen"])

    t0 = time.process_time()
    if (Path(model_dir) / COACH_FILE).exists():
        coach, row["coach_from"] = Coach.load(model_dir), "coach.json"
    else:
        coach = Coach(seed=args.seed).fit(
            model, calibration, measures[measures.participant.isin(calibration.participants)]
        )
        row["coach_from"] = "fitted here"
    row["coach_cpu_seconds"] = time.process_time() - t0
    coach.save(folder / "coach.json")
    row["w_star_correction"] = coach.predicted_correction_
    row["spearman"] = coach.axes_.spearman
    row["signed_spearman"] = coach.axes_.signed_spearman
    from mindmeld_lfd.reciprocal.calibration_participants import calibration_embeddings

    plot_semantic_space(coach.axes_, calibration_embeddings(model, calibration), measures, folder / "fig1.png")
    _say(name, "coach", row["spearman"])

    signs = []
    for person, embedding in evaluation.embeddings.items():
        eps = coach.epsilon(embedding.w)
        signs.append((eps["over_under"], eps["delay"], styles.loc[person, "log_gain"], styles.loc[person, "delay"]))
    unseen = pd.DataFrame(signs, columns=["eps_ou", "eps_delay", "log_gain", "delay"])
    clear = unseen[unseen.log_gain.abs() > 0.15]
    row["agree"], row["agree_n"] = float(np.mean(np.sign(clear.eps_ou) == np.sign(clear.log_gain))), len(clear)
    clear = unseen[unseen.delay.abs() > 0.1]
    row["agree_delay"], row["agree_delay_n"] = (
        float(np.mean(np.sign(clear.eps_delay) == np.sign(clear.delay))),
        len(clear),
    )

    tasks = list(load_task_set(run / "tasks").training_tasks)
    config = ReciprocalStudyConfig(args.participants, args.rounds, args.dimensions, args.seed)
    t0 = time.perf_counter()
    run_reciprocal_study(
        folder, model, coach, tasks, config, model_dir=model_dir, tasks_dir=run / "tasks", jobs=args.jobs
    )
    row["study_seconds"] = time.perf_counter() - t0
    with StudyStore.open(folder / STORE_FILE) as store:
        tables = from_store(store, STUDY)
    summary = write_reciprocal_report(tables, folder / "report", command=f"bench_reciprocal ({name})")[
        "reciprocal_study"
    ]
    tests = {t["name"]: t for t in summary["tests"]}
    row["summary"] = summary
    rounds = rounds_frame(tables.participants, tables.events, tables.embeddings)
    deltas = delta_epsilon(rounds)
    row["delta_sd"] = deltas.groupby("condition")["delta_epsilon"].std(ddof=1).to_dict()
    key = "delta_epsilon_over_under: Tukey HSD (post hoc): delta eps_over_under: "
    row["tukey"] = {pair: tests[key + pair]["p"] for pair in ("adversarial vs cooperative", "adversarial vs none",
                                                              "cooperative vs none") if key + pair in tests}  # fmt: skip
    row["rm"] = {
        c: tests.get(f"epsilon_first_last_over_under: repeated-measures ANOVA: {c}: |eps_over_under| round 1 vs "
                     f"round {args.rounds}", {}).get("p") for c in ("cooperative", "adversarial", "none")}  # fmt: skip
    row["friedman"] = {
        c: tests.get(f"dtw_friedman_over_under: Friedman: {c}: |dtw_over_under| round 1 vs round {args.rounds}",
                     {}).get("p") for c in ("cooperative", "adversarial", "none")}  # fmt: skip
    row["tracking"] = tests.get(
        "tracking_over_under: Spearman: true change of true_log_gain ~ change of eps_over_under", {}
    ).get("statistic")
    row["why"] = _why(rounds, deltas)
    _say(name, "study", summary["delta_epsilon"], row["tukey"])
    (folder / "bench.json").write_text(json.dumps(row, indent=1, default=float) + "\n")
    return row


def _table(rows: list[dict], args) -> list[str]:
    def cell(value, fmt="{:.3f}"):
        return "—" if value is None or (isinstance(value, float) and np.isnan(value)) else fmt.format(value)

    names = [r["model"] for r in rows]
    lines = ["| measure | " + " | ".join(names) + " | target |", "|---|" + "---|" * len(names) + "---|"]

    def add(label, values, target="—"):
        lines.append(f"| {label} | " + " | ".join(values) + f" | {target} |")

    add("style coupling", [r["coupling"] for r in rows])
    add("MIND MELD training (s, as recorded)", [cell(r["training_seconds"], "{:.0f}") for r in rows])
    add("label improvement (MAE) on unseen people, half tasks embedded", [cell(100 * r["improvement_unseen"], "{:.1f} %") for r in rows])  # fmt: skip
    add("coach from", [r["coach_from"] for r in rows])
    add("w* predicted mean \\|d_hat\\| (deg)", [cell(r["w_star_correction"], "{:.1f}") for r in rows], "near 0")
    add("Spearman(\\|eps_o/u\\|, \\|DTW o/u\\|), calibration", [cell(r["spearman"]["over_under"]) for r in rows], ">= 0.9 (paper .84)")  # fmt: skip
    add("same, signed", [cell(r["signed_spearman"]["over_under"]) for r in rows])
    add("Spearman(\\|eps_delay\\|, \\|DTW delay\\|)", [cell(r["spearman"]["delay"]) for r in rows])
    add("coach direction = sign(log g), unseen \\|log g\\| > 0.15", [f"{r['agree']:.1%} of {r['agree_n']}" for r in rows], ">= 90 %")  # fmt: skip
    add("delay direction = sign(tau), unseen \\|tau\\| > 0.1 s", [f"{r['agree_delay']:.1%} of {r['agree_delay_n']}" for r in rows])  # fmt: skip
    for c in ("cooperative", "adversarial", "none"):
        add(f"delta eps_o/u {c}: mean (sd)", [f"{r['summary']['delta_epsilon'].get(c, np.nan):+.3f} ({r['delta_sd'].get(c, np.nan):.3f})" for r in rows],  # fmt: skip
            {"cooperative": "> 0 (paper .33)", "adversarial": "< 0 (paper -.30)", "none": "≈ 0 (paper .01)"}[c])  # fmt: skip
    add("one-way ANOVA p", [cell(r["summary"]["anova_p"], "{:.2g}") for r in rows], "< .001")
    for pair, target in (("cooperative vs none", "< .05"), ("adversarial vs none", "< .05"), ("adversarial vs cooperative", "—")):  # fmt: skip
        add(f"Tukey {pair} p", [cell(r["tukey"].get(pair), "{:.3g}") for r in rows], target)
    for c in ("cooperative", "adversarial", "none"):
        add(f"RM ANOVA \\|eps\\| round 1 vs {args.rounds}, {c}: p", [cell(r["rm"].get(c), "{:.3g}") for r in rows])
    for c in ("cooperative", "adversarial", "none"):
        add(f"Friedman \\|DTW o/u\\| round 1 vs {args.rounds}, {c}: p", [cell(r["friedman"].get(c), "{:.3g}") for r in rows])  # fmt: skip
    add("tracking Spearman(true d log g, d eps)", [cell(r["tracking"]) for r in rows], ">= 0.8")
    add("why: eps per unit log g (slope over round-to-round steps)", [cell(r["why"]["slope"]) for r in rows])
    add("why: sd of a step's eps around that line (re-estimation noise)", [cell(r["why"]["noise"]) for r in rows])
    for c in ("cooperative", "adversarial", "none"):
        add(f"why: true \\|log g\\| at round 1 -> moved toward 0, {c}",
            [f"{r['why']['true_first'].get(c, np.nan):.3f} -> {r['why']['true_toward'].get(c, np.nan):+.3f}" for r in rows])  # fmt: skip
    add("why: share of Cooperative messages that are Q1's 'Keep it up' (no step)", [f"{r['why']['keep_share']:.0%}" for r in rows])  # fmt: skip
    for c in ("cooperative", "adversarial"):
        add(f"why: Cohen's d {c} vs none; n per group for 80 % power (alpha .05/3)",
            [f"{r['why'][f'd_{c}']:.2f}; {r['why'][f'n_{c}']:.0f}" for r in rows])  # fmt: skip
    for last in range(2, args.rounds + 1):
        add(f"why: Tukey p coop vs none / adv vs none, delta eps = round 1 - round {last}",
            [f"{r['why'][f'tukey_cooperative vs none_{last}']:.3g} / {r['why'][f'tukey_adversarial vs none_{last}']:.3g}" for r in rows])  # fmt: skip
    add("simulated study wall (s)", [cell(r["study_seconds"], "{:.0f}") for r in rows])
    return lines


def main(argv=None) -> None:
    from bench._record import record

    parser = argparse.ArgumentParser()
    parser.add_argument("--run", default="runs/demo")
    parser.add_argument("--models", default=None, help="NAME=MODEL_DIR,... (default: default=RUN/model)")
    parser.add_argument("--out", default="runs/bench_reciprocal")
    parser.add_argument("--participants", type=int, default=27)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--dimensions", default="over_under")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reuse", action="store_true", help="take OUT/NAME/bench.json where an earlier run wrote it")
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    run, out = Path(args.run), Path(args.out)
    models = _models(args.models or f"default={run / 'model'}")
    started = time.perf_counter()
    rows = [
        json.loads((out / name / "bench.json").read_text())
        if args.reuse and (out / name / "bench.json").is_file()
        else bench_model(name, path, run, out, args)
        for name, path in models.items()
    ]
    for row in rows:  # the diagnostics again from the stored study (cheap; reused rows get the current ones)
        row["why"] = _why_from_store(out / row["model"])
    lines = [
        f"Run folder `{run}` (calibration and unseen people, tasks); models: "
        + ", ".join(f"{n} = `{p}`" for n, p in models.items())
        + f". Study: {args.participants} learning teachers (default distributions), {args.rounds} rounds, "
        f"dimensions `{args.dimensions}`, seed {args.seed}, {args.jobs} processes, written to the study store and "
        f"read back by the report. Total {time.perf_counter() - started:.0f} s wall, load "
        f"{os.getloadavg()[0]:.1f} at the end.",
        "",
        *_table(rows, args),
    ]
    body = "\n".join(lines)
    (out / "bench_reciprocal.md").write_text(body + "\n", encoding="utf-8")
    print(body, flush=True)
    if not args.no_record:
        record(
            "reciprocal",
            "Reciprocal MIND MELD (coach, boundaries, simulated study), per MIND MELD model",
            f".venv/bin/python -m bench.bench_reciprocal --run {run} --models {args.models or 'default'}",
            body,
        )


if __name__ == "__main__":
    main()
