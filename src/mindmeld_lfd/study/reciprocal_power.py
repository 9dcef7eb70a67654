"""The power of the Reciprocal study's design: how often the simulated study finds what the paper found.

One simulated study (:func:`~mindmeld_lfd.study.reciprocal_study.simulate_reciprocal_study`) is one draw of
people, assignment and noise; whether its Tukey contrast comes out below .05 is partly luck at nine
people per condition. A *replication* here is the whole study again with the seed ``seed + r`` (new
people, new assignment, new noise; the same model, coach, tasks and teacher model). Over ``R``
replications, per study size and contrast:

* ``as_paper``: the share of replications whose test came out as the paper's did (:data:`PAPER_FINDINGS`):
  significant at ``alpha`` in the paper's direction -- the design's *power* for that finding -- or, for the
  None condition's round 1 vs 4 test, where the paper found no change, not significant;
* its Wilson 95 % interval (:func:`wilson_interval`), the median p and the mean effect.

The tests are the paper's Sec. V-a objective family on ``|epsilon|`` (the store-free versions of
:mod:`mindmeld_lfd.analysis.reciprocal`): the one-way ANOVA of ``delta_epsilon = |eps_1| - |eps_last|``,
its three Tukey contrasts, per condition the repeated-measures ANOVA of ``|eps|`` round 1 vs the
last, and, when the config measures the DTW style (``measure_style``; ``--dtw``, off by default because
the DTW measures are the costly part of a round), per condition Friedman's test of the DTW magnitude
round 1 vs the last (the paper's Appendix). The answer holds for the teacher model simulated (synthetic
learning teachers), not for people.

:func:`run_power` does it into a folder (what ``mindmeld-lfd simulate reciprocal-power`` runs):
``config.json`` (the people and teacher model; checked on a rerun), ``replications.csv`` (one row per
replication, dimension and test, rewritten whole after each replication, so a cut-off run resumes where it
stopped and more replications or sizes can be added later), ``power.csv`` and ``power.md`` (the table) and
``power.png`` (:func:`~mindmeld_lfd.reciprocal.figures.plot_power`): these three cover every replication of
every size ``replications.csv`` holds, this run's and earlier runs' alike.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.analysis.results import MIN_SUBJECTS  # not analysis.reciprocal (pingouin): the checks answer at once
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.provenance import software_versions, versions_line
from mindmeld_lfd.study.reciprocal_study import (
    COMPARED_INSTEAD,
    ReciprocalStudyConfig,
    coach_identity,
    input_identity,
    simulate_reciprocal_study,
)
from mindmeld_lfd.teachers.population import SEED_LIMIT

PAPER_FINDINGS = {
    "anova": ("significant", 0),
    "tukey cooperative vs none": ("significant", +1),
    "tukey adversarial vs none": ("significant", -1),
    "tukey adversarial vs cooperative": ("significant", -1),
    "rm-anova cooperative": ("significant", -1),
    "rm-anova adversarial": ("significant", +1),
    "rm-anova none": ("not significant", 0),
    "friedman cooperative": ("significant", -1),
    "friedman adversarial": ("significant", +1),
    "friedman none": ("not significant", 0),
}
"""Test -> what the paper found (Reciprocal Sec. V-a) and the sign its effect had (0: no direction).
Effects: a Tukey contrast's is the difference of mean ``delta_epsilon`` (first condition minus second); a
round 1 vs last test's is the mean change of ``|eps|`` (last minus first), so Cooperative's is negative."""
REPLICATION_COLUMNS = ("participants", "replication", "seed", "dimension", "test", "p", "effect")


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial share ``successes / trials`` (95 % by default)."""
    if trials <= 0:
        return (math.nan, math.nan)
    share = successes / trials
    centre = (share + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(share * (1 - share) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    low, high = max(0.0, centre - half), min(1.0, centre + half)
    return (0.0 if successes == 0 else low, 1.0 if successes == trials else high)  # exact at the ends


def check_alpha(alpha: float) -> None:
    """Refuse a significance level outside (0, 1)."""
    if not 0 < alpha < 1:
        raise ConfigError(f"--alpha must be between 0 and 1, got {alpha!r}")


def check_power_inputs(replications, participants, alpha: float = 0.05) -> list[int]:
    """Refuse a replication count, study sizes or significance level the power simulation cannot use (named as
    the command's options); returns the sizes as integers. Cheap: callers run it before loading a model or
    writing anything."""
    check_alpha(alpha)
    if isinstance(replications, bool) or not (isinstance(replications, int) and replications >= 1):
        raise ConfigError(f"--replications must be an integer >= 1, got {replications!r}")
    sizes = [int(n) for n in participants]
    twice = sorted({n for n in sizes if sizes.count(n) > 1})
    if twice:
        raise ConfigError(
            f"--participants: {', '.join(map(str, twice))} given more than once ({','.join(map(str, sizes))}); give "
            "each study size once, e.g. 27,54"
        )
    if not sizes or any(n < 3 * MIN_SUBJECTS for n in sizes):
        raise ConfigError(
            f"--participants: each study size must be >= {3 * MIN_SUBJECTS} ({MIN_SUBJECTS} per condition, what the "
            f"round 1 vs last test needs), got {sizes}"
        )
    return sizes


def check_replication_seeds(seed: int, replications: int) -> None:
    """Refuse a ``--seed`` whose last replication's seed (``seed + replications - 1``) is past ``2**32 - 1``: numpy
    draws from 32-bit words, so it would be a replication already run under a smaller seed."""
    last = int(seed) + int(replications) - 1
    if last >= SEED_LIMIT:
        raise ConfigError(
            f"--seed {seed} with --replications {replications}: replication r uses seed + r, and the last one "
            f"({last}) is past {SEED_LIMIT - 1} (2**32-1); give --seed <= {SEED_LIMIT - int(replications)}"
        )


def replication_tests(rounds: pd.DataFrame, dimensions: str) -> list[dict]:
    """The paper's objective tests on one simulated study's rounds frame: one row per dimension and test of
    :data:`PAPER_FINDINGS` with its ``p`` and ``effect`` (the Friedman tests only when the rounds carry the DTW
    measures)."""
    from mindmeld_lfd.analysis.reciprocal import MEASURE, delta_epsilon, delta_epsilon_anova, epsilon_first_vs_last

    rows = []
    for dimension in ("over_under", "delay") if dimensions == "both" else (dimensions,):
        means = delta_epsilon(rounds, dimension).groupby("condition")["delta_epsilon"].mean()
        anova = delta_epsilon_anova(rounds, dimension).set_index("groups")["p"]
        rows.append({"dimension": dimension, "test": "anova", "p": float(anova.iloc[0]), "effect": math.nan})
        for first, second in (("cooperative", "none"), ("adversarial", "none"), ("adversarial", "cooperative")):
            p = _tukey_p(anova, dimension, first, second)
            effect = float(means[first] - means[second])
            rows.append({"dimension": dimension, "test": f"tukey {first} vs {second}", "p": p, "effect": effect})
        repeated = epsilon_first_vs_last(rounds, dimension)
        anova_rows = repeated[repeated["test"] == "repeated-measures ANOVA"]
        for condition in ("cooperative", "adversarial", "none"):
            row = anova_rows[anova_rows["groups"].str.startswith(f"{condition}:")]
            rows.append(
                {
                    "dimension": dimension,
                    "test": f"rm-anova {condition}",
                    "p": float(row["p"].iloc[0]),
                    "effect": -float(means[condition]),
                }
            )
        if MEASURE[dimension] in rounds and not rounds[MEASURE[dimension]].isna().all():
            rows += _friedman_rows(rounds, dimension)
    return rows


def _friedman_rows(rounds: pd.DataFrame, dimension: str) -> list[dict]:
    """Friedman's test of the DTW magnitude round 1 vs the last per condition, effect = its mean change."""
    from mindmeld_lfd.analysis.reciprocal import MEASURE, dtw_friedman, first_and_last

    tests = dtw_friedman(rounds, dimension)
    pairs = first_and_last(rounds, MEASURE[dimension])
    change = (pairs["last"].abs() - pairs["first"].abs()).groupby(pairs["condition"]).mean()
    rows = []
    for condition in ("cooperative", "adversarial", "none"):
        row = tests[tests["groups"].str.startswith(f"{condition}:")]
        rows.append(
            {
                "dimension": dimension,
                "test": f"friedman {condition}",
                "p": float(row["p"].iloc[0]) if len(row) else math.nan,
                "effect": float(change.get(condition, math.nan)),
            }
        )
    return rows


def _tukey_p(anova: pd.Series, dimension: str, first: str, second: str) -> float:
    for a, b in ((first, second), (second, first)):
        key = f"delta eps_{dimension}: {a} vs {b}"
        if key in anova.index:
            return float(anova[key])
    raise ConfigError(f"no Tukey contrast {first} vs {second} in the study's tests")  # pragma: no cover


def simulate_power(
    model,
    coach,
    tasks,
    config: ReciprocalStudyConfig,
    replications: int,
    participants=(27,),
    jobs: int = 1,
    done: pd.DataFrame | None = None,
    on_replication=None,
    progress: bool = True,
) -> pd.DataFrame:
    """Run ``replications`` simulated studies per study size in ``participants``; one row per replication,
    dimension and test (:data:`REPLICATION_COLUMNS`).

    Replication ``r`` of every size uses seed ``config.seed + r``. ``done``: rows of replications already run
    (a resumed run skips those); ``on_replication(frame)`` is called with all rows so far after each one
    (:func:`run_power` writes its file there, so a cut-off run loses at most the replication in progress).
    """
    from tqdm.auto import tqdm

    sizes = check_power_inputs(replications, participants)
    check_replication_seeds(config.seed, replications)
    frame = pd.DataFrame(columns=list(REPLICATION_COLUMNS)) if done is None else done.copy()
    finished = set(zip(frame["participants"].astype(int), frame["replication"].astype(int), strict=True))
    todo = [(n, r) for n in sizes for r in range(replications) if (n, r) not in finished]
    with tqdm(
        total=len(sizes) * replications,
        initial=len(sizes) * replications - len(todo),
        desc="replications",
        unit="study",
        disable=not progress,
    ) as bar:
        for n, r in todo:
            run = replace(config, participants=n, seed=config.seed + r)
            rounds, _ = simulate_reciprocal_study(model, coach, tasks, run, jobs=jobs)
            rows = [
                {"participants": n, "replication": r, "seed": run.seed, **t}
                for t in replication_tests(rounds, config.dimensions)
            ]
            frame = pd.concat([frame, pd.DataFrame(rows, columns=list(REPLICATION_COLUMNS))], ignore_index=True)
            if on_replication is not None:
                on_replication(frame)
            bar.update()
    return frame.astype({"participants": int, "replication": int, "seed": int, "p": float, "effect": float})


def power_table(frame: pd.DataFrame, alpha: float = 0.05) -> pd.DataFrame:
    """Per study size, dimension and test: ``replications``, ``paper`` (what the paper found), ``as_paper`` (the
    share that found it too: significant in its direction -- the power --, or for a null finding not
    significant), its Wilson interval ``low`` / ``high``, the ``median_p`` and ``mean_effect``."""
    check_alpha(alpha)
    rows = []
    for (n, dimension, test), part in frame.groupby(["participants", "dimension", "test"], sort=False):
        finding, sign = PAPER_FINDINGS[test]
        significant = part["p"] < alpha
        if sign:
            significant &= np.sign(part["effect"]) == sign
        agrees = significant if finding == "significant" else ~significant
        hits, trials = int(agrees.sum()), len(part)
        low, high = wilson_interval(hits, trials)
        rows.append(
            {
                "participants": int(n),
                "dimension": dimension,
                "test": test,
                "paper": finding + ({1: ", +", -1: ", -"}.get(sign, "")),
                "replications": trials,
                "as_paper": hits / trials,
                "low": low,
                "high": high,
                "median_p": float(part["p"].median()),
                "mean_effect": float(part["effect"].mean()),
            }
        )
    return pd.DataFrame(rows)


def power_config(config: ReciprocalStudyConfig, model_dir="", tasks_dir="", inputs: dict | None = None) -> dict:
    """The power folder's ``config.json``: the people and teacher model, the model and tasks folders as given and
    what identifies them and the coach (``inputs``: ``reciprocal_study.input_identity``; a rerun with another model
    at the same path, or another coach, is refused by it), not the study sizes or the replication count, which a
    rerun may extend."""
    stored = {k: v for k, v in config.to_dict().items() if k != "participants"}
    return {
        "protocol": "reciprocal-power",
        **stored,
        "model": str(model_dir),
        "tasks": str(tasks_dir),
        **({} if inputs is None else {"inputs": inputs}),
    }


def run_power(
    directory,
    model,
    coach,
    tasks,
    config: ReciprocalStudyConfig,
    replications: int,
    participants=(27,),
    *,
    alpha: float = 0.05,
    jobs: int = 1,
    model_dir="",
    tasks_dir="",
    calibration=None,
    command: str = "",
    progress: bool = True,
) -> pd.DataFrame:
    """Run (or resume) the power simulation into ``directory`` (module docstring); returns :func:`power_table` of
    every size and replication the folder holds. ``calibration``: the data file the coach was fitted on
    (``--calibration``; None: the coach is ``model_dir``'s ``coach.json``), recorded by its content
    (``reciprocal_study.coach_identity``)."""
    from mindmeld_lfd.reciprocal.figures import plot_power
    from mindmeld_lfd.study.study_folder import write_or_check_config

    sizes = sorted(check_power_inputs(replications, participants, alpha))  # before anything is written
    if not isinstance(config, ReciprocalStudyConfig):
        raise ConfigError(f"the power simulation needs a ReciprocalStudyConfig, got {type(config).__name__}")
    check_replication_seeds(config.seed, replications)
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"--out {directory} is a file; give a folder (it is created if missing)")
    inputs = input_identity(model_dir, tasks, coach=coach_identity(model_dir, calibration))
    stored = power_config(config, model_dir, tasks_dir, inputs)
    directory.mkdir(parents=True, exist_ok=True)
    # a power folder begun before its inputs were recorded resumes as before
    write_or_check_config(directory, stored, "power simulation", added={"inputs": inputs}, instead=COMPARED_INSTEAD)
    path = directory / "replications.csv"
    done = None
    if path.is_file():
        done = pd.read_csv(path)
        if list(done.columns) != list(REPLICATION_COLUMNS):
            raise ConfigError(f"{path}: not a replications file (its columns are {list(done.columns)})")

    def save(frame):
        partial = path.with_name(path.name + ".partial")
        frame.to_csv(partial, index=False)
        partial.replace(path)

    frame = simulate_power(
        model, coach, tasks, config, replications, sizes, jobs=jobs, done=done, on_replication=save, progress=progress
    )
    # every size and replication the folder holds (replications.csv), not only this run's, smallest size first
    table = power_table(frame.sort_values("participants", kind="stable"), alpha)
    table.to_csv(directory / "power.csv", index=False)
    (directory / "power.md").write_text(power_markdown(table, alpha, command), encoding="utf-8")
    plot_power(table, directory / "power.png", alpha=alpha)
    return table


def _effect_text(effect: float) -> str:
    """A mean effect for the table: signed, or a dash for a test without one (the ANOVA's)."""
    return "\u2014" if not math.isfinite(effect) else f"{effect:+.3f}"


def sizes_held(table: pd.DataFrame) -> dict[int, int]:
    """Study size -> replications, for every size :func:`power_table`'s ``table`` covers (this run's or earlier)."""
    return {int(n): int(r) for n, r in table.groupby("participants")["replications"].max().items()}


def power_markdown(table: pd.DataFrame, alpha: float, command: str = "") -> str:
    """:func:`power_table` as a Markdown page (the command of the latest run on top, then the sizes it covers)."""
    lines = ["# Power of the Reciprocal study's design (simulated)", ""]
    if command:
        lines += [f"`{command}`", ""]
    lines += [
        "Every study size `replications.csv` holds, from this run and earlier ones: "
        + ", ".join(f"{n} people ({r} replication{'s' * (r != 1)})" for n, r in sizes_held(table).items())
        + ".",
        "",
    ]
    lines += [f"Software of this run: {versions_line(software_versions())} (every run's in `software.json`).", ""]
    lines += [
        "Each replication is the whole simulated study with new synthetic learning teachers (seed + r): "
        "these figures hold for that teacher model, not for people. *as paper*: the share of replications "
        f"whose test came out as the paper's (significant at {alpha} in its direction = the power; for a "
        "null finding, not significant), with its Wilson 95 % interval.",
        "",
        "| people | dimension | test | paper | replications | as paper | 95 % interval | median p | mean effect |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples(index=False):
        lines.append(
            f"| {r.participants} | {r.dimension} | {r.test} | {r.paper} | {r.replications} | {r.as_paper:.0%} | "
            f"{r.low:.0%}-{r.high:.0%} | {r.median_p:.3g} | {_effect_text(r.mean_effect)} |"
        )
    return "\n".join(lines) + "\n"
