"""The Reciprocal MIND MELD study report: its tests, Fig. 2, Fig. 3 and Table II, from one study's tables.

:func:`write_reciprocal_report` writes ``report.md``, ``report.html``, ``summary.json``
(``{"reciprocal_study": {"delta_epsilon": {condition: mean}, "anova_p", "boundary_spearman", "tests": [...],
...}}``) and ``figures/*.png``; ``mindmeld-lfd report DIR`` calls it for a study of kind ``reciprocal``.
The dimensions reported are those the robot talked about (the study config's ``dimensions``) and over/under
(the paper's) always: in a study coached on delay alone it is the dimension nobody spoke about, reported beside
delay as a control and said to be so. The summary's headline ``delta_epsilon``, ``anova_p`` and
``boundary_spearman`` are those of ``dimension``, the dimension the robot spoke about (over/under when it spoke
about both); every dimension's are in the ``*_by_dimension`` fields.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from mindmeld_lfd.analysis import participant_kinds, participant_status
from mindmeld_lfd.analysis import reciprocal as stats
from mindmeld_lfd.analysis import reciprocal_subjective as subjective_stats
from mindmeld_lfd.analysis.given_model import given_meld_model
from mindmeld_lfd.analysis.render import number, to_html, to_markdown
from mindmeld_lfd.analysis.report_run import ReportRun, demographics_table
from mindmeld_lfd.analysis.software import software_record, software_text
from mindmeld_lfd.figures import pyplot, save_figure

COLOURS = {"cooperative": "tab:green", "adversarial": "tab:red", "none": "tab:gray"}
NAMES = {"cooperative": "Cooperative", "adversarial": "Adversarial", "none": "None"}
PAPER_DELTA_EPSILON = {"cooperative": (0.33, 0.2), "adversarial": (-0.30, 0.2), "none": (0.01, 0.2)}
"""Reciprocal Table II: mean (SD) of delta eps_over_under per condition, nine people each."""
PAPER_TABLE_TWO = (*(f"{m:.2f} ({s})" for m, s in PAPER_DELTA_EPSILON.values()), "p < .001")
PAPER_STANDARDIZED = tuple(
    f"{m / math.sqrt(sum(s**2 for _, s in PAPER_DELTA_EPSILON.values()) / 3):.2f}"
    for m, _ in PAPER_DELTA_EPSILON.values()
)
"""The paper's delta eps_over_under in pooled SDs (equal groups: the root of the mean variance): 1.65 / -1.50 / 0.05."""
PAPER_SUBJECTIVE = {
    "workload": ("37.5 (16.4)", "46.1 (19.5)", "53.5 (11.6)", "p = .13"),
    "likeability": ("6.69 (2.0)", "6.81 (1.5)", "6.86 (1.4)", "p = .98"),
    "intelligence": ("6.31 (1.6)", "5.57 (1.1)", "6.24 (1.4)", "p = .37"),
    "delta trust": ("0.56 (.4)", "-0.01 (0.4)", ".05 (0.2)", "p = .014"),
    "delta fluency": ("0.34 (0.4)", "-0.13 (0.3)", "-0.04 (0.4)", "p = .014"),
}
"""Reciprocal Table II's subjective rows (27 people): Cooperative, Adversarial, None, the ANOVA's p."""
DELTA_SIGN = (
    "delta eps = |eps_1| - |eps_last| (round 1 minus the last round): positive = the person's embedding ended closer "
    "to w* (the perfect demonstrator's), negative = farther from it."
)
"""How the report states Table II's sign; Fig. 2 plots the other difference (:func:`change_label`)."""


def change_label(column: str, toward: str = "w*") -> str:
    """Fig. 2 / Fig. 3's y axis: ``|column|`` at round i minus round 1, whose negative values mean closer to
    ``toward`` (the opposite sign of Table II's delta eps)."""
    return f"|{column}|(i) - |{column}|(1)\n(< 0: closer to {toward})"


def change_figure(changes: pd.DataFrame, path, ylabel: str, title: str, footer: str | None = None) -> Path:
    """Fig. 2 / Fig. 3: mean (SE bars) of a magnitude's change since round 1, per round and condition; ``footer``:
    the report's line on whose data it shows (``participant_kinds.figure_footer``)."""
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(6.5, 4.2))
    for condition, rows in changes.groupby("condition", sort=False):
        ax.errorbar(rows["round"], rows["mean"], yerr=rows["se"].fillna(0), marker="o", capsize=3,
                    color=COLOURS.get(condition), label=NAMES.get(condition, condition))  # fmt: skip
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks(sorted(changes["round"].unique()))
    ax.set_xlabel("round")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    figure.tight_layout()
    return save_figure(figure, path, footer=footer)


