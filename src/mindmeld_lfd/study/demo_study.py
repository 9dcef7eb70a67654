"""The demo's small MIND MELD study: a few test participants, a few iterations, and its two figures.

The study protocol of :mod:`~mindmeld_lfd.study.mindmeld_study` (calibration group -> MIND MELD ->
test group x BC / DAgger / MIND MELD-DAgger, then oracle-DAgger), shrunk so ``make demo`` stays
short: a light policy training and a short MIND MELD training. Its figures are the analysis layer's
(:mod:`mindmeld_lfd.analysis.figures`): the probability of having reached the goal by each
iteration per condition (Fig. 4's Kaplan-Meier panels) and the final distance per iteration per
condition (Fig. 5). The table beside them is the fraction of participants whose evaluation at
iteration ``n`` reached the goal, per condition.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from mindmeld_lfd.study.study_config import StudyConfig

FIGURES = {"goal": "study_goal_probability.png", "distance": "study_distance.png"}


@dataclass(frozen=True)
class DemoStudy:
    """The demo's study: sizes and the (light) training per round."""

    calibration_participants: int = 8
    test_participants: int = 6
    iterations: int = 3
    policy_epochs: int = 3
    policy_min_updates: int = 60
    meld_epochs: int = 5
    time_limit: float | None = None
    workers: int = 2

    def study_config(self, seed: int) -> StudyConfig:
        return StudyConfig(
            calibration_participants=self.calibration_participants,
            test_participants=self.test_participants,
            iterations=self.iterations,
            seed=seed,
            policy_epochs=self.policy_epochs,
            policy_min_updates=self.policy_min_updates,
            meld_epochs=self.meld_epochs,
            time_limit=self.time_limit,
        )


def goal_rate_per_iteration(trials: pd.DataFrame) -> pd.DataFrame:
    """``condition, iteration, goal_rate, n``: the fraction of participants whose evaluation reached the goal."""
    rows = trials[trials["kind"] == "evaluation"] if "kind" in trials else trials
    grouped = rows.groupby(["condition", "iteration"], sort=True)["goal_reached"]
    return pd.DataFrame({"goal_rate": grouped.mean().astype(float), "n": grouped.size()}).reset_index()


def run_demo_study(spec: DemoStudy, out: Path, seed: int, tasks, cache_dir=None) -> dict:
    """Run the small study into ``out/study`` and draw its two figures into ``out``; returns its summary."""
    from mindmeld_lfd.analysis import figures, survival
    from mindmeld_lfd.analysis.distance import distance_per_iteration
    from mindmeld_lfd.analysis.participant_kinds import simulated_footer
    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.study.costs import cost_summary
    from mindmeld_lfd.study.runner import run_study
    from mindmeld_lfd.study.summary import condition_summary

    config = spec.study_config(seed)
    folder = Path(out) / "study"
    run_study(folder, config, workers=spec.workers, progress=False, tasks=tasks, cache_dir=cache_dir)
    store = StudyStore.open(folder / "study.db")
    trials = store.trials(config.study, kind="evaluation")
    compared = trials[trials["condition"] != "oracle"]
    footer = simulated_footer(int(compared["participant"].nunique()))
    figures.goal_probability_figure(survival.goal_curves(compared), Path(out) / FIGURES["goal"], footer=footer)
    figures.distance_figure(distance_per_iteration(compared), Path(out) / FIGURES["distance"], footer=footer)
    rates = goal_rate_per_iteration(trials)
    return {
        "config": config.to_dict(),
        "summary": condition_summary(trials, store.participants(config.study))["conditions"],
        "goal_rate_per_iteration": rates.to_dict(orient="records"),
        "costs": cost_summary(store.events(config.study)),
        "figures": dict(FIGURES),
    }


def report_section(study: dict) -> list[str]:
    """The demo report's lines for the study."""
    config = study["config"]
    rates = pd.DataFrame(study["goal_rate_per_iteration"])
    table = rates.pivot(index="iteration", columns="condition", values="goal_rate")
    header = "| iteration | " + " | ".join(table.columns) + " |"
    lines = [
        "## A small simulated MIND MELD study",
        f"{config['calibration_participants']} calibration and {config['test_participants']} test participants "
        f"(synthetic), `{config['scene']}`, {config['iterations']} iterations per condition, a light policy "
        f"training ({config['policy_epochs']} epochs, >= {config['policy_min_updates']} Adam steps per round) and "
        f"{config['meld_epochs']} MIND MELD epochs -- far smaller than the paper's study "
        "(`mindmeld-lfd simulate mindmeld-study`, docs/study.md); the numbers are not the paper's comparison.",
        "",
        "Fraction of participants whose policy reached the goal, per iteration:",
        "",
        header,
        "|" + "---|" * (len(table.columns) + 1),
        *(f"| {i} | " + " | ".join(f"{v:.2f}" for v in row) + " |" for i, row in table.iterrows()),
        "",
        f"![P(goal) per iteration]({study['figures']['goal']})",
        "",
        f"![final distance per iteration]({study['figures']['distance']})",
        "",
    ]
    return lines
