"""The one rollout function: the old drivers' trajectories, batching, and where episodes end.

``data/old_drivers.npz`` / ``old_teacher_drives.npz`` were recorded with the drivers as they were before
they were folded onto :func:`mindmeld_lfd.sim.rollout.rollout` (each had its own step/collision/goal loop).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.expert.horizon import HorizonConfig
from mindmeld_lfd.expert.oracle import OracleConfig
from mindmeld_lfd.sim.rollout import rollout
from mindmeld_lfd.sim.scene import NAMED_SCENES, get_scene
from mindmeld_lfd.sim.scripted import drive_scripted, plan_path, pure_pursuit_wheel

DATA = Path(__file__).parent / "data"
OLD = np.load(DATA / "old_drivers.npz")
OLD_TEACHER = np.load(DATA / "old_teacher_drives.npz")
OLD_META = json.loads((DATA / "old_drivers.json").read_text())
RECORDED_ORACLE = OracleConfig(horizon=HorizonConfig(switch=0.0))


def assert_recorded(found, recorded):
    """The recording within 1e-9 (m, rad, deg; NaN where it is NaN): float rounding differs between numpy
    releases (numpy 2.4.6 moves poses by up to 1.7e-13), a changed driving loop by far more."""
    np.testing.assert_allclose(found, recorded, rtol=0, atol=1e-9, equal_nan=True)


"""The oracle the drives were recorded with: the constant-command horizon, before the two-segment default."""


@pytest.mark.parametrize("name", list(NAMED_SCENES))
def test_scripted_robot_drives_exactly_as_before(name):
    run = drive_scripted(get_scene(name))
    assert run.outcome == OLD_META[f"scripted/{name}"] == "goal"
    assert_recorded(run.poses, OLD[f"scripted/{name}/poses"])
    assert_recorded(run.wheel, OLD[f"scripted/{name}/wheel"])
    assert_recorded(run.commands, OLD[f"scripted/{name}/commands"])
    assert_recorded(run.distance_to_goal, OLD[f"scripted/{name}/distance"])
    np.testing.assert_array_equal(run.images.reshape(len(run.images), -1).sum(1), OLD[f"scripted/{name}/image_sum"])


@pytest.mark.slow
@pytest.mark.parametrize("name", list(NAMED_SCENES))
def test_oracle_drives_exactly_as_before(name, tmp_path):
    from mindmeld_lfd.expert.closed_loop import drive
    from mindmeld_lfd.expert.oracle import LabelOracle

    oracle = LabelOracle(get_scene(name), RECORDED_ORACLE, cache_dir=tmp_path)
    for tag, execution in {"plain": {}, "imperfect": dict(gain=1.3, delay=0.3, noise=20.0, seed=3)}.items():
        result, trajectory = drive(oracle, **execution)
        assert result.to_dict() == OLD_META[f"oracle/{name}/{tag}"]
        assert_recorded(trajectory, OLD[f"oracle/{name}/{tag}/trajectory"])


@pytest.mark.slow
def test_teachers_drive_exactly_as_before(tmp_path):
    from mindmeld_lfd.expert.oracle import LabelOracle
    from mindmeld_lfd.teachers import Population, drive

    class StateByState:
        """The oracle as the teachers read it when this was recorded: each state alone, the wheel unknown, no
        hysteresis (they now read it as along a rollout, tests/lfd/test_lfd_teacher_truth.py); this test
        checks the driving loop's fold onto sim/rollout.py, not that reading."""

        def __init__(self, oracle):
            self.oracle = oracle

        def labels(self, poses, speeds, wheels=None, previous=None):
            return self.oracle.labels(poses, speeds)

    population = Population(3, seed=5)
    outcomes = []
    for name in ("calibration_1", "test_1"):
        oracle = StateByState(LabelOracle(get_scene(name), RECORDED_ORACLE, cache_dir=tmp_path))
        for i in range(3):
            trajectory = drive(population.teacher(i), get_scene(name), oracle=oracle, seed=7)
            assert trajectory.outcome == OLD_META[f"teacher/{name}/{i}"]
            outcomes.append(trajectory.outcome)
            for field in ("time", "pose", "speed", "wheel", "wheel_command", "optimal_label"):
                assert_recorded(getattr(trajectory, field), OLD_TEACHER[f"teacher/{name}/{i}/{field}"])
    assert set(outcomes) == {"goal", "collision"}  # the recording has both endings


def test_a_batch_is_its_cars_driven_one_by_one():
    scene = get_scene("calibration_1")
    path = plan_path(scene)
    starts = np.array([[4.0, 20.0, 0.0], [4.0, 14.0, 0.3], [4.0, 26.0, -0.2], [30.0, 3.0, -np.pi / 2]])

    def pursue(seen, t):
        return pure_pursuit_wheel(seen.state.pose(), path, 4.0)

    batch = rollout(scene, pursue, 4, starts=starts)
    single = [rollout(scene, pursue, 1, starts=s)[0] for s in starts]
    assert [r.outcome for r in batch] == [r.outcome for r in single]
    assert "collision" in [r.outcome for r in batch] and "goal" in [r.outcome for r in batch]
    for b, s in zip(batch, single, strict=True):
        assert b.steps == s.steps
        np.testing.assert_allclose(b.states, s.states, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.commands, s.commands, rtol=0, atol=1e-9)
    # the car that ended first stopped being recorded at its own end
    assert min(r.steps for r in batch) < max(r.steps for r in batch)


def test_outcomes_time_limit_and_stop():
    scene = get_scene("calibration_1")
    # straight ahead from the start hits the pillar at x = 19 - 3.5
    (crash,) = rollout(scene, lambda seen, t: np.zeros(1))
    assert crash.outcome == "collision" and crash.collided
    assert 15.5 - 4.0 - 3.25 <= crash.poses[-1, 0] <= 15.5 - 3.25 + 0.5
    # full lock drives a circle: never a goal, never a wall -> the time limit ends it
    (circle,) = rollout(scene, lambda seen, t: np.full(1, 540.0), time_limit=3.0)
    assert circle.outcome == "timeout" and circle.steps == 30 and circle.time == pytest.approx(3.0)
    assert circle.commands.shape == (30,) and circle.states.shape == (31, 7)
    # a NaN command stops the car at that step, nothing stepped after it
    (stopped,) = rollout(scene, lambda seen, t: np.array([np.nan if t == 5 else 0.0]))
    assert stopped.outcome == "stopped" and stopped.steps == 5
    with pytest.raises(ConfigError, match="must return 2 wheel commands"):
        rollout(scene, lambda seen, t: np.zeros(3), 2)


def test_images_and_kinematics_are_what_the_controller_saw():
    from mindmeld_lfd.sim.camera import CameraConfig

    scene = get_scene("calibration_1")
    seen_images, seen_kinematics = [], []

    def record(seen, t):
        seen_images.append(seen.image[0].copy())
        seen_kinematics.append(seen.kinematics[0].copy())
        return np.array([100.0 * np.sin(t / 5.0)])

    (run,) = rollout(scene, record, camera=CameraConfig(), time_limit=2.0)
    assert run.images.shape == (21, 32, 64, 3)
    np.testing.assert_array_equal(run.images[:-1], np.stack(seen_images))
    np.testing.assert_array_equal(run.kinematics[:-1], np.stack(seen_kinematics))
