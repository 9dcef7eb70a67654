"""Label oracle: closed-loop success and margin, smooth labels on the calibration rollouts, the cache."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.expert.closed_loop import check_oracle, drive
from mindmeld_lfd.expert.label_cache import code_version, default_cache_dir
from mindmeld_lfd.expert.oracle import LabelOracle, OracleConfig
from mindmeld_lfd.sim.car import CarConfig, initial_state, step
from mindmeld_lfd.sim.scene import CALIBRATION_SCENES, NAMED_SCENES, get_scene
from mindmeld_lfd.tasks.calibration import CalibrationConfig, generate_rollout


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("oracle-cache")


@pytest.fixture(scope="module")
def oracles(cache_dir):
    return {name: LabelOracle(scene, cache_dir=cache_dir) for name, scene in NAMED_SCENES.items()}


@pytest.fixture(scope="module")
def drives(oracles):
    return {name: drive(oracle) for name, oracle in oracles.items()}


@pytest.fixture(scope="module")
def calibration_labels(oracles):
    """The 16 calibration rollouts of seed 0 with the oracle's labels along each."""
    config = CalibrationConfig(seed=0)
    out = []
    for index, plan in enumerate(config.plan):
        rollout, _, _ = generate_rollout(index, config)
        oracle = oracles[plan.scene]
        out.append((rollout, oracle.rollout_labels(rollout.pose, rollout.speed, rollout.wheel)))
    return out


@pytest.mark.parametrize("name", list(NAMED_SCENES))
def test_closed_loop_reaches_the_goal_without_collision(drives, name):
    result, trajectory = drives[name]
    assert result.reached and not result.collided, result
    assert result.min_clearance > 0.0
    assert result.time < NAMED_SCENES[name].time_limit
    assert np.all(np.abs(trajectory[:, 4]) <= 540.0)


@pytest.mark.parametrize("execution", [{"delay": 0.3}, {"noise": 30.0, "seed": 1}])
@pytest.mark.parametrize("name", list(NAMED_SCENES))
def test_labels_leave_margin_for_a_late_or_noisy_executor(oracles, name, execution):
    result, _ = drive(oracles[name], **execution)
    assert result.reached, (name, execution, result)


@pytest.mark.parametrize("name", CALIBRATION_SCENES)
def test_labels_leave_margin_for_an_executor_at_seventy_percent(oracles, name):
    result, _ = drive(oracles[name], gain=0.7)
    assert result.reached, result


def test_labels_are_smooth_along_the_calibration_rollouts(calibration_labels):
    """Measured 11.1 deg per step and 0.5 % jumps >= 100 deg (the RRT* oracle before: 34.6 and 8.7 %)."""
    steps = np.concatenate([np.abs(np.diff(labels)) for _, labels in calibration_labels])
    assert steps.mean() <= 12.0, steps.mean()
    assert (steps >= 100.0).mean() <= 0.01


def test_a_tiny_move_of_the_state_never_flips_the_label(oracles, drives):
    """1 mm and 0.1 degree moves change a label by little and never turn it across zero."""
    changes, flips = [], 0
    for name in ("calibration_2", "test_1"):
        trajectory = drives[name][1]
        poses, wheels = trajectory[:, :3], trajectory[:, 3]
        base = oracles[name].labels(poses, 4.0, wheels)
        for shift in ([1e-3, 0.0, 0.0], [0.0, -1e-3, 0.0], [0.0, 0.0, np.radians(0.1)]):
            moved = oracles[name].labels(poses + shift, 4.0, wheels)
            changes.append(np.abs(moved - base))
            flips += int(np.sum((np.sign(moved) != np.sign(base)) & (np.abs(base) > 20.0)))
    changes = np.concatenate(changes)
    assert flips == 0
    assert np.quantile(changes, 0.99) < 5.0 and changes.max() < 60.0, (np.quantile(changes, 0.99), changes.max())


def test_the_wheel_is_part_of_the_state(oracles):
    """Same pose and speed, the wheel held hard the other way: the label is not the same."""
    oracle = oracles["calibration_1"]
    pose = np.array([[12.0, 10.0, 0.6]])
    left, right = oracle.labels(pose, 4.0, [540.0])[0], oracle.labels(pose, 4.0, [-540.0])[0]
    assert abs(left - right) > 10.0


def test_batched_labels_equal_one_at_a_time(drives):
    scene = get_scene("calibration_2")
    trajectory = drives["calibration_2"][1]
    poses, wheels = trajectory[::3, :3], trajectory[::3, 3]
    batched = LabelOracle(scene, persist=False).labels(poses, 4.0, wheels)
    single_oracle = LabelOracle(scene, persist=False)
    single = np.array([single_oracle.label(p, 4.0, w) for p, w in zip(poses[::-1], wheels[::-1], strict=True)])
    np.testing.assert_array_equal(batched, single[::-1])
    assert np.ptp(batched) > 100  # the drive turns: labels are not constant