def spoken_dimensions(config: dict) -> tuple[str, ...]:
    """The dimensions the robot spoke about (the study config's ``dimensions``), over/under first."""
    return {"both": ("over_under", "delay"), "delay": ("delay",)}.get(config.get("dimensions"), ("over_under",))


def _dimensions(config: dict) -> tuple[str, ...]:
    """The dimensions reported: those spoken about, and over/under (the paper's) in every study."""
    return ("over_under", "delay") if "delay" in spoken_dimensions(config) else ("over_under",)


def _spoken_text(spoken: tuple[str, ...], reported: tuple[str, ...]) -> str:
    """What the report says the robot spoke about, and what it reports that it did not."""
    text = f"the robot spoke about {' and '.join(spoken)}"
    unspoken = [d for d in reported if d not in spoken]
    if unspoken:
        text += (
            f" only ({' and '.join(unspoken)}, which it did not speak about, is tested beside it as a control: a "
            "dimension nobody coached should not change)"
        )
    return text


def model_record(config: dict) -> dict:
    """The MIND MELD model and coach the study ran on, from its stored config: ``path`` (the study app's
    ``meld_model``, the simulation's ``model``), ``identity`` (file -> SHA-256; None where not recorded),
    ``coach_file`` (None: not recorded) and ``calibration_participants`` (whom the coach's quartile edges come
    from)."""
    coach = config.get("coach") or {}
    return {
        "path": given_meld_model(config) or config.get("model"),
        "identity": config.get("model_identity"),
        "coach_file": config.get("coach_file"),
        "calibration_participants": coach.get("calibration_participants"),
    }


def model_text(config: dict) -> str | None:
    """The Study section's line on the model and coach (:func:`model_record`); None when the config names none."""
    record = model_record(config)
    if record["path"] is None:
        return None
    identity = record["identity"]
    hashes = (
        " (" + ", ".join(f"{name} SHA-256 {digest[:12]}" for name, digest in sorted(identity.items())) + ")"
        if identity
        else ""
    )
    coach = f"; coach {record['coach_file']}" if record["coach_file"] else ""
    people = record["calibration_participants"]
    owner = ", its" if coach else "; the coach's"
    edges = f"{owner} quartile edges from {people} calibration participants" if people is not None else ""
    return f"MIND MELD model: {record['path']}{hashes}{coach}{edges}."


def population_seeds(events) -> dict[str, int]:
    """participant -> the population seed of its bot (``mindmeld-lfd bot --seed``), from its ``synthetic`` event's
    payload (``{"population_seed": S}``; the store's :meth:`~mindmeld_lfd.store.StudyStore.population_seeds`)."""
    from mindmeld_lfd.store.enrolment import SYNTHETIC_EVENT, first_seeds

    if events is None or not len(events):
        return {}
    rows = events[events["kind"] == SYNTHETIC_EVENT]
    return first_seeds(
        (r.participant, json.loads(r.payload) if isinstance(r.payload, str) else r.payload)
        for r in rows.itertuples(index=False)
    )


def bot_seed_text(tables) -> str | None:
    """The bots' population seeds, said apart from the study's seed; None without a bot that recorded one."""
    seeds = population_seeds(tables.events)
    if not seeds:
        return None
    counts = pd.Series(list(seeds.values())).value_counts().sort_index()
    listed = " and ".join(f"{seed} ({n} bot{'' if n == 1 else 's'})" for seed, n in counts.items())
    return (
        f"Bots of population seed{'' if len(counts) == 1 else 's'} {listed} (`mindmeld-lfd bot --seed`); the "
        f"study's seed {tables.seed} (`serve --seed`) is not theirs."
    )


