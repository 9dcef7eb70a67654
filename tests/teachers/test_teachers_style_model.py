"""Each stage of the synthetic teacher's style model on its own, then the teacher interface around it."""

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.scene import Goal, Pose, Scene
from mindmeld_lfd.style.measures import measure_task
from mindmeld_lfd.style.participants import aggregate_tasks
from mindmeld_lfd.teachers import (
    Episode,
    Observation,
    PopulationDistribution,
    SyntheticTeacher,
    TeacherStyle,
    Truth,
    drive,
    label_rollout,
    predict_pose,
    replay_labels,
)
from mindmeld_lfd.teachers.synthetic import episode_generator

DT = 0.1


def turns(seed=0, steps=200):
    rng = np.random.default_rng(seed)
    target, k = np.zeros(steps), 0
    while k < steps:
        length = int(rng.integers(10, 40))
        target[k : k + length] = 0.0 if rng.random() < 0.3 else rng.uniform(-400, 400)
        k += length
    kernel = np.exp(-0.5 * (np.arange(-8, 9) / 3.0) ** 2)
    return np.convolve(np.pad(target, 8, mode="edge"), kernel / kernel.sum(), "valid")


def rng():
    return np.random.default_rng(0)


def test_pure_gain_teacher_scales_and_saturates():
    o = turns()
    a = label_rollout(TeacherStyle(gain=1.5), o, DT, rng())
    assert np.allclose(a, np.clip(1.5 * o, -540, 540))
    big = label_rollout(TeacherStyle(gain=4.0), o, DT, rng())
    assert np.max(np.abs(big)) == 540.0


@pytest.mark.parametrize("delay, shift", [(0.3, 3), (-0.3, -3)])
def test_pure_time_shift_reads_the_series_late_or_ahead(delay, shift):
    o = turns()
    a = label_rollout(TeacherStyle(delay=delay), o, DT, rng())
    index = np.clip(np.arange(len(o)) - shift, 0, len(o) - 1)
    assert np.allclose(a, o[index])
    measured = aggregate_tasks("p", [measure_task(a, o, DT)]).delay
    assert measured == pytest.approx(delay, abs=DT)
    assert np.sign(measured) == np.sign(delay)


def test_motor_lag_is_a_first_order_response():
    o = np.r_[np.zeros(10), np.full(60, 300.0)]
    a = label_rollout(TeacherStyle(motor_lag=0.5), o, DT, rng())
    # After one time constant (5 steps past the jump) the wheel has covered 1 - 1/e of the step.
    assert a[10 + 5] == pytest.approx(300 * (1 - np.exp(-6 * DT / 0.5)), rel=1e-9)
    assert a[9] == 0.0 and np.all(np.diff(a[10:]) > 0)


def test_dead_band_leaves_small_changes_uncorrected():
    o = np.r_[np.zeros(5), np.linspace(0, 200, 50), np.full(20, 200.0), 200 + 8 * np.sin(2 * np.pi * np.arange(40) / 8)]
    a = label_rollout(TeacherStyle(dead_band=20.0), o, DT, rng())
    assert np.max(np.abs(a - o)) <= 20.0 + 1e-9
    assert np.allclose((o - a)[20:55], 20.0)  # on a ramp the hand stays one dead-band behind
    assert np.ptp(a[-32:]) == 0.0  # wiggles smaller than the dead-band: after the first, the wheel stays


def test_additive_noise_has_its_size_and_correlation_time():
    o = np.zeros(20000)
    a = label_rollout(TeacherStyle(additive_noise=20.0, noise_correlation=0.5), o, DT, rng())
    assert np.std(a) == pytest.approx(20.0, rel=0.15)
    lag = 5  # one correlation time
    assert np.corrcoef(a[:-lag], a[lag:])[0, 1] == pytest.approx(np.exp(-1), abs=0.08)


