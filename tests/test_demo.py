"""The demo pipeline end to end on a tiny configuration: every artifact is written and the numbers hang together."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.demo import DemoConfig, run_demo
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.demo_study import DemoStudy, goal_rate_per_iteration

TINY_STUDY = DemoStudy(
    calibration_participants=4,
    test_participants=2,
    iterations=2,
    policy_epochs=1,
    policy_min_updates=10,
    meld_epochs=2,
    time_limit=3.0,
    workers=1,
)


@pytest.mark.slow
def test_tiny_demo_writes_report_figures_and_consistent_numbers(tmp_path):
    config = DemoConfig(seed=3, calibration_participants=5, test_participants=2, max_epochs=12, study=TINY_STUDY)
    summary = run_demo(config, tmp_path / "demo", cache_dir=tmp_path / "cache")
    out = tmp_path / "demo"
    for name in (
        "scene.png",
        "camera.png",
        "trajectory.png",
        "tasks.png",
        "teachers.png",
        "embedding_space.png",
        "report.md",
        "summary.json",
        "config.json",
        "calibration.parquet",
        "test.parquet",
        "styles.parquet",
        "model/config.json",
        "study_goal_probability.png",
        "study_distance.png",
        "study/study.db",
    ):
        assert (out / name).stat().st_size > 0, name
    stored = json.loads((out / "config.json").read_text())
    assert stored["seed"] == 3 and stored["software"]["numpy"] == np.__version__
    assert summary["scripted_drive"]["outcome"] == "goal"
    assert summary["tasks"]["calibration"] == 16 and len(summary["tasks"]["practice"]) == 4
    assert sum(summary["tasks"]["outcomes"].values()) == 16
    # Calibration and test teachers are different people with disjoint names.
    calibration = pd.read_parquet(out / "calibration.parquet")
    test = pd.read_parquet(out / "test.parquet")
    assert calibration["participant"].nunique() == 5 and test["participant"].nunique() == 2
    assert not set(calibration["participant"]) & set(test["participant"])
    # The report's held-out rows are the test teachers, and MIND MELD improves both groups' labels well
    # beyond no correction (0): measured 0.36 in-sample and 0.12 held-out with 5 + 2 teachers, 12 epochs.
    held_out = pd.read_csv(out / "improvement.csv")
    assert set(test["participant"]) <= set(held_out["participant"])
    assert 0.25 < summary["meld"]["in_sample_improvement_mae"] < 1.0
    assert 0.05 < summary["meld"]["held_out_improvement_mae"] < 1.0
    report = (out / "report.md").read_text()
    assert "simulated" in report and "![embedding space](embedding_space.png)" in report
    assert all(f"| {p} |" in report for p in test["participant"].unique())
    # the small study: 2 test participants x 4 conditions x 2 iterations, its rates are the store's evaluations
    from mindmeld_lfd.store import StudyStore

    study = summary["study"]
    trials = StudyStore.open(out / "study" / "study.db").trials("mindmeld-study", kind="evaluation")
    assert len(trials) == 16
    rates = pd.DataFrame(study["goal_rate_per_iteration"])
    assert len(rates) == 8 and (rates["n"] == 2).all()
    expected = trials.groupby(["condition", "iteration"])["goal_reached"].mean().to_numpy(float)
    assert rates.sort_values(["condition", "iteration"])["goal_rate"].to_numpy() == pytest.approx(expected)
    assert {c: v["participants"] for c, v in study["summary"].items()} == dict.fromkeys(
        ("bc", "dagger", "mindmeld", "oracle"), 2
    )
    assert study["costs"]["groups"]["test"]["participants"] == 2
    assert "## A small simulated MIND MELD study" in report and "![P(goal) per iteration]" in report
    assert summary["timings_s"]["study"] > 0


def test_demo_config_rejects_too_few_people():
    with pytest.raises(ConfigError, match="calibration_participants"):
        DemoConfig(calibration_participants=2)


def test_goal_rate_per_iteration_is_the_fraction_of_people_reaching_the_goal():
    trials = pd.DataFrame(
        {
            "kind": ["evaluation"] * 5 + ["rollout"],
            "participant": ["a", "b", "c", "a", "b", "a"],
            "condition": ["bc", "bc", "bc", "bc", "bc", "bc"],
            "iteration": [1, 1, 1, 2, 2, 1],
            "goal_reached": [True, False, True, False, False, True],
        }
    )
    rates = goal_rate_per_iteration(trials)
    assert rates["goal_rate"].tolist() == pytest.approx([2 / 3, 0.0]) and rates["n"].tolist() == [3, 2]
