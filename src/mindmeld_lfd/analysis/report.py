"""The MIND MELD study report: every test of the paper's Sec. VI on one study's tables, with its figures.

:func:`write_report` writes ``report.md``, a self-contained ``report.html``, ``summary.json``
(``{"mindmeld_study": {"tests": [...], "conditions": {...}}}``) and ``figures/*.png`` into a
folder. A test that cannot run on the data (a condition missing, too few participants, no
survey answers) is a "could not run" note saying which test and why, never a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.analysis import counts, distance, figures, labels, participant_kinds, questionnaires, survival
from mindmeld_lfd.analysis.correlation import (
    STYLE_MEASURES,
    advantage_correlations,
    embedding_matrix,
    embedding_style_correlations,
    experience_correlations,
    mindmeld_advantage,
    true_style_correlations,
)
from mindmeld_lfd.analysis.given_model import given_model_note
from mindmeld_lfd.analysis.paper import goal_probabilities, paper_rows, table_one
from mindmeld_lfd.analysis.participant_status import mindmeld_text, not_complete
from mindmeld_lfd.analysis.render import number, to_html, to_markdown
from mindmeld_lfd.analysis.repeated import NoVariation
from mindmeld_lfd.analysis.report_run import ReportRun, demographics_table
from mindmeld_lfd.analysis.results import (
    LFD_CONDITIONS,
    UPPER_BOUND,
    conditions_present,
)
from mindmeld_lfd.analysis.software import software_record, software_text
from mindmeld_lfd.analysis.study import StudyTables

UPPER_BOUND_ROW = f"{UPPER_BOUND} (upper bound)"
"""The condition cell of oracle-DAgger's row in the report's per-condition tables."""
UPPER_BOUND_TEXT = (
    f"{UPPER_BOUND_ROW}: oracle-DAgger, DAgger with the label oracle as the teacher, is the study's upper bound, not "
    "one of the paper's three conditions: it is shown beside them in the tables and as the grey dashed curve of "
    "Figs. 4 and 5, and left out of every test (log-rank, Poisson GEE, RM ANOVA, Table I)."
)
REFERENCE_CAPTION = " Grey dashed: oracle-DAgger, the upper bound (not in the tests)."


def _upper_bound_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """oracle-DAgger's evaluations (none when the study ran ``--no-oracle-dagger``)."""
    return trials[trials["condition"] == UPPER_BOUND] if len(trials) else trials


def _condition_row(label: str, rows_c: pd.DataFrame) -> list:
    """A row of the Study section's table: one condition's evaluations."""
    return [label, rows_c["participant"].nunique(), len(rows_c), int(rows_c["goal_reached"].sum()),
            number(rows_c["final_distance"].mean()), int(rows_c["iteration"].max())]  # fmt: skip


def _study_section(
    run: ReportRun, tables: StudyTables, trials: pd.DataFrame, software: dict, reference: pd.DataFrame
) -> None:
    s = run.section("Study")
    p = tables.participants
    groups = p["group"].value_counts().to_dict() if len(p) else {}
    s.text(
        f"Study {tables.name!r} (kind {tables.kind}, seed {tables.seed}): {len(p)} participants "
        f"({', '.join(f'{n} {g}' for g, n in sorted(groups.items())) or 'none'}), {len(trials)} evaluations."
        + (f" {text}" if (text := mindmeld_text(p)) else "")
    )
    if text := participant_kinds.study_text(tables):  # a people study: how many people, how many bots
        s.text(text)
    if text := software_text(software["software"], software["software_changes"]):
        s.text(text)
    present = conditions_present(trials)
    missing = [c for c in LFD_CONDITIONS if c not in present]
    if missing:
        run.skip(s, f"condition {', '.join(missing)} has no evaluations: every comparison with it is left out")
    tested = p[p["group"] == "test"]["participant"] if len(p) else pd.Series(dtype=str)
    without = sorted(set(tested) - set(trials["participant"]))
    if without:
        run.skip(s, f"test participant(s) {', '.join(without)} have no evaluations: left out of every LfD test")
    rows = [_condition_row(c, trials[trials["condition"] == c]) for c in present]
    if len(reference):
        rows.append(_condition_row(UPPER_BOUND_ROW, reference))
    s.table(
        ("condition", "participants", "evaluations", "goals reached", "mean final distance (m)", "last iteration"), rows
    )
    if len(reference):
        s.text(UPPER_BOUND_TEXT)
    demographics_table(s, questionnaires.demographics(tables.surveys), not tables.surveys.empty)


