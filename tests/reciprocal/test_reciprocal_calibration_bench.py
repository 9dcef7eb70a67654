"""The unit-free comparison of simulated Reciprocal studies with the paper's people (bench/reciprocal_calibration.py)."""

import importlib.util
import math
from pathlib import Path

import pandas as pd
import pytest

_spec = importlib.util.spec_from_file_location(
    "reciprocal_calibration", Path(__file__).resolve().parents[2] / "bench" / "reciprocal_calibration.py"
)
_bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_bench)  # bench/ is no installed package: loaded by path, as tests/test_bench_record.py does
PAPER, parse_setting, rms_difference = _bench.PAPER, _bench.parse_setting, _bench.rms_difference
study_summary, unit_free = _bench.study_summary, _bench.unit_free


def test_the_paper_s_figures_in_round_one_sds():
    figures = unit_free(PAPER)
    sd1 = math.sqrt((0.20**2 + 0.20**2 + 0.25**2) / 3)  # the pooled round-1 SD of Sec. V-a
    assert figures["cooperative delta mean / sd1"] == pytest.approx(0.33 / sd1)
    assert figures["cooperative first mean / sd1"] == pytest.approx(0.47 / sd1)
    assert figures["adversarial last / first"] == pytest.approx(0.67 / 0.37)
    assert figures["none delta sd / sd1"] == pytest.approx(0.2 / sd1)
    assert rms_difference(figures, figures) == 0.0


def test_a_study_s_rounds_become_the_paper_s_shape_and_scored_rows_only_count():
    # two people per condition, rounds 1-3; |eps| first / last known (signs must not matter)
    people = {
        "c1": ("cooperative", -0.8, 0.2), "c2": ("cooperative", 0.6, 0.2),
        "a1": ("adversarial", 0.2, -0.9), "a2": ("adversarial", 0.4, 0.9),
        "n1": ("none", 0.5, 0.5), "n2": ("none", -0.3, 0.1),
    }  # fmt: skip
    rows = []
    for name, (condition, first, last) in people.items():
        for round_, eps in ((1, first), (2, (first + last) / 2), (3, last)):
            rows.append({"participant": name, "condition": condition, "round": round_, "epsilon_over_under": eps})
    summary = study_summary(pd.DataFrame(rows))
    assert summary["cooperative"]["first"] == pytest.approx((0.7, pd.Series([0.8, 0.6]).std()))
    assert summary["adversarial"]["delta"][0] == pytest.approx(((0.2 - 0.9) + (0.4 - 0.9)) / 2)
    assert summary["none"]["last"] == pytest.approx((0.3, pd.Series([0.5, 0.1]).std()))
    figures, paper = unit_free(summary), unit_free(PAPER)
    unscored = {k: v + 10 for k, v in figures.items() if "first mean" in k or "last sd" in k}
    assert rms_difference({**figures, **unscored}, paper) == pytest.approx(rms_difference(figures, paper))


def test_a_setting_names_the_learners_and_where_the_study_s_people_start():
    from mindmeld_lfd.teachers.learning import LearnerDistribution
    from mindmeld_lfd.teachers.style_model import PopulationDistribution

    name, learners, population = parse_setting("far=0.18,0.6,1.0,0.08,0.55")
    assert name == "far" and population == PopulationDistribution(log_gain_mean=0.55)
    assert learners == LearnerDistribution(log_gain_step_median=0.18, log_gain_drift=0.08)
    assert parse_setting("d=0.12,0.6,1.0")[1:] == (LearnerDistribution(), PopulationDistribution())
