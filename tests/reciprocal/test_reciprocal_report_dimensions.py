"""A study coached on one dimension is reported as about that dimension: report.md's sentence, the summary's
headline numbers (``report --json``) and the line `simulate reciprocal-study` prints."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from test_reciprocal_study import TASKS

from mindmeld_lfd.analysis import reciprocal_report
from mindmeld_lfd.analysis.reciprocal import delta_epsilon, rounds_frame
from mindmeld_lfd.analysis.study import StudyTables
from mindmeld_lfd.cli import main
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.reciprocal_runner import STORE_FILE, STUDY

# person: (condition, eps_over_under round 1 and 2, eps_delay round 1 and 2); two people per condition, each twice
# (r1 and r1b: the same values), so that every condition has the MIN_SUBJECTS (4) the ANOVA of delta eps needs
PAIRS = {
    "r1": ("cooperative", (0.50, 0.45), (0.90, 0.20)),
    "r2": ("cooperative", (-0.30, -0.32), (-0.70, -0.10)),
    "r3": ("adversarial", (0.20, 0.22), (0.30, 0.80)),
    "r4": ("adversarial", (-0.40, -0.35), (-0.20, -0.90)),
    "r5": ("no_feedback", (0.10, 0.12), (0.40, 0.35)),
    "r6": ("no_feedback", (-0.60, -0.58), (0.50, 0.60)),
}
PEOPLE = {**PAIRS, **{f"{p}b": values for p, values in PAIRS.items()}}
# delta eps = |eps_1| - |eps_2| per condition, the mean of its two people (each counted twice)
DELAY = {"cooperative": (0.70 + 0.60) / 2, "adversarial": (-0.50 - 0.70) / 2, "none": (0.05 - 0.10) / 2}
OVER_UNDER = {"cooperative": (0.05 - 0.02) / 2, "adversarial": (-0.02 + 0.05) / 2, "none": (-0.02 + 0.02) / 2}


def _tables(dimensions: str) -> StudyTables:
    events = [
        (p, "reciprocal_round", json.dumps({"round": k + 1, "epsilon_over_under": ou[k], "epsilon_delay": de[k],
                                            "dtw_over_under": ou[k] / 2, "dtw_delay": de[k] / 2, "true_log_gain": None}))
        for p, (_, ou, de) in PEOPLE.items()
        for k in (0, 1)
    ]  # fmt: skip
    empty = pd.DataFrame(columns=["participant"])
    return StudyTables(
        name="reciprocal-study",
        kind="reciprocal",
        seed=0,
        config={
            "dimensions": dimensions,
            "rounds": 2,
            "coach": {"boundary_spearman": {"over_under": 0.8, "delay": 0.6}, "calibration_participants": 8},
        },
        trials=empty,
        participants=pd.DataFrame({"participant": list(PEOPLE), "condition_order": [c for c, _, _ in PEOPLE.values()]}),
        embeddings=pd.DataFrame(columns=["participant", "source", "dimension", "vector"]),
        surveys=pd.DataFrame(columns=["participant", "instrument", "item", "response", "value"]),
        ticks=empty,
        events=pd.DataFrame(events, columns=["participant", "kind", "payload"]),
    )


@pytest.mark.parametrize(
    ("dimensions", "headline", "means", "spoken", "sentence"),
    [
        (
            "delay",
            "delay",
            DELAY,
            ["delay"],
            "the robot spoke about delay only (over_under, which it did not speak about, is tested beside it as a "
            "control: a dimension nobody coached should not change).",
        ),
        ("over_under", "over_under", OVER_UNDER, ["over_under"], "the robot spoke about over_under. "),
        ("both", "over_under", OVER_UNDER, ["over_under", "delay"], "the robot spoke about over_under and delay. "),
    ],
)
def test_the_headline_is_the_dimension_the_robot_spoke_about(tmp_path, dimensions, headline, means, spoken, sentence):
    summary = reciprocal_report.write_reciprocal_report(_tables(dimensions), tmp_path)["reciprocal_study"]
    assert summary["dimension"] == headline and summary["spoken_about"] == spoken
    assert summary["delta_epsilon"] == pytest.approx(means, abs=1e-12)
    assert summary["delta_epsilon"] == summary["delta_epsilon_by_dimension"][headline]
    assert summary["anova_p"] == summary["anova_p_by_dimension"][headline] and 0 < summary["anova_p"] < 1
    assert summary["boundary_spearman"] == {"over_under": 0.8, "delay": 0.6}[headline]
    markdown = (tmp_path / "report.md").read_text()
    assert sentence in markdown
    assert "spoke about over_under and delay" not in markdown or dimensions == "both"


def test_the_delay_study_s_line_names_delay(tmp_path, capsys, monkeypatch, styled_model, styled_coach):
    from mindmeld_lfd.cli import reciprocal

    monkeypatch.setattr(reciprocal, "_check_model_and_tasks", lambda args: list(TASKS[:2]))
    monkeypatch.setattr(reciprocal, "_model_and_coach", lambda args: (styled_model, styled_coach))
    out = tmp_path / "study"
    argv = ["simulate", "reciprocal-study", "--out", str(out), "--model", "m", "--tasks", "t", "--rounds", "2"]
    assert main([*argv, "--participants", "3", "--dimensions", "delay"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    with StudyStore.open(out / STORE_FILE) as store, store.snapshot():
        rounds = rounds_frame(store.participants(STUDY), store.events(STUDY), store.embeddings(STUDY))
    means = delta_epsilon(rounds, "delay").groupby("condition")["delta_epsilon"].mean()
    expected = ", ".join(f"{c} {v:+.3f}" for c, v in means.items())
    assert line.endswith(f"; delta epsilon delay: {expected}") and "over/under" not in line, line
