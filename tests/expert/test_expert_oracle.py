"""Label oracle: closed-loop success in every named scene, determinism, the disk cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.expert.closed_loop import check_oracle, drive
from mindmeld_lfd.expert.oracle import LabelOracle, OracleConfig, cache_key, default_cache_dir
from mindmeld_lfd.expert.rrt_star import RRTStarConfig
from mindmeld_lfd.sim.scene import NAMED_SCENES, get_scene


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("oracle-cache")


@pytest.fixture(scope="module")
def oracles(cache_dir):
    return {name: LabelOracle(scene, cache_dir=cache_dir) for name, scene in NAMED_SCENES.items()}


@pytest.fixture(scope="module")
def drives(oracles):
    return {name: drive(oracle) for name, oracle in oracles.items()}


@pytest.mark.parametrize("name", list(NAMED_SCENES))
def test_closed_loop_reaches_the_goal_without_collision(drives, name):
    result, trajectory = drives[name]
    assert result.reached and not result.collided, result
    assert result.min_clearance > 0.0
    assert result.time < NAMED_SCENES[name].time_limit
    # labels are wheel degrees within the wheel's range
    assert np.all(np.abs(trajectory[:, 4]) <= 540.0)


def test_labels_are_deterministic_and_batched_equals_single(drives):
    scene = get_scene("calibration_2")
    trajectory = drives["calibration_2"][1]
    poses, speeds = trajectory[::4, :3], np.full(len(trajectory[::4]), 4.0)
    fresh_a = LabelOracle(scene, persist=False)
    fresh_b = LabelOracle(scene, persist=False)
    batched = fresh_a.labels(poses, speeds)
    single = np.array([fresh_b.label(p, 4.0) for p in poses[::-1]])[::-1]
    np.testing.assert_array_equal(batched, single)
    assert np.ptp(batched) > 100  # the drive turns: labels are not constant


def test_cache_returns_identical_values(oracles, cache_dir, drives):
    scene = get_scene("calibration_3")
    trajectory = drives["calibration_3"][1]
    poses = trajectory[:, :3]
    first = oracles["calibration_3"].labels(poses, 4.0)
    reloaded = LabelOracle(scene, cache_dir=cache_dir)
    assert reloaded.cached_labels >= len(poses)
    again = reloaded.labels(poses, np.full(len(poses), 4.0))
    np.testing.assert_array_equal(first, again)
    assert reloaded._tree is None  # every label was a cache hit: the tree was not even loaded
    np.testing.assert_array_equal(reloaded.tree_.nodes, oracles["calibration_3"].tree_.nodes)
    assert reloaded.tree_loaded_from_cache_
    # the cached values are what a fresh computation gives
    fresh = LabelOracle(scene, persist=False).labels(poses[::10], 4.0)
    np.testing.assert_array_equal(fresh, first[::10])
    meta = json.loads((reloaded.cache_path / "meta.json").read_text())
    assert meta["scene"]["name"] == "calibration_3"
    assert not list(reloaded.cache_path.glob("*.pkl"))


def test_cache_key_depends_on_scene_and_config():
    scene = get_scene("calibration_1")
    base = cache_key(scene, OracleConfig())
    assert base == cache_key(get_scene("calibration_1"), OracleConfig())
    assert base != cache_key(get_scene("calibration_2"), OracleConfig())
    assert base != cache_key(scene, OracleConfig(seed=1))
    assert base != cache_key(scene, OracleConfig(rrt=RRTStarConfig(iterations=100)))


def test_cache_dir_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("MINDMELD_LFD_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "oracle"
    oracle = LabelOracle(get_scene("calibration_1"), OracleConfig(rrt=RRTStarConfig(iterations=300)))
    assert oracle.cache_path.parent == tmp_path / "oracle"
    oracle.labels(np.array([[4.0, 20.0, 0.0]]), 4.0)
    assert (oracle.cache_path / "tree.npz").exists() and (oracle.cache_path / "labels.npz").exists()
    monkeypatch.delenv("MINDMELD_LFD_CACHE")
    assert default_cache_dir().parts[-2:] == ("mindmeld-lfd", "oracle")


def test_heading_matters(oracles):
    """Facing the goal the car drives nearly straight; facing away it turns hard."""
    oracle = oracles["calibration_1"]
    toward = oracle.label([30.0, 21.0, 0.0], 4.0)
    away = oracle.label([30.0, 21.0, np.pi], 4.0)
    assert abs(toward) < 60.0
    assert abs(away) > 300.0


def test_bad_input_is_rejected(oracles):
    oracle = oracles["calibration_1"]
    with pytest.raises(ConfigError, match=r"shape \(n, 3\)"):
        oracle.labels(np.zeros((4, 2)), 4.0)
    with pytest.raises(ConfigError, match="finite"):
        oracle.solve(np.array([np.nan, 1.0, 0.0]), 4.0)
    with pytest.raises(ConfigError, match="Scene"):
        LabelOracle("calibration_1")


def test_check_reports_rates(oracles, cache_dir):
    result = check_oracle([get_scene("calibration_1"), get_scene("calibration_4")], cache_dir=cache_dir)
    assert result["success_rate"] == 1.0 and result["collision_rate"] == 0.0
    assert [r["scene"] for r in result["scenes"]] == ["calibration_1", "calibration_4"]
    assert all(r["outcome"] == "reached" for r in result["scenes"])
