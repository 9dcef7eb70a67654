"""The learning teacher: its style moves as the advice says (the wrong way when the advice is wrong)."""

import math
from dataclasses import fields

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.scene import Goal, Pose, Scene
from mindmeld_lfd.teachers.learning import Instruction, Learner, LearnerDistribution, LearningTeacher
from mindmeld_lfd.teachers.style_model import TeacherStyle
from mindmeld_lfd.teachers.synthetic import Truth, replay_labels

DT = 0.1
EXACT = Learner(compliance=1.0, log_gain_step=0.12, delay_step=0.08, step_noise=0.0)
OVER_LATE = TeacherStyle(gain=1.5, delay=0.3)


class _Rollout:
    def __init__(self, optimal):
        n = len(optimal)
        self.dt, self.time = DT, np.arange(n) * DT
        self.pose = np.zeros((n, 3))
        self.speed, self.wheel, self.command = np.full(n, 4.0), np.zeros(n), np.zeros(n)
        self.optimal_label = optimal


EMPTY = Scene("empty", 40.0, 40.0, Pose(5.0, 5.0, 0.0), Goal(35.0, 30.0))


def test_moves_as_told_by_strength():
    teacher = LearningTeacher(OVER_LATE, EXACT, seed=1)
    teacher.hear([Instruction("over_under", "less", 2), Instruction("delay", "earlier", 3)])
    assert teacher.style.log_gain == pytest.approx(math.log(1.5) - 0.12, abs=1e-12)
    assert teacher.style.delay == pytest.approx(0.3 - 0.16, abs=1e-12)
    teacher.hear([Instruction("over_under", "less", 1), Instruction("delay", "keep", 0)])
    assert teacher.style.log_gain == pytest.approx(math.log(1.5) - 0.18, abs=1e-12)
    assert teacher.style.delay == pytest.approx(0.14, abs=1e-12)
    assert teacher.round_ == 3 and len(teacher.styles_) == 3


def test_adversarial_advice_moves_it_the_wrong_way():
    # an over-corrector told to turn more (what the Adversarial robot says) over-corrects more
    teacher = LearningTeacher(OVER_LATE, Learner(compliance=1.0, step_noise=0.3), seed=3)
    for _ in range(3):
        teacher.hear([Instruction("over_under", "more", 3)])
    gains = [s.log_gain for s in teacher.styles_]
    assert all(b > a for a, b in zip(gains, gains[1:], strict=False))
    assert gains[-1] - gains[0] > 0.4  # three "a lot" steps of 0.24 +- 30 %
    helped = LearningTeacher(OVER_LATE, Learner(compliance=1.0, step_noise=0.3), seed=3)
    for _ in range(3):
        helped.hear([Instruction("over_under", "less", 3)])
    assert helped.style.log_gain < math.log(1.5) - 0.4


def test_drifts_slightly_without_advice_and_compliance_matters():
    drift = [LearningTeacher(OVER_LATE, Learner(), seed=s) for s in range(200)]
    for teacher in drift:
        teacher.hear([])
    change = np.array([t.style.log_gain - math.log(1.5) for t in drift])
    assert abs(change.mean()) < 0.01 and 0.015 < change.std() < 0.025  # drift sd 0.02
    never = LearningTeacher(OVER_LATE, Learner(compliance=0.0), seed=0)
    never.hear([Instruction("over_under", "less", 3)])
    assert never.style.log_gain == pytest.approx(math.log(1.5))
    half = [LearningTeacher(OVER_LATE, Learner(compliance=0.5, step_noise=0.0), seed=s) for s in range(400)]
    moved = np.mean([t.hear([Instruction("over_under", "less", 2)]).gain < 1.5 for t in half])
    assert 0.43 < moved < 0.57


def test_labels_through_the_interface_follow_the_new_style():
    o = 200 * np.sin(np.arange(80) * DT)
    teacher = LearningTeacher(TeacherStyle(gain=1.5), EXACT, seed=0, truth=Truth(recorded={"t": o}))
    before = replay_labels(teacher, EMPTY, "t", _Rollout(o))
    teacher.hear([Instruction("over_under", "less", 3), Instruction("delay", "keep", 0)])  # keep: no drift
    after = replay_labels(teacher, EMPTY, "t", _Rollout(o))
    np.testing.assert_allclose(before, 1.5 * o)
    np.testing.assert_allclose(after, 1.5 * math.exp(-0.24) * o)


def test_distribution_and_bad_input():
    learners = [LearnerDistribution().draw(np.random.default_rng(i)) for i in range(50)]
    assert all(0.6 <= x.compliance <= 1.0 for x in learners)
    assert 0.09 < np.median([x.log_gain_step for x in learners]) < 0.15
    with pytest.raises(ConfigError, match="must be one of"):
        Instruction("over_under", "earlier", 1)
    with pytest.raises(ConfigError, match="strength must be 0-3"):
        Instruction("delay", "later", 5)
    with pytest.raises(ConfigError, match="compliance must be in"):
        Learner(compliance=1.5)
    with pytest.raises(ConfigError, match="takes Instructions"):
        LearningTeacher(OVER_LATE).hear(["turn less"])


@pytest.mark.parametrize("field", [f.name for f in fields(LearnerDistribution)])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_learner_distribution_refuses_nan_and_infinity_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=f"LearnerDistribution.{field} must be a finite number, got {value!r}"):
        LearnerDistribution(**{field: value})


def test_learner_distribution_refuses_negative_steps_noise_and_drift_naming_the_field():
    for field in ("log_gain_step_median", "delay_step_median", "step_log_sd", "step_noise", "log_gain_drift"):
        with pytest.raises(ConfigError, match=f"LearnerDistribution.{field} must be >= 0, got -0.1"):
            LearnerDistribution(**{field: -0.1})
    with pytest.raises(ConfigError, match=r"0 <= compliance_low <= compliance_high <= 1, got \[0.9, 0.5\]"):
        LearnerDistribution(compliance_low=0.9, compliance_high=0.5)
    for field in ("log_gain_step_median", "delay_step_median", "step_log_sd"):  # exp(a huge log gain) overflowed
        with pytest.raises(ConfigError, match=f"LearnerDistribution.{field} must be <= 1, got 1e.300"):
            LearnerDistribution(**{field: 1e300})
    with pytest.raises(ConfigError, match="Learner.log_gain_step must be <= 10, got 1e.300"):
        Learner(log_gain_step=1e300)
    still = LearnerDistribution(log_gain_step_median=0.0, delay_step_median=0.0, step_log_sd=0.0, delay_drift=0.0)
    assert still.draw(np.random.default_rng(0)).log_gain_step == 0.0  # zero is a person who never moves


def test_the_widest_learner_distribution_draws_learners_capped_at_the_largest_step():
    """At median 1 and log-sd 1 about 1 % of draws passed a Learner's bound (10) and refused the study."""
    wide = LearnerDistribution(log_gain_step_median=1.0, delay_step_median=1.0, step_log_sd=1.0)
    learners = [wide.draw(np.random.default_rng(seed)) for seed in range(1000)]
    steps = np.array([[lr.log_gain_step, lr.delay_step] for lr in learners])
    assert steps.max() == 10.0 and (steps == 10.0).mean() > 0.005 and np.median(steps) == pytest.approx(1.0, rel=0.1)
    rng = np.random.default_rng(3)  # at the defaults the cap never acts: the draw is the log-normal's own
    rng.uniform()
    z = rng.standard_normal()
    assert LearnerDistribution().draw(np.random.default_rng(3)).log_gain_step == 0.12 * np.exp(0.3 * z)