def _goal_sections(run: ReportRun, trials: pd.DataFrame, reference: pd.DataFrame) -> None:
    s = run.section("H3: reaching the goal (Fig. 4, Kaplan-Meier and log-rank)")
    curves = run.attempt(s, "Kaplan-Meier of reaching the goal", lambda: survival.goal_curves(trials))
    upper = None
    if curves is not None and len(reference):
        upper = run.attempt(s, "Kaplan-Meier of oracle-DAgger (the upper bound)",
                            lambda: survival.goal_curves(reference, wanted=(UPPER_BOUND,)))  # fmt: skip
    if curves is not None:
        run.frames["curves"] = curves  # the three conditions only: the paper's readings are taken on these
        shown = (
            curves if upper is None else pd.concat([curves, upper], ignore_index=True).sort_values("k", kind="stable")
        )
        rows = []
        for (k, condition), part in shown.groupby(["k", "condition"], sort=False):
            reached = part[part["probability"] >= 0.5]
            median = number(reached["iteration"].iloc[0]) if len(reached) else "not reached"
            label = UPPER_BOUND_ROW if condition == UPPER_BOUND else condition
            rows.append([k, label, number(part["probability"].iloc[-1]), median, number(part["n"].iloc[0])])
        s.table(("k", "condition", "P(reached k times) at the last iteration", "median iteration", "n"), rows)
        run.figure(s, "fig4_goal_probability",
                   "Fig. 4: probability of reaching the goal once (a), twice (b), three (c) and four times (d) by "
                   "iteration, Kaplan-Meier with 95 % CI." + (REFERENCE_CAPTION if upper is not None else ""),
                   lambda path: figures.goal_probability_figure(curves, path, reference=upper, footer=run.footer))  # fmt: skip
    run.record(s, "logrank", run.attempt(s, "log-rank tests", lambda: survival.goal_logrank(trials)))
    s = run.section("H3: how often the goal was reached (Poisson GEE)")
    run.record(
        s, "poisson", run.attempt(s, "Poisson regression of goal counts", lambda: counts.goal_count_regression(trials))
    )


ONE_ITERATION = "the study ran 1 iteration: every condition evaluates the shared initial policy, so they cannot differ"
"""Why a 1-iteration MIND MELD study's final distances are identical across conditions."""


def _why_no_variation(compute, iterations):
    """``compute()``; a :class:`~mindmeld_lfd.analysis.repeated.NoVariation` of a 1-iteration study says why."""
    try:
        return compute()
    except NoVariation as exc:
        if iterations == 1:
            exc.args = (f"{exc} ({ONE_ITERATION})",)
        raise


def _iterations(tables: StudyTables, trials: pd.DataFrame):
    """The iterations per condition the study ran: its config's, else the last one evaluated (None: unknown)."""
    configured = tables.config.get("iterations") if isinstance(tables.config, dict) else None
    if isinstance(configured, int) and not isinstance(configured, bool):
        return configured
    return int(trials["iteration"].max()) if len(trials) else None


def _distance_sections(
    run: ReportRun, trials: pd.DataFrame, participants: pd.DataFrame, reference: pd.DataFrame, iterations=None
) -> None:
    s = run.section("H3: final distance to the goal (Table I, Fig. 5)")
    summary = run.attempt(s, "distance summary", lambda: distance.distance_summary(trials))
    if summary is not None and len(summary):
        run.frames["distance_summary"] = summary  # the three conditions only, as "Paper vs this run" reads them
        rows = [[r.condition, number(r.mean), number(r.sd), number(r.n)] for r in summary.itertuples()]
        if len(reference):
            r = distance.distance_summary(reference).iloc[0]
            rows.append([UPPER_BOUND_ROW, number(r["mean"]), number(r["sd"]), number(r["n"])])
        s.table(("condition", "M (m)", "SD (m)", "n"), rows)
    run.record(
        s,
        "distance",
        run.attempt(
            s,
            "repeated-measures ANOVA of final distance",
            lambda: _why_no_variation(lambda: distance.distance_anova(trials), iterations),
        ),
    )
    per_iteration = distance.distance_per_iteration(trials)
    upper = distance.distance_per_iteration(reference) if len(reference) else None
    if len(per_iteration):
        caption = "Fig. 5: mean (line) and SD (band) of the final distance to the goal after each iteration."
        run.figure(s, "fig5_distance", caption + (REFERENCE_CAPTION if upper is not None else ""),
                   lambda path: figures.distance_figure(per_iteration, path, reference=upper, footer=run.footer))  # fmt: skip
    s = run.section("Ordering effects and covariates")
    run.record(
        s,
        "ordering",
        run.attempt(
            s,
            "ordering effects (condition position)",
            lambda: _why_no_variation(lambda: distance.ordering_effects(trials, participants), iterations),
        ),
    )


