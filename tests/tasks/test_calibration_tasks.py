"""The calibration task set: 16 seeded rollouts, their optimal labels and the scripted robot."""

from __future__ import annotations

import numpy as np
import pytest
from task_fixtures import ROLLOUT_ARRAYS

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.expert.oracle import LabelOracle
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.scene import CALIBRATION_SCENES, TEST_SCENES, get_scene
from mindmeld_lfd.tasks.calibration import (
    BEHAVIOURS,
    CalibrationConfig,
    TaskPlan,
    build_task_set,
    draw_parameters,
    generate_rollout,
    obstacle_center,
    pure_pursuit_command,
    reference_path,
    simulate_rollout,
)


# ------------------------------------------------------------ the set
def test_sixteen_tasks_four_practice_one_per_scene(task_set):
    assert len(task_set.tasks) == 16
    assert [t.name for t in task_set.tasks] == [f"task_{i:02d}" for i in range(1, 17)]
    assert [t.practice for t in task_set.tasks] == [True] * 4 + [False] * 12
    assert sorted(t.scene.name for t in task_set.practice_tasks) == sorted(CALIBRATION_SCENES)
    assert len(task_set.training_tasks) == 12
    for scene in CALIBRATION_SCENES:
        assert sum(t.scene.name == scene for t in task_set.tasks) == 4
    assert {t.behaviour for t in task_set.tasks} == set(BEHAVIOURS)


def test_outcomes_are_mixed_and_true_to_the_physics(task_set):
    outcomes = [t.outcome for t in task_set.tasks]
    assert outcomes.count("goal") >= 5 and outcomes.count("collision") >= 5
    car = task_set.config.car_config()
    for t in task_set.tasks:
        r, scene = t.rollout, t.scene
        assert t.outcome == task_set.config.plan[t.index].outcome
        # Every shown state is free; the state after the last command is what ended the rollout.
        assert not scene.collides(r.pose, car).any(), t.name
        assert not scene.goal_reached(r.pose, car).any(), t.name
        assert bool(scene.collides(r.final_pose, car)[0]) is (t.outcome == "collision"), t.name
        assert bool(scene.goal_reached(r.final_pose, car)[0]) is (t.outcome == "goal"), t.name


def test_each_rollout_lasts_8_to_20_seconds_at_dt_01(task_set):
    for t in task_set.tasks:
        r = t.rollout
        assert r.dt == pytest.approx(0.1)
        assert 8.0 - 1e-9 <= r.duration <= 20.0 + 1e-9, (t.name, r.duration)
        np.testing.assert_array_equal(r.step, np.arange(r.length))
        np.testing.assert_allclose(r.time, 0.1 * np.arange(r.length), atol=1e-12)
        np.testing.assert_allclose(r.speed, task_set.config.speed)
        assert r.pose.shape == (r.length, 3) and r.optimal_label.shape == (r.length,)
        assert np.all(np.abs(r.command) <= 540.0) and np.all(np.abs(r.optimal_label) <= 540.0)
        np.testing.assert_array_equal(r.pose[0], t.scene.start.as_array())


def test_wheel_follows_command_within_the_rate_limit(task_set):
    limit = CarConfig().max_wheel_rate_deg * 0.1
    for t in task_set.tasks:
        r = t.rollout
        assert np.all(np.abs(np.diff(r.wheel)) <= limit + 1e-9)
        # The wheel moves toward the previous command each step.
        moved = np.diff(r.wheel)
        toward = np.sign(r.command[:-1] - r.wheel[:-1])
        assert np.all(moved * toward >= -1e-9)


def _distance_to_path(poses: np.ndarray, path: np.ndarray) -> np.ndarray:
    return np.min(np.hypot(poses[:, None, 0] - path[None, :, 0], poses[:, None, 1] - path[None, :, 1]), axis=1)


def _pursue_path(rollout, path, lookahead: float, car, spacing: float = 0.25) -> np.ndarray:
    """The unperturbed robot's wheel command at each shown pose: pure pursuit of the path point a
    look-ahead beyond the nearest one."""
    out = []
    for pose in rollout.pose:
        nearest = int(np.argmin(np.hypot(path[:, 0] - pose[0], path[:, 1] - pose[1])))
        out.append(pure_pursuit_command(pose, path[min(nearest + int(round(lookahead / spacing)), len(path) - 1)], car))
    return np.array(out)


