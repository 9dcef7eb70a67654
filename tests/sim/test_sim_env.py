"""The gymnasium env and its batch core."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mindmeld_lfd  # noqa: F401  (registers the env)
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.env import DriveToBallBatch, DriveToBallEnv, RewardConfig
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