def _style_sections(run: ReportRun, tables: StudyTables, trials: pd.DataFrame):
    s = run.section("H1: MIND MELD's label improvement")
    if note := given_model_note(tables):  # once, above H1 and H2: what a given model leaves out
        run.skip(s, note)
    run.record(
        s,
        "h1",
        run.attempt(s, "H1 label improvement", lambda: labels.label_improvement(tables.ticks, tables.participants)),
    )
    s = run.section("Label quality on the LfD rollouts")
    quality = run.attempt(s, "rollout label quality", lambda: labels.rollout_label_quality(tables.rollout_ticks))
    if quality is not None:
        run.frames["rollout_labels"] = quality
        s.text("The teacher's labels a_t and MIND MELD's a_t + d_hat_t against the optimal o_t on the robot's own "
               "rollouts (DAgger, MIND MELD-DAgger), wheel degrees: MAE = mean |label - o|, bias = mean (label - o).")  # fmt: skip
        s.table(
            ("condition", "iteration", "labels", "teacher MAE", "teacher bias", "corrected MAE", "corrected bias"),
            [
                [r.condition, r.iteration, r.labels, *(_degrees(v) for v in r[3:])]
                for r in quality.itertuples(index=False)
            ],
        )
    s = run.section("H2: embeddings and DTW measures")
    style = run.attempt(s, "DTW style measures", lambda: labels.style_measures(tables.ticks))
    if style is None:
        run.skip(s, "H2 embedding ~ DTW measure: needs the DTW measures")
    else:
        run.record(
            s,
            "h2",
            run.attempt(
                s, "H2 embedding ~ DTW measure", lambda: embedding_style_correlations(tables.embeddings, style)
            ),
        )
        w = run.attempt(s, "embedding space", lambda: embedding_matrix(tables.embeddings))
        if w is not None:
            points = w.join(style.set_index("participant")[list(STYLE_MEASURES)], how="left")
            run.figure(s, "embedding_space", "Embedding space (cf. Fig. 2): w_0, w_1 of each participant; colour = delay, "
                       "size = over/under-correction.", lambda path: figures.embedding_figure(points, path, footer=run.footer))  # fmt: skip
    s = run.section("H4: DTW measures and MIND MELD's advantage over DAgger (Fig. 6)")
    if style is None:
        run.skip(s, "H4 DTW measure ~ advantage: needs the DTW measures")
    else:
        run.record(s, "h4", run.attempt(s, "H4 DTW measure ~ advantage", lambda: advantage_correlations(trials, style)))
        advantage = run.attempt(s, "MIND MELD's advantage", lambda: mindmeld_advantage(trials))
        if advantage is not None:
            points = style.set_index("participant").join(advantage, how="inner")
            if len(points):
                run.figure(s, "fig6_delay_advantage", "Fig. 6: delay (DTW) vs MIND MELD's advantage over DAgger "
                           "(mean final distance under DAgger minus under MIND MELD).",
                           lambda path: figures.advantage_figure(points, path, footer=run.footer))  # fmt: skip
    s = run.section("Synthetic teachers: measures against the true style")
    if style is not None:
        why = participant_kinds.why_no_true_style(tables)  # the refusal's reason when nobody has a true style
        run.record(s, "true_style", run.attempt(s, "measures ~ true style",
                                                lambda: true_style_correlations(tables.participants, style, tables.embeddings, why)))  # fmt: skip
    else:
        run.skip(s, "measures ~ true style: needs the DTW measures")


def _survey_sections(run: ReportRun, tables: StudyTables, present: list[str], item_set=None) -> dict:
    s = run.section("Questionnaires (trust, workload, likeability, intelligence, prior experience)")
    if tables.surveys.empty:
        why = (
            "none of its participants has answered a questionnaire yet"
            if participant_kinds.is_people_study(tables)
            else "a simulated study has none"
        )
        s.text(f"No survey data in this study ({why}): no questionnaire result is reported.")
        run.skipped.append(
            "questionnaires (Cronbach's alpha, prior experience correlations, Table I's workload, likeability, "
            "intelligence and trust rows): no survey data in this study"
        )
        return {}
    _, problems = questionnaires.scored_items(tables.surveys, item_set)
    for problem in problems[:20]:
        run.skip(s, problem)
    if len(problems) > 20:
        run.skip(s, f"... and {len(problems) - 20} more answers left out")
    run.record(
        s,
        "alpha",
        run.attempt(s, "Cronbach's alpha", lambda: questionnaires.scale_reliability(tables.surveys, item_set)),
    )
    s.text("Prior experience against the embeddings (H2) and against MIND MELD's advantage (covariate check):")
    run.record(s, "experience", run.attempt(s, "prior experience correlations", lambda: experience_correlations(
        questionnaires.scale_scores(tables.surveys, item_set), tables.embeddings, tables.trials)))  # fmt: skip
    subjective = questionnaires.subjective_comparisons(tables.surveys, present, item_set)
    for scale, result in subjective.items():
        if isinstance(result, Exception):
            run.skip(s, f"{scale} by condition: {' '.join(str(result).split())}")
        else:
            s.text(f"{scale} by condition:")
            run.record(s, f"subjective_{scale}", result)
    return subjective


