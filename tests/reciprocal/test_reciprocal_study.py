"""Rounds with feedback and the simulated three-condition study on the tiny fixture."""

from dataclasses import dataclass

import numpy as np
import pytest
from reciprocal_fixtures import DT, smooth_truth

from mindmeld_lfd.analysis.reciprocal import delta_epsilon, delta_epsilon_anova, tracking_spearman
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.scene import Goal, Pose, Scene
from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig, assign_conditions, simulate_reciprocal_study
from mindmeld_lfd.teachers.learning import LearnerDistribution
from mindmeld_lfd.teachers.style_model import PopulationDistribution

SCENE = Scene("empty", 40.0, 40.0, Pose(5.0, 5.0, 0.0), Goal(35.0, 30.0))
# pure gain-and-delay people on the fixture's unit-amplitude labels (no degrees-sized noise)
CLEAN = PopulationDistribution(
    log_gain_sd=0.35,
    delay_mean=0.0,
    delay_sd=0.1,
    delay_low=-0.25,
    delay_high=0.25,
    motor_lag_median=0.0,
    dead_band_median=0.0,
    additive_noise_median=0.0,
    multiplicative_noise_median=0.0,
    lapse_rate_median=0.0,
    gain_inconsistency_low=0.0,
    gain_inconsistency_high=0.0,
    delay_inconsistency_low=0.0,
    delay_inconsistency_high=0.0,
)


@dataclass
class _Rollout:
    optimal_label: np.ndarray
    dt: float = DT

    def __post_init__(self):
        n = len(self.optimal_label)
        self.step, self.time = np.arange(n), np.arange(n) * DT
        self.pose = np.zeros((n, 3))
        self.speed, self.wheel, self.command = np.full(n, 4.0), np.zeros(n), np.zeros(n)
        self.length, self.duration, self.final_pose = n, n * DT, self.pose[-1]


@dataclass
class _Task:
    name: str
    scene: Scene
    rollout: _Rollout
    outcome: str = "timeout"


TASKS = [_Task(f"task_{k:02d}", SCENE, _Rollout(smooth_truth(k, 40)[5:45])) for k in range(6)]


def test_assignment_is_balanced_and_seeded():
    conditions = assign_conditions(27, seed=3)
    assert sorted(conditions) == sorted(["cooperative"] * 9 + ["adversarial"] * 9 + ["none"] * 9)
    assert conditions == assign_conditions(27, seed=3) and conditions != assign_conditions(27, seed=4)
    assert len(assign_conditions(28, seed=0)) == 28
    with pytest.raises(ConfigError, match="rounds must be >= 2"):
        ReciprocalStudyConfig(rounds=1)


@pytest.mark.slow
def test_feedback_moves_epsilon_the_way_each_condition_says(styled_model, styled_coach):
    config = ReciprocalStudyConfig(
        participants=12,
        rounds=4,
        seed=1,
        population=CLEAN,
        learners=LearnerDistribution(compliance_low=0.9, delay_drift=0.0),
        measure_style=True,
    )
    rounds, labels = simulate_reciprocal_study(styled_model, styled_coach, TASKS, config)
    assert len(rounds) == 48 and labels["round"].nunique() == 4
    assert rounds.loc[rounds["round"] == 4, "message"].isna().all()  # no feedback after the last round
    assert rounds.loc[rounds["condition"] == "none", "message"].isna().all()
    summary = delta_epsilon(rounds).groupby("condition")["delta_epsilon"].mean()
    assert summary["cooperative"] > 0.1
    assert summary["adversarial"] < -0.1
    assert abs(summary["none"]) < 0.5 * min(summary["cooperative"], -summary["adversarial"])
    assert delta_epsilon_anova(rounds)["p"].iloc[0] < 0.05
    assert tracking_spearman(rounds)["statistic"].iloc[0] > 0.7