def test_multiplicative_noise_scales_with_the_label():
    o = np.full(20000, 300.0)
    a = label_rollout(TeacherStyle(multiplicative_noise=0.1, noise_correlation=0.3), o, DT, rng())
    assert np.std(a / o - 1) == pytest.approx(0.1, rel=0.15)
    assert np.mean(a / o) == pytest.approx(1.0, abs=0.02)


def test_lapses_hold_the_wheel_while_the_optimal_moves():
    o = 300 * np.sin(np.arange(3000) * DT)
    a = label_rollout(TeacherStyle(lapse_rate=0.5, lapse_duration=0.6), o, DT, rng())
    held = np.mean(np.diff(a) == 0)
    expected = 0.5 * 0.6 / (1 + 0.5 * 0.6)  # fraction of time in a lapse for a renewal process
    assert held == pytest.approx(expected, abs=0.08)
    assert np.all(np.diff(label_rollout(TeacherStyle(), o, DT, rng())) != 0)


def test_task_to_task_inconsistency_has_its_spread():
    style = TeacherStyle(gain=1.4, delay=0.2, gain_inconsistency=0.05, delay_inconsistency=0.03)
    generator = rng()
    tasks = [style.for_task(generator) for _ in range(4000)]
    assert np.std(np.log([t.gain for t in tasks])) == pytest.approx(0.05, rel=0.1)
    assert np.mean(np.log([t.gain for t in tasks])) == pytest.approx(np.log(1.4), abs=0.005)
    assert np.std([t.delay for t in tasks]) == pytest.approx(0.03, rel=0.1)


def test_population_distribution_has_its_documented_spread():
    distribution = PopulationDistribution()
    generator = np.random.default_rng(1)
    styles = [distribution.draw(generator) for _ in range(3000)]
    log_gain = np.log([s.gain for s in styles])
    assert np.mean(log_gain) == pytest.approx(0.0, abs=0.03)
    assert np.std(log_gain) == pytest.approx(0.35, rel=0.08)
    delay = np.array([s.delay for s in styles])
    assert np.median(delay) == pytest.approx(0.15, abs=0.03)
    assert 0.15 < np.mean(delay < 0) < 0.4  # a minority anticipates
    assert delay.min() >= -0.6 and delay.max() <= 0.9


def test_style_validation_names_the_field():
    with pytest.raises(ConfigError, match="gain"):
        TeacherStyle(gain=0.0)
    with pytest.raises(ConfigError, match="dead_band"):
        TeacherStyle(dead_band=-1.0)
    with pytest.raises(ConfigError, match="unknown"):
        TeacherStyle.from_dict({"gain": 1.0, "wobble": 2.0})
    assert TeacherStyle.from_dict(TeacherStyle(gain=1.3).to_dict()) == TeacherStyle(gain=1.3)


# ------------------------------------------------------------- the teacher interface
class _Rollout:
    def __init__(self, optimal):
        n = len(optimal)
        self.dt, self.time = DT, np.arange(n) * DT
        self.pose = np.zeros((n, 3))
        self.speed, self.wheel, self.command = np.full(n, 4.0), np.zeros(n), np.zeros(n)
        self.optimal_label = optimal


EMPTY = Scene("empty", 40.0, 40.0, Pose(5.0, 5.0, 0.0), Goal(35.0, 30.0))


def test_replay_through_the_interface_equals_label_rollout():
    o = turns(4)
    style = TeacherStyle(
        gain=1.3,
        delay=-0.2,
        motor_lag=0.1,
        dead_band=5,
        additive_noise=10,
        multiplicative_noise=0.05,
        lapse_rate=0.2,
        gain_inconsistency=0.05,
        delay_inconsistency=0.03,
    )
    teacher = SyntheticTeacher(style, seed=11, truth=Truth(recorded={"task_x": o}))
    labels = replay_labels(teacher, EMPTY, "task_x", _Rollout(o), seed=5)
    episode = Episode("task_x", EMPTY, DT, mode="replay", steps=len(o), seed=5)
    assert np.array_equal(labels, label_rollout(style, o, DT, episode_generator(11, episode)))
    again = replay_labels(teacher, EMPTY, "task_x", _Rollout(o), seed=5)
    assert np.array_equal(labels, again)
    other = replay_labels(teacher, EMPTY, "task_x", _Rollout(o), seed=6)
    assert not np.array_equal(labels, other)