def test_hysteresis_keeps_the_chosen_side(oracles):
    """Heading straight at a pillar both ways around cost about the same; the previous label decides."""
    oracle = oracles["calibration_3"]
    pose = np.array([[29.0, 10.0, np.pi]])  # the pillar at (20, 10), r = 3, dead ahead
    options = oracle.options(pose, 4.0, [0.0])[0]
    assert np.isfinite(options[:2, 0]).all() and np.sign(options[0, 0]) != np.sign(options[1, 0])
    for previous in (options[0, 0], options[1, 0]):
        assert np.sign(oracle.label(pose[0], 4.0, 0.0, previous=previous)) == np.sign(previous)


def test_cache_returns_identical_values(oracles, cache_dir, drives):
    scene = get_scene("calibration_3")
    trajectory = drives["calibration_3"][1]
    poses, wheels = trajectory[:, :3], trajectory[:, 3]
    first = oracles["calibration_3"].labels(poses, 4.0, wheels)
    reloaded = LabelOracle(scene, cache_dir=cache_dir)
    assert reloaded.cached_labels >= len(poses)
    again = reloaded.labels(poses, np.full(len(poses), 4.0), wheels)
    np.testing.assert_array_equal(first, again)
    assert reloaded._field is None  # every label was a cache hit: the field was not even loaded
    np.testing.assert_array_equal(reloaded.field_.values, oracles["calibration_3"].field_.values)
    assert reloaded.field_loaded_from_cache_
    fresh = LabelOracle(scene, persist=False).labels(poses[::10], 4.0, wheels[::10])
    np.testing.assert_array_equal(fresh, first[::10])
    meta = json.loads((reloaded.cache_path / "meta.json").read_text())
    assert meta["scene"]["name"] == "calibration_3" and meta["code"] == code_version()
    assert not list(reloaded.cache_path.glob("*.pkl"))


_WRITER = textwrap.dedent(
    """
    import sys, numpy as np
    from mindmeld_lfd.expert.oracle import LabelOracle
    from mindmeld_lfd.sim.scene import get_scene
    cache, seed = sys.argv[1], int(sys.argv[2])
    oracle = LabelOracle(get_scene("calibration_1"), cache_dir=cache)
    rng = np.random.default_rng(seed)
    for _ in range(6):  # several flushes each, interleaved with the other writer's
        poses = np.column_stack([rng.uniform(5, 35, 40), rng.uniform(5, 35, 40), rng.uniform(-3, 3, 40)])
        oracle.labels(poses, 4.0)
        oracle.flush()
    print(oracle.cached_labels)
    """
)


def test_two_writer_processes_lose_no_label(tmp_path):
    writers = [
        subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path), str(seed)], stdout=subprocess.PIPE)
        for seed in (1, 2)
    ]
    for writer in writers:
        assert writer.wait(timeout=120) == 0
    merged = LabelOracle(get_scene("calibration_1"), cache_dir=tmp_path)
    assert merged.cached_labels == 2 * 6 * 40


def test_code_version_changes_when_the_method_changes(tmp_path):
    from mindmeld_lfd.expert import horizon

    source = tmp_path / "horizon.py"
    source.write_text(open(horizon.__file__).read())
    before = code_version([source])
    source.write_text(source.read_text().replace("heading_weight: float = 1.0", "heading_weight: float = 1.5"))
    assert code_version([source]) != before


def test_cache_key_depends_on_scene_and_config():
    scene = get_scene("calibration_1")
    base = LabelOracle(scene, persist=False).key
    assert base == LabelOracle(get_scene("calibration_1"), persist=False).key
    assert base != LabelOracle(get_scene("calibration_2"), persist=False).key
    assert base != LabelOracle(scene, OracleConfig(switch_margin=3.0), persist=False).key