def _subjective_section(run, tables, item_set) -> dict | None:
    """Table II's subjective rows from people's answers (None, and the report says so, when there are none)."""
    from mindmeld_lfd.analysis.questionnaires import instruments, scored_items

    s = run.section("Table II (subjective rows)")
    if tables.surveys.empty:
        none = (
            "none of this study's participants has answered one yet"
            if participant_kinds.is_people_study(tables)
            else "a simulated study has none"
        )
        s.text(
            "Workload, likeability, intelligence, delta trust and delta fluency come only from people's "
            f"questionnaires; {none}, so this report gives no subjective result."
        )
        return None
    rounds = int(tables.config.get("rounds") or 4)
    _, problems = scored_items(tables.surveys, item_set)
    values, left_out = subjective_stats.subjective_values(tables.surveys, tables.participants, rounds, item_set)
    for problem in (problems + left_out)[:20]:
        run.skip(s, problem)  # a box and an entry of the "What could not run" list: one list
    if len(problems) + len(left_out) > 20:
        run.skip(s, f"... and {len(problems) + len(left_out) - 20} more left out")
    s.text(
        f"{tables.surveys['participant'].nunique()} participants answered questionnaires. Delta trust and delta "
        f"fluency: the score after round {rounds} minus after round 1 (Jian et al.'s trust, Hoffman's human-robot "
        "fluency); workload (raw NASA-TLX), likeability and intelligence (Godspeed) at the end. One-way ANOVA across "
        "the conditions, Tukey's HSD for each pair."
    )
    tests = {}
    study = sorted(set(stats.feedback_conditions(tables.participants).values()))  # every condition enrolled
    for metric in subjective_stats.METRICS:
        frame = run.attempt(
            s, f"ANOVA of {metric}", lambda m=metric: subjective_stats.subjective_test(values, m, study)
        )
        run.record(s, f"subjective_{metric.replace(' ', '_')}", frame)
        if frame is not None:
            tests[metric] = frame
    headers, rows = subjective_stats.subjective_table(values, study)
    s.table(headers, rows + [[f"{metric} (paper)", *PAPER_SUBJECTIVE[metric]] for metric in subjective_stats.METRICS])
    top = (item_set or instruments())["godspeed"]["response"]["max"]
    if top < 7:
        s.text(
            f"The paper's Godspeed means (up to 6.86) lie above this item file's top point ({top:g}): its likeability "
            "and intelligence rows are on another range, so only their ordering compares."
        )
    return subjective_stats.subjective_summary(values, tests)