def test_each_behaviour_shows_on_its_rollouts(task_set):
    """What the person sees: a drift drifts, a late turn turns late, a wrong way steers against the path, a
    switch to an obstacle steers at it; measured on the rollouts against the unperturbed pursuit of the path."""
    car = task_set.config.car_config()
    seen = set()
    for t in task_set.tasks:
        r, p = t.rollout, t.parameters
        path = reference_path(t.scene, task_set.config.path_clearance)
        pursuit = _pursue_path(r, path, p["lookahead"], car)
        off_path = _distance_to_path(r.pose, path)
        seen.add(t.behaviour)
        if t.behaviour == "reaches_ball":
            assert t.outcome == "goal" and off_path.max() < 0.6, t.name
        elif t.behaviour == "drifts_wide":
            # the robot gives a fraction of the pursuit command and ends up off the path
            slope = float(np.dot(r.command, pursuit) / np.dot(pursuit, pursuit))
            assert slope < 0.65 and slope == pytest.approx(p["gain"], abs=0.05), t.name
            assert off_path.mean() > 0.5, t.name
        elif t.behaviour == "turns_late":
            # its command is the pursuit command of `delay` seconds before: the best-matching lag is the delay
            lags = np.arange(0, 31)
            match = [np.corrcoef(r.command[lag:], pursuit[: len(pursuit) - lag])[0, 1] for lag in lags]
            assert lags[int(np.argmax(match))] * r.dt == pytest.approx(p["delay"], abs=0.15), t.name
            assert p["delay"] >= 0.6
        elif t.behaviour == "wrong_way":
            mirrored = (r.time >= p["mirror_start"]) & (r.time < p["mirror_start"] + p["mirror_duration"])
            before = r.time < p["mirror_start"]
            assert mirrored.sum() >= 10 and np.corrcoef(r.command[mirrored], pursuit[mirrored])[0, 1] < -0.8, t.name
            if before.sum() >= 5:
                assert np.corrcoef(r.command[before], pursuit[before])[0, 1] > 0.8, t.name
        elif t.behaviour == "heads_for_obstacle":
            centre = obstacle_center(t.scene, int(p["obstacle"]))
            at_obstacle = np.clip(
                p["gain"] * np.array([pure_pursuit_command(q, centre, car) for q in r.pose]), -540, 540
            )
            along_path = np.clip(p["gain"] * pursuit, -540, 540)
            after = r.time >= p["switch_time"]
            miss_obstacle, miss_path = np.abs(r.command - at_obstacle), np.abs(r.command - along_path)
            # after the switch it steers at the obstacle, before it at the path
            assert np.median(miss_obstacle[after]) * 3 < np.median(miss_path[after]), t.name
            assert np.median(miss_path[~after]) * 3 < np.median(miss_obstacle[~after]), t.name
            assert t.outcome == "collision"
    assert seen == set(BEHAVIOURS)


def test_optimal_labels_are_the_oracles_labels(task_set, cache_dir):
    for scene_name in CALIBRATION_SCENES:
        oracle = LabelOracle(get_scene(scene_name), config=task_set.oracle_config, cache_dir=cache_dir)
        for t in (t for t in task_set.tasks if t.scene.name == scene_name):
            np.testing.assert_array_equal(
                t.rollout.optimal_label, oracle.rollout_labels(t.rollout.pose, t.rollout.speed, t.rollout.wheel)
            )


def test_optimal_labels_match_a_fresh_oracle_without_cache(task_set):
    """Not only what the cache returns: a fresh in-memory oracle computes the same labels."""
    task = task_set.tasks[0]
    oracle = LabelOracle(task.scene, config=task_set.oracle_config, persist=False)
    rollout = task.rollout
    fresh = oracle.rollout_labels(rollout.pose, rollout.speed, rollout.wheel)
    np.testing.assert_array_equal(rollout.optimal_label, fresh)