def test_cache_dir_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("MINDMELD_LFD_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "oracle"
    oracle = LabelOracle(get_scene("calibration_1"))
    assert oracle.cache_path.parent == tmp_path / "oracle"
    oracle.labels(np.array([[4.0, 20.0, 0.0]]), 4.0)
    oracle.flush()
    assert (oracle.cache_path / "field.npz").exists() and list(oracle.cache_path.glob("labels-*.npz"))
    monkeypatch.delenv("MINDMELD_LFD_CACHE")
    assert default_cache_dir().parts[-2:] == ("mindmeld-lfd", "oracle")


def test_heading_matters(oracles):
    """Facing the goal (25 m off, the way free) the car drives nearly straight; facing away it turns hard."""
    oracle = oracles["calibration_1"]
    heading = np.arctan2(21.0 - 30.0, 35.0 - 12.0)
    toward = oracle.label([12.0, 30.0, heading], 4.0)
    away = oracle.label([12.0, 30.0, heading + np.pi], 4.0)
    assert abs(toward) < 60.0
    assert abs(away) > 300.0


def test_bad_input_is_rejected(oracles):
    oracle = oracles["calibration_1"]
    with pytest.raises(ConfigError, match=r"shape \(n, 3\)"):
        oracle.labels(np.zeros((4, 2)), 4.0)
    with pytest.raises(ConfigError, match="row 1"):
        oracle.labels(np.array([[1.0, 1.0, 0.0], [np.nan, 1.0, 0.0]]), 4.0)
    with pytest.raises(ConfigError, match="Scene"):
        LabelOracle("calibration_1")


def test_check_reports_rates(cache_dir):
    result = check_oracle([get_scene("calibration_1"), get_scene("calibration_4")], cache_dir=cache_dir)
    assert result["success_rate"] == 1.0 and result["collision_rate"] == 0.0
    assert [r["scene"] for r in result["scenes"]] == ["calibration_1", "calibration_4"]


@pytest.mark.parametrize("gain", [0.7, 0.8, 0.85])
def test_test_1_start_is_out_of_reach_below_ninety_percent(gain):
    """Why the oracle cannot reach the ball in test_1 at 0.7x / 0.8x: from its start pose even the hardest
    left turn such an executor can make (the largest command, held from the first step) hits the first wall."""
    scene, car = get_scene("test_1"), CarConfig()
    state = initial_state(scene.start.as_array(), config=car)
    hit = False
    for _ in range(40):
        state = step(state, gain * 540.0, config=car)
        if scene.collides(state.pose(), car)[0]:
            hit = True
            break
    assert hit
    full = initial_state(scene.start.as_array(), config=car)
    while full.heading[0] < np.pi / 2:  # at full lock it turns north clear of the wall
        full = step(full, 540.0, config=car)
        assert not scene.collides(full.pose(), car)[0]


def test_a_flush_writes_only_new_labels_and_loading_compacts(tmp_path, monkeypatch):
    from mindmeld_lfd.expert import label_cache

    monkeypatch.setattr(label_cache, "COMPACT_ABOVE", 4)
    scene = get_scene("calibration_1")
    oracle = LabelOracle(scene, cache_dir=tmp_path)
    rng = np.random.default_rng(3)
    sizes = []
    for _ in range(6):
        poses = np.column_stack([rng.uniform(5, 35, 10), rng.uniform(5, 35, 10), rng.uniform(-3, 3, 10)])
        oracle.labels(poses, 4.0)
        oracle.labels(poses, 4.0)  # all cache hits: nothing new to write
        oracle.flush()
        files = sorted(oracle.cache_path.glob("labels-*.npz"))
        with np.load(files[-1]) as newest:
            sizes.append(len(newest["keys"]))
    assert sizes == [10] * 6  # each file holds only that flush's labels
    assert len(list(oracle.cache_path.glob("labels-*.npz"))) == 6
    reader = LabelOracle(scene, cache_dir=tmp_path)
    assert reader.cached_labels == 60
    assert len(list(oracle.cache_path.glob("labels-*.npz"))) == 1  # more than 4 files: merged into one
    assert LabelOracle(scene, cache_dir=tmp_path).cached_labels == 60


def test_unflushed_labels_are_written_when_the_oracle_goes_away(tmp_path):
    scene = get_scene("calibration_1")
    oracle = LabelOracle(scene, cache_dir=tmp_path)
    oracle.labels(np.array([[10.0, 20.0, 0.0], [12.0, 22.0, 0.3]]), 4.0)
    assert not list(oracle.cache_path.glob("labels-*.npz"))
    del oracle
    assert LabelOracle(scene, cache_dir=tmp_path).cached_labels == 2


def test_an_infinite_wheel_is_refused_and_nan_is_unknown(oracles):
    oracle = oracles["calibration_1"]
    pose = [4.0, 20.0, 0.3]
    unknown = oracle.label(pose, 4.0)
    assert oracle.label(pose, 4.0, wheel=np.nan) == unknown
    assert oracle.label(pose, 4.0, wheel=0.0) != unknown  # a known wheel is part of the state
    with pytest.raises(ConfigError, match=r"finite degrees, or None/NaN for unknown; row 0 is inf"):
        oracle.label(pose, 4.0, wheel=np.inf)
    with pytest.raises(ConfigError, match=r"row 1 is -inf"):
        oracle.labels(np.array([pose, pose]), 4.0, [0.0, -np.inf])