def write_reciprocal_report(tables, out_dir, *, command: str = "mindmeld-lfd report", item_set=None) -> dict:
    """Every test of the reciprocal study on ``tables`` (:class:`~mindmeld_lfd.analysis.study.StudyTables`)."""
    from mindmeld_lfd.analysis.questionnaires import demographics

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = ReportRun(out, command, participant_kinds.figure_footer(tables))
    dims, spoken = _dimensions(tables.config), spoken_dimensions(tables.config)
    headline = spoken[0]  # over/under when the robot spoke about both, as the paper's Table II
    software = software_record(tables.events)
    participant_kinds.warn(run, tables)  # first: above every section (people and bots pooled, or bots only)
    s = run.section("Reciprocal study")
    rounds = run.attempt(
        s, "the rounds of the study", lambda: stats.rounds_frame(tables.participants, tables.events, tables.embeddings)
    )
    coach = tables.config.get("coach", {})
    spearman = coach.get("boundary_spearman", {})
    deltas = {}
    if rounds is None and (text := model_text(tables.config)):  # no round yet: still which model it runs on
        s.text(text)
    if rounds is not None:
        counts = rounds.groupby("condition")["participant"].nunique()
        s.text(
            f"Study {tables.name!r} (seed {tables.seed}): {rounds['participant'].nunique()} participants "
            f"({', '.join(f'{int(counts.get(c, 0))} {NAMES[c]}' for c in stats.CONDITIONS)}), "
            f"{rounds['round'].max()} rounds, {_spoken_text(spoken, dims)}. Boundary Spearman "
            f"(|eps| vs |DTW|, {coach.get('calibration_participants', '?')} calibration participants): "
            + ", ".join(f"{d} {number(v, 3) or 'undefined (a constant style)'}" for d, v in spearman.items())
            + "."
        )
        if text := model_text(tables.config):  # which model and coach the study ran on
            s.text(text)
        if text := bot_seed_text(tables):  # the bots' population seed is not the study's
            s.text(text)
        if text := participant_status.reciprocal_text(tables.participants, rounds):  # an interim report
            s.text(text)
        if text := participant_kinds.study_text(tables):  # a people study: how many people, how many bots
            s.text(text)
        if text := software_text(software["software"], software["software_changes"]):
            s.text(text)
        demographics_table(s, demographics(tables.surveys), not tables.surveys.empty)
        for dim in dims:
            deltas[dim] = run.attempt(s, f"delta epsilon ({dim})", lambda d=dim: stats.delta_epsilon(rounds, d))
        s = run.section("Epsilon round 1 vs the last round, per condition (repeated-measures ANOVA)")
        for dim in dims:
            frames = [run.attempt(s, f"RM ANOVA of |eps_{dim}| in {c}",
                                  lambda d=dim, c=c: stats.epsilon_first_vs_last(rounds, d, [c]))
                      for c in stats.present(rounds)]  # fmt: skip
            frames = [f for f in frames if f is not None]
            run.record(s, f"epsilon_first_last_{dim}", pd.concat(frames, ignore_index=True) if frames else None)
        s = run.section("Delta epsilon across conditions (one-way ANOVA, Tukey HSD)")
        s.text(DELTA_SIGN)
        for dim in dims:
            run.record(s, f"delta_epsilon_{dim}",
                       run.attempt(s, f"ANOVA of delta eps_{dim}", lambda d=dim: stats.delta_epsilon_anova(rounds, d)))  # fmt: skip
        s = run.section("Fig. 2: |epsilon_i| - |epsilon_1| per round")
        for dim in dims:
            changes = stats.change_per_round(rounds, f"epsilon_{dim}")
            run.figure(s, f"fig2_epsilon_change_{dim}",
                       f"Fig. 2: mean (SE) of |eps_{dim}| at round i minus round 1, per condition: negative = closer "
                       "to w*, the opposite sign of Table II's delta eps (round 1 minus the last round).",
                       lambda path, c=changes, d=dim: change_figure(c, path, change_label(f"eps_{d}"), "Fig. 2", run.footer))  # fmt: skip
        s = run.section("Fig. 3 and Friedman: DTW over/under-correction per round")
        for dim in dims:
            column = stats.MEASURE[dim]
            if rounds[column].notna().any():
                changes = stats.change_per_round(rounds, column)
                run.figure(s, f"fig3_dtw_change_{dim}",
                           f"Fig. 3: mean (SE) of |{column}| at round i minus round 1 (DTW against the optimal labels): "
                           "negative = closer to the optimal labels.",
                           lambda path, c=changes, k=column: change_figure(c, path, change_label(k, "optimal"), "Fig. 3", run.footer))  # fmt: skip
            run.record(s, f"dtw_friedman_{dim}",
                       run.attempt(s, f"Friedman of |{column}|", lambda d=dim: stats.dtw_friedman(rounds, d)))  # fmt: skip
        s = run.section("Synthetic people: does epsilon follow the true change?")
        if rounds["true_log_gain"].notna().any():
            for dim in dims:
                run.record(s, f"tracking_{dim}",
                           run.attempt(s, f"tracking ({dim})", lambda d=dim: stats.tracking_spearman(rounds, d)))  # fmt: skip
        else:
            s.text(f"No true styles stored ({participant_kinds.why_no_true_style(tables)}): nothing to compare.")
        s = run.section("Table II (objective rows)")
        headers, rows = stats.table_two(rounds, dims)
        paper = [
            ["delta eps_over_under (paper)", *PAPER_TABLE_TWO],
            ["delta eps / pooled SD (paper)", *PAPER_STANDARDIZED, "-"],
        ]
        s.table(headers, rows + paper)
        s.text(DELTA_SIGN)
        s.text(
            "epsilon is a distance in this model's embedding space, so its raw values do not compare with the paper's; "
            "the rows in pooled SDs (the root of the ANOVA's error mean square, the spread Tukey's HSD compares against) do; "
            "`-` there for a condition with fewer than 2 values, whose mean has no spread of its own."
        )
    subjective = _subjective_section(run, tables, item_set)
    if run.skipped:
        s = run.section("What could not run")
        for message in run.skipped:
            s.text(f"- {message}")
    title = f"Reciprocal MIND MELD study report: {tables.name}"
    (out / "report.md").write_text(to_markdown(title, run.sections, run.footer), encoding="utf-8")
    (out / "report.html").write_text(to_html(title, run.sections, run.footer), encoding="utf-8")
    by_dim = {
        d: {c: float(f.loc[f["condition"] == c, "delta_epsilon"].mean()) for c in stats.present(f)}
        for d, f in deltas.items()
        if f is not None
    }
    standardized = {  # JSON has no NaN: a condition without a spread is null
        d: {c: None if math.isnan(v) else v for c, v in stats.standardized_means(f).items()}
        for d, f in deltas.items()
        if f is not None
    }
    anova = {
        d: float(frame["p"].iloc[0])
        for d in dims
        if (frame := run.frames.get(f"delta_epsilon_{d}")) is not None and len(frame)
    }
    summary = {
        "reciprocal_study": {
            "study": tables.name,
            "seed": tables.seed,
            "data": run.footer,  # whose data: the line under the title and under every figure
            "people_and_bots": participant_kinds.counts(tables),
            "not_complete": participant_status.not_complete(tables.participants),
            **software,
            "model": model_record(tables.config),
            "dimensions": list(dims),
            "spoken_about": list(spoken),
            "dimension": headline,
            "delta_epsilon": by_dim.get(headline, {}),
            "anova_p": anova.get(headline),
            "boundary_spearman": spearman.get(headline),
            "delta_epsilon_by_dimension": by_dim,
            "delta_epsilon_standardized_by_dimension": standardized,
            "anova_p_by_dimension": anova,
            "boundary_spearman_by_dimension": spearman,
            "subjective": subjective,
            "demographics": demographics(tables.surveys),
            "tests": run.tests,
            "could_not_run": run.skipped,
        }
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return summary