def _conditions(trials: pd.DataFrame, reference: pd.DataFrame | None = None) -> dict:
    """summary.json's ``conditions``: the three conditions present, then oracle-DAgger (``"upper_bound": true``)
    when the study ran it."""
    out = {}
    shown = conditions_present(trials) + ([UPPER_BOUND] if reference is not None and len(reference) else [])
    for condition in shown:
        rows = reference if condition == UPPER_BOUND else trials[trials["condition"] == condition]
        per = rows.groupby("participant")["final_distance"].mean()
        out[condition] = {
            "participants": int(rows["participant"].nunique()),
            "evaluations": int(len(rows)),
            "goals_reached": int(rows["goal_reached"].sum()),
            "mean_distance": float(per.mean()),
            "sd_distance": float(per.std(ddof=1)) if len(per) > 1 else None,
        }
        if condition == UPPER_BOUND:
            out[condition]["upper_bound"] = True
    return out


def _degrees(value) -> str:
    return "-" if not np.isfinite(value) else f"{value:.1f}"


def _records(frame: pd.DataFrame | None) -> list[dict]:
    """A frame as JSON records (NaN as null)."""
    return [] if frame is None else json.loads(frame.to_json(orient="records"))


def write_report(tables: StudyTables, out_dir, *, command: str = "mindmeld-lfd report", item_set=None) -> dict:
    """Run every test on ``tables``, write the report folder, and return the JSON summary (``item_set``: the
    questionnaires' instruments, :func:`~mindmeld_lfd.analysis.questionnaires.load_item_file`; default the package's)."""
    if tables.kind == "reciprocal":
        from mindmeld_lfd.analysis.reciprocal_report import write_reciprocal_report

        return write_reciprocal_report(tables, out_dir, command=command, item_set=item_set)
    from mindmeld_lfd.analysis import calibration_report  # a calibration study has none of the sections below

    if calibration_report.is_calibration_study(tables):
        return calibration_report.write_calibration_report(tables, out_dir, command=command, item_set=item_set)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = ReportRun(out, command, participant_kinds.figure_footer(tables))
    trials = tables.trials
    reference = _upper_bound_trials(trials)  # shown beside the conditions, never passed to a test
    trials = trials[trials["condition"].isin(LFD_CONDITIONS)] if len(trials) else trials
    present = conditions_present(trials)
    software = software_record(tables.events)
    participant_kinds.warn(run, tables)  # first: above every section (people and bots pooled, or bots only)
    _study_section(run, tables, trials, software, reference)
    _goal_sections(run, trials, reference)
    _distance_sections(run, trials, tables.participants, reference, _iterations(tables, trials))
    _style_sections(run, tables, trials)
    subjective = _survey_sections(run, tables, present, item_set)
    s = run.section("Table I (differences between the agents)")
    s.text(
        "Mean difference of the participants' scores (SE of the paired differences), Holm-adjusted p of the paired t test."
    )
    distance_result = run.frames.get("distance", run.failures.get("repeated-measures ANOVA of final distance"))
    headers, rows = table_one(distance_result if len(trials) else None, subjective)
    s.table(headers, rows)
    s = run.section("Paper vs this run")
    s.text("The paper's figures (MIND MELD Sec. VI, 42 test and 76 calibration participants, AirSim) beside this run's. "
           "Distances are in this simulator's metres, so only their direction and ordering compare.")  # fmt: skip
    comparison = paper_rows(run.frames)
    s.table(("result", "paper", "this run"), comparison)
    if run.skipped:
        s = run.section("What could not run")
        for message in run.skipped:
            s.text(f"- {message}")
    title = f"MIND MELD study report: {tables.name}"
    (out / "report.md").write_text(to_markdown(title, run.sections, run.footer), encoding="utf-8")
    (out / "report.html").write_text(to_html(title, run.sections, run.footer), encoding="utf-8")
    summary = {
        "mindmeld_study": {
            "study": tables.name,
            "seed": tables.seed,
            "data": run.footer,  # whose data: the line under the title and under every figure
            "people_and_bots": participant_kinds.counts(tables),
            "not_complete": not_complete(tables.participants),
            **software,
            "tests": run.tests,
            "conditions": _conditions(trials, reference),
            "demographics": questionnaires.demographics(tables.surveys),
            "rollout_labels": _records(run.frames.get("rollout_labels")),
            "goal_probability": [
                {key: entry[key] for key in ("k", "condition", "iteration", "probability", "observed_to")}
                for entry in goal_probabilities(run.frames.get("curves"))
            ],
            "paper_comparison": [
                {"result": result, "paper": paper, "this_run": ours} for result, paper, ours in comparison
            ],
            "could_not_run": run.skipped,
        }
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return summary
