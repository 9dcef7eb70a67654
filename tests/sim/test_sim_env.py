"""The gymnasium env and its batch core."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mindmeld_lfd  # noqa: F401  (registers the env)
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.batch import DriveToBallBatch, RewardConfig
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.env import DriveToBallEnv
from mindmeld_lfd.sim.scene import get_scene


@pytest.mark.parametrize("scene", ["calibration_2", "generated"])
def test_check_env_passes(scene):
    env = gym.make("mindmeld_lfd/DriveToBall-v0", render_mode="rgb_array", scene=scene).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=False)
    assert [str(w.message) for w in caught] == []  # not even a warning


def test_registered_and_made_by_id():
    env = gym.make("mindmeld_lfd/DriveToBall-v0", scene="calibration_3")
    obs, info = env.reset(seed=0)
    assert obs["image"].shape == (32, 64, 3) and obs["image"].dtype == np.uint8
    assert obs["kinematics"].dtype == np.float32
    np.testing.assert_allclose(obs["kinematics"][:3], get_scene("calibration_3").start.as_array(), atol=1e-6)
    assert env.metadata["render_fps"] == 10
    assert set(info) >= {"distance_to_goal", "collision", "goal_reached", "pose", "wheel"}


def test_progress_reward_goal_and_collision():
    env = DriveToBallEnv(scene="calibration_1")
    _, info = env.reset()
    d0 = info["distance_to_goal"]
    _, reward, terminated, truncated, info = env.step(np.array([0.0], np.float32))
    assert reward == pytest.approx(d0 - info["distance_to_goal"])  # straight at the ball: +0.4 m
    assert reward == pytest.approx(0.4, abs=0.05)
    total, steps = reward, 1
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.array([0.0], np.float32))
        total, steps = total + reward, steps + 1
    assert info["collision"] and terminated  # the pillar is straight ahead
    assert reward < -RewardConfig().collision_penalty + 1.0


def test_truncated_at_the_time_limit():
    env = DriveToBallEnv(scene="calibration_1", time_limit=1.0, start_pose=[4.0, 8.0, 0.0])
    env.reset()
    flags = [env.step(np.array([0.0], np.float32))[2:4] for _ in range(10)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_goal_reached_terminates_with_the_bonus():
    env = DriveToBallEnv(scene="calibration_1", start_pose=[28.0, 21.0, 0.0])
    env.reset()
    for _ in range(10):
        _, reward, terminated, _, info = env.step(np.array([0.0], np.float32))
        if terminated:
            break
    assert info["goal_reached"] and not info["collision"]
    assert reward > RewardConfig().goal_bonus


def test_same_seed_same_observations_and_different_seeds_differ():
    def rollout(seed):
        env = DriveToBallEnv(scene="generated", difficulty=0.6)
        obs, _ = env.reset(seed=seed)
        images, kin = [obs["image"]], [obs["kinematics"]]
        for t in range(15):
            obs, *_ = env.step(np.array([np.sin(t / 3)], np.float32))
            images.append(obs["image"])
            kin.append(obs["kinematics"])
        return np.stack(images), np.stack(kin), env.scene

    a, b, c = rollout(7), rollout(7), rollout(8)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2] and a[2] != c[2]


def test_batch_step_equals_cars_stepped_one_by_one():
    scene = get_scene("test_1")
    rng = np.random.default_rng(3)
    n = 5
    poses = np.stack([rng.uniform(4, 36, n), rng.uniform(4, 36, n), rng.uniform(-3, 3, n)], axis=1)
    batch = DriveToBallBatch(scene, n)
    batch.reset(poses)
    singles = [DriveToBallBatch(scene, 1) for _ in range(n)]
    for i, s in enumerate(singles):
        s.reset(poses[i])
    for _ in range(12):
        command = rng.uniform(-540, 540, n)
        out = batch.step(command)
        for i, s in enumerate(singles):
            one = s.step(command[i])
            np.testing.assert_array_equal(out.image[i], one.image[0])
            np.testing.assert_array_equal(out.kinematics[i], one.kinematics[0])
            assert out.reward[i] == one.reward[0] and out.terminated[i] == one.terminated[0]


def test_finished_cars_stay_put():
    batch = DriveToBallBatch(get_scene("calibration_1"), 2, camera=None)
    batch.reset([[12.0, 19.0, 0.0], [4.0, 8.0, 0.0]])  # the first car is 0.5 m from the pillar
    batch.step(0.0)
    first = batch.step(0.0)
    assert first.collision[0] and batch.done[0]
    frozen = batch.state.pose()[0].copy()
    later = batch.step(0.0)
    np.testing.assert_array_equal(batch.state.pose()[0], frozen)
    assert later.reward[0] == 0.0 and not later.terminated[0] and later.image is None


def test_options_at_reset():
    env = DriveToBallEnv(scene="calibration_1")
    _, info = env.reset(options={"scene": "calibration_4", "start_pose": [20.0, 6.0, 1.5], "time_limit": 3.0})
    assert info["scene"] == "calibration_4"
    np.testing.assert_allclose(info["pose"], [20.0, 6.0, 1.5])
    _, info = env.reset(options={"car": CarConfig(cruise_speed=2.0)})
    env.step(np.array([0.0], np.float32))
    assert env.state.speed[0] == pytest.approx(2.0)
    with pytest.raises(ConfigError, match="unknown reset option"):
        env.reset(options={"speed": 3})
    with pytest.raises(ConfigError, match="image shape"):
        env.reset(options={"camera": CameraConfig(width=32)})


def test_rgb_array_render_is_the_top_down_view():
    env = DriveToBallEnv(render_mode="rgb_array", scene="calibration_2")
    env.reset()
    env.step(np.array([0.2], np.float32))
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.shape[0] >= 400


@pytest.mark.parametrize(("start", "outcome"), [([17.0, 19.0, 0.0], "collision"), ([33.0, 21.0, 0.0], "goal_reached")])
def test_an_episode_that_starts_ended_terminates_at_its_first_step(start, outcome):
    env = DriveToBallEnv(scene="calibration_1", start_pose=start)  # inside the pillar / at the ball
    _, info = env.reset(seed=0)
    assert info[outcome]
    steps = int(round(get_scene("calibration_1").time_limit / CarConfig().dt)) + 10  # past the time limit
    for _ in range(steps):
        _, reward, terminated, truncated, info = env.step(np.array([0.0], np.float32))
        assert (reward, terminated, truncated, info[outcome]) == (0.0, True, False, True)
    np.testing.assert_array_equal(info["pose"], start)  # it never moved


def test_steps_after_termination_keep_reporting_terminated():
    env = DriveToBallEnv(scene="calibration_1")  # the pillar is straight ahead
    env.reset(seed=0)
    terminated, steps = False, 0
    while not terminated:
        _, _, terminated, truncated, info = env.step(np.array([0.0], np.float32))
        steps += 1
        assert not truncated
    assert info["collision"] and steps < 100
    end = info["pose"].copy()
    for _ in range(5):
        _, reward, terminated, truncated, info = env.step(np.array([0.5], np.float32))
        assert (reward, terminated, truncated) == (0.0, True, False)
        np.testing.assert_array_equal(info["pose"], end)


@pytest.mark.parametrize(
    ("action", "says"),
    [
        (np.array([np.nan]), r"array\(\[nan\]\), which is not finite"),
        (None, "got None"),
        (np.array([np.inf], np.float32), "not finite"),
        (-np.inf, "-inf, which is not finite"),
        (np.array([0.1, 0.9]), r"shape \(1,\).*got array\(\[0.1, 0.9\]\)"),
        (np.zeros((2, 2)), r"got array\(\[\[0., 0.\]"),
        (np.array([]), r"got array\(\[\], dtype=float64\)"),
        ("0.5", "got '0.5'"),
        (np.array([True]), "got array"),
        (540, r"action 540.0 is far outside \[-1, 1\].*wheel of 540 degrees is the action 1 "),
        (np.array([-90.0], np.float32), "action -90.0 is far outside.*degrees / 540.*the action -0.1667"),
        (1.6, "action 1.6 is far outside"),
    ],
)
def test_bad_actions_are_refused_and_change_nothing(action, says):
    env = DriveToBallEnv(scene="calibration_1")
    env.reset(seed=0)
    env.step(np.array([0.3], np.float32))
    before = env.state
    with pytest.raises(ConfigError, match=says):
        env.step(action)
    assert env.state is before and env._batch.steps == 1


def test_an_action_is_one_number_and_slightly_outside_is_clipped():
    def pose_after(action):
        env = DriveToBallEnv(scene="calibration_1")
        env.reset(seed=0)
        for _ in range(6):  # the wheel turns 90 degrees a step
            _, _, _, _, info = env.step(action)
        return info["pose"], info["wheel"]

    reference, wheel = pose_after(np.array([0.5], np.float32))
    assert wheel == pytest.approx(270.0)
    for same in (0.5, np.float32(0.5), np.array(0.5), [0.5]):
        np.testing.assert_array_equal(pose_after(same)[0], reference)
    full, wheel = pose_after(np.array([1.0], np.float32))
    assert wheel == pytest.approx(540.0)
    np.testing.assert_array_equal(pose_after(1.4)[0], full)  # clipped to 1
    np.testing.assert_array_equal(pose_after(1)[0], full)
    np.testing.assert_array_equal(pose_after(np.array([-1.5]))[0], pose_after(-1.0)[0])
    assert not np.array_equal(pose_after(-1.0)[0], full)


def test_start_heading_is_wrapped_into_the_observation_space():
    env = DriveToBallEnv(scene="calibration_1", start_pose=[4.0, 20.0, 4.0])
    obs, info = env.reset(seed=0)
    assert obs["kinematics"][2] == pytest.approx(4.0 - 2 * np.pi)
    assert info["pose"][2] == pytest.approx(4.0 - 2 * np.pi)
    assert env.observation_space.contains(obs)
    obs, info = env.reset(options={"start_pose": [4.0, 20.0, np.pi]})
    assert info["pose"][2] == np.pi and env.observation_space.contains(obs)  # pi is in range: kept
    _, info = env.reset(options={"start_pose": [4.0, 20.0, -3.0]})
    assert info["pose"][2] == -3.0  # in range: kept as given


@pytest.mark.parametrize(
    ("start", "says"),
    [
        ([np.nan, 20.0, 0.0], r"finite \[x, y, heading\].*got \[nan, 20.0, 0.0\]"),
        ([4.0, 20.0, np.inf], "finite"),
        ([1e6, 20.0, 0.0], r"inside the arena \[0, 40\] x \[0, 40\] m of scene 'calibration_1'.*1000000.0"),
        ([4.0, -0.5, 0.0], r"arena.*\[4.0, -0.5, 0.0\]"),
        ([4.0, 20.0], r"\[x, y, heading\]"),
        ("start", r"\[x, y, heading\]"),
    ],
)
def test_a_bad_start_pose_is_refused(start, says):
    with pytest.raises(ConfigError, match=says):
        DriveToBallEnv(scene="calibration_1", start_pose=start).reset(seed=0)
    with pytest.raises(ConfigError, match=says):
        DriveToBallBatch(get_scene("calibration_1"), 2, camera=None).reset([[4.0, 20.0, 0.0], start])


def test_a_car_beyond_the_observation_space_is_refused_at_reset():
    env = DriveToBallEnv(scene="calibration_1")
    with pytest.raises(ConfigError, match=r"speed <= 8 m/s.*got max_speed=20.*new DriveToBallEnv\(car=...\)"):
        env.reset(options={"car": CarConfig(cruise_speed=12.0, max_speed=20.0)})
    with pytest.raises(ConfigError, match=r"max_acceleration=5.0"):
        env.reset(options={"car": CarConfig(max_acceleration=5.0)})
    with pytest.raises(ConfigError, match=r"yaw rate up to"):
        env.reset(options={"car": CarConfig(max_front_wheel_deg=45.0)})
    obs, _ = env.reset(options={"car": CarConfig(cruise_speed=3.0, max_speed=6.0)})  # within: accepted
    for _ in range(5):
        obs, *_ = env.step(np.array([1.0], np.float32))
        assert env.observation_space.contains(obs)
    assert obs["kinematics"][3] == pytest.approx(3.0)
    fast = DriveToBallEnv(scene="calibration_1", car=CarConfig(cruise_speed=12.0, max_speed=20.0))
    obs, _ = fast.reset(seed=0)
    obs, *_ = fast.step(np.array([0.0], np.float32))
    assert obs["kinematics"][3] == pytest.approx(12.0) and fast.observation_space.contains(obs)


@pytest.mark.parametrize("first", [get_scene("test_1"), "test_1", "generated"])
def test_a_scene_given_first_is_told_it_went_to_render_mode(first):
    with pytest.raises(ConfigError) as refused:
        DriveToBallEnv(first)
    message = str(refused.value)
    assert "the first argument is render_mode: give the scene as scene=..." in message
    assert "Scene(" not in message and len(message) < 200  # not the whole scene's repr


def test_a_start_heading_of_pi_is_kept_as_calibration_3_records_it():
    """calibration_3 starts at heading pi; teachers.drive passes the scene's start, so wrapping pi to -pi changed
    the first recorded state of every drive there."""
    from mindmeld_lfd.sim.batch import _start_pose
    from mindmeld_lfd.sim.scene import get_scene

    start = get_scene("calibration_3").start.as_array()
    assert start[2] == np.pi and _start_pose(start)[2] == np.pi and _start_pose([1.0, 1.0, -np.pi])[2] == -np.pi
    assert _start_pose([1.0, 1.0, 4.0])[2] == pytest.approx(4.0 - 2 * np.pi, abs=1e-12)