class XOracle:
    """A stand-in oracle whose label is the car's x coordinate times 10 (so time shifts are visible)."""

    def labels(self, poses, speeds, wheels=None, previous=None):
        return 10.0 * np.atleast_2d(poses)[:, 0]


def _live_labels(style, steps=30):
    teacher = SyntheticTeacher(style, seed=0, truth=Truth(oracle=XOracle()))
    teacher.begin_episode(Episode("live", EMPTY, DT, mode="live"))
    out = []
    for t in range(steps):  # the car moves +x at 4 m/s, straight
        out.append(teacher.act(Observation(t, t * DT, (5.0 + 0.4 * t, 5.0, 0.0), 4.0, 0.0, 0.0)))
    return np.array(out)


def test_live_delayed_teacher_acts_on_a_past_state_and_anticipatory_on_a_predicted_one():
    now = _live_labels(TeacherStyle())
    late = _live_labels(TeacherStyle(delay=0.3))
    early = _live_labels(TeacherStyle(delay=-0.3))
    assert np.allclose(late[10:], now[7:-3])
    assert np.allclose(early, now + 10.0 * 4.0 * 0.3, atol=1e-6)  # 1.2 m ahead at 4 m/s


def test_predict_pose_extrapolates_with_the_current_wheel():
    straight = predict_pose(Observation(0, 0.0, (1.0, 2.0, 0.0), 4.0, 0.0, 0.0), 0.5)
    assert straight == pytest.approx([3.0, 2.0, 0.0])
    turning = predict_pose(Observation(0, 0.0, (1.0, 2.0, 0.0), 4.0, 300.0, 300.0), 0.5)
    assert turning[2] > 0.1 and turning[1] > 2.0  # positive wheel turns left


class GoalOracle:
    """Proportional steering toward the goal: a stand-in for the label oracle in an empty arena."""

    def labels(self, poses, speeds, wheels=None, previous=None):
        poses = np.atleast_2d(poses)
        bearing = np.arctan2(EMPTY.goal.y - poses[:, 1], EMPTY.goal.x - poses[:, 0]) - poses[:, 2]
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        return np.clip(np.degrees(bearing) * 15.0 * 1.5, -540, 540)


def _sign_changes(values):
    signs = np.sign(values[np.abs(values) > 20])
    return int(np.sum(signs[1:] != signs[:-1]))


class TurnOracle:
    """Straight on until x = 15 m, then a left turn: when a teacher turns shows its timing."""

    def labels(self, poses, speeds, wheels=None, previous=None):
        return np.where(np.atleast_2d(poses)[:, 0] > 15.0, 300.0, 0.0)


def test_driving_over_correctors_weave():
    start = (5.0, 5.0, -0.6)  # pointing away from the goal: the teacher must turn left
    calm = drive(SyntheticTeacher(TeacherStyle(), 0), EMPTY, GoalOracle(), seed=0, start=start)
    weaver = drive(SyntheticTeacher(TeacherStyle(gain=3.0, delay=0.4), 0), EMPTY, GoalOracle(), seed=0, start=start)
    assert calm.outcome == "goal" and calm.pose.shape == (calm.length + 1, 3)
    assert np.all(np.isfinite(calm.optimal_label))
    assert _sign_changes(weaver.wheel_command) >= _sign_changes(calm.wheel_command) + 3


def test_driving_delayed_teachers_turn_late_and_anticipatory_ones_early():
    def first_turn(style):
        trajectory = drive(SyntheticTeacher(style, 0), EMPTY, TurnOracle(), seed=0, max_time=6.0)
        return int(np.argmax(trajectory.wheel_command > 100))

    on_time = first_turn(TeacherStyle())
    assert first_turn(TeacherStyle(delay=0.6)) == on_time + 6
    assert first_turn(TeacherStyle(delay=-0.5)) == on_time - 5