def test_same_seed_gives_bit_identical_rollouts(task_set, cache_dir):
    again = build_task_set(CalibrationConfig(seed=0), cache_dir=cache_dir)
    for a, b in zip(task_set.tasks, again.tasks):
        assert a.parameters == b.parameters and a.outcome == b.outcome
        for name in ROLLOUT_ARRAYS:
            x, y = getattr(a.rollout, name), getattr(b.rollout, name)
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), (a.name, name)


def test_another_seed_gives_other_rollouts_with_the_same_plan():
    config = CalibrationConfig(seed=5)
    rollout0, outcome0, params0 = generate_rollout(1, CalibrationConfig(seed=0))
    rollout5, outcome5, params5 = generate_rollout(1, config)
    assert outcome0 == outcome5 == config.plan[1].outcome
    assert params0 != params5
    assert rollout0.length != rollout5.length or not np.array_equal(rollout0.command, rollout5.command)


# ------------------------------------------------------------ the scripted robot
def test_pure_pursuit_steers_toward_the_target():
    car = CarConfig()
    pose = np.array([0.0, 0.0, 0.0])
    assert pure_pursuit_command(pose, np.array([5.0, 2.0]), car) > 0  # target on the left -> left
    assert pure_pursuit_command(pose, np.array([5.0, -2.0]), car) < 0
    assert pure_pursuit_command(pose, np.array([5.0, 0.0]), car) == pytest.approx(0.0)
    # delta = atan(2 L sin(alpha) / l_d), wheel = 15 delta
    target = np.array([3.0, 4.0])
    alpha, distance = np.arctan2(4.0, 3.0), 5.0
    expected = np.degrees(np.arctan(2 * 2.5 * np.sin(alpha) / distance)) * 15.0
    assert pure_pursuit_command(pose, target, car) == pytest.approx(expected)


def test_reference_path_is_smooth_clear_and_joins_start_to_goal():
    for name in CALIBRATION_SCENES:
        scene = get_scene(name)
        path = reference_path(scene, 2.6)
        np.testing.assert_allclose(path[0], [scene.start.x, scene.start.y])
        np.testing.assert_allclose(path[-1], [scene.goal.x, scene.goal.y])
        steps = np.hypot(*np.diff(path, axis=0).T)
        assert steps.max() <= 0.26
        # Away from the ball the followed path keeps more than half the car's width from obstacles.
        far = np.hypot(path[:, 0] - scene.goal.x, path[:, 1] - scene.goal.y) > 4.0
        assert scene.signed_distance(path[far]).min() > 1.2


def test_unperturbed_robot_stays_near_its_path():
    config = CalibrationConfig()
    scene = get_scene("calibration_2")
    path = reference_path(scene, config.path_clearance)
    params = draw_parameters("reaches_ball", np.random.default_rng(0), scene, config.lookahead)
    params.update(gain=1.0, noise_deg=0.0)
    rollout, outcome = simulate_rollout(scene, path, params, config)
    assert outcome == "goal"
    offsets = [np.hypot(*(path - p[:2]).T).min() for p in rollout.pose]
    assert max(offsets) < 1.0


def test_impossible_plan_raises_config_error_naming_the_task():
    config = CalibrationConfig(
        plan=(TaskPlan("calibration_1", "heads_for_obstacle", "timeout"),), practice_tasks=1, max_attempts=3
    )
    with pytest.raises(ConfigError, match=r"task_01 \(heads_for_obstacle in calibration_1\)"):
        generate_rollout(0, config)


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(plan=(TaskPlan("calibration_1", "dance", "goal"),), practice_tasks=0), "behaviour"),
        (dict(plan=(TaskPlan("calibration_1", "wrong_way", "lost"),), practice_tasks=0), "outcome"),
        (dict(practice_tasks=17), "practice_tasks"),
        (dict(min_duration=25.0), "min_duration"),
        (dict(speed=0.0), "speed"),
    ],
)
def test_bad_config_names_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field):
        CalibrationConfig(**overrides)


def test_test_tasks_are_the_harder_scenes(task_set):
    assert [t.scene_name for t in task_set.test_tasks] == list(TEST_SCENES)
    for t in task_set.test_tasks:
        assert t.start == get_scene(t.scene_name).start
        assert t.time_limit == get_scene(t.scene_name).time_limit > 20.0
