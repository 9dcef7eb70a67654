"""The oracle's fast prediction gives the labels of the step-by-step one, bit for bit.

``data/oracle_reference.npz`` holds the label options (cheapest local minima of J: command, cost) that the oracle
computed before its prediction was vectorised over time and its lookups cut at a prediction's first contact (see
``data/record_oracle_reference.py``): on the 16 calibration rollouts of seed 0 (1,866 states) and on 400 states of
robot and teacher rollouts on ``test_1`` from a simulated study, 100 of them nearest the ball.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mindmeld_lfd.expert.horizon import HorizonConfig, predict
from mindmeld_lfd.expert.oracle import LabelOracle, OracleConfig
from mindmeld_lfd.expert.prediction import (
    WHOLE_BELOW,
    arrival_margin,
    arrival_time,
    body_clearance,
    crossing_time,
    disc_clearance,
    drive,
    may_arrive,
)
from mindmeld_lfd.expert.two_segments import second_segment
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.scene import CALIBRATION_SCENES, BoxObstacle, Goal, Pose, Scene, get_scene

REFERENCE = np.load(Path(__file__).parent / "data" / "oracle_reference.npz", allow_pickle=False)


def assert_reference(found, expected):
    """The stored reference within 1e-9 deg / m (NaN where it is NaN): float rounding differs between numpy
    releases (numpy 2.4.6 moved one of 2688 values by 1.4e-14), a changed oracle by far more."""
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-9, equal_nan=True)


@pytest.fixture(scope="module")
def test_1_oracle():
    return LabelOracle(get_scene("test_1"), persist=False)


def test_calibration_rollouts_get_the_reference_options():
    states, scenes = REFERENCE["calibration_states"], REFERENCE["calibration_scenes"]
    expected = REFERENCE["calibration_options"]
    assert len(states) == 1866
    for name in CALIBRATION_SCENES:
        rows = scenes == name
        found = LabelOracle(get_scene(name), persist=False).options(states[rows, :3], states[rows, 3], states[rows, 4])
        assert_reference(found, expected[rows])


def test_test_1_rollout_states_get_the_reference_options_in_a_batch_and_one_by_one(test_1_oracle):
    states, expected = REFERENCE["test_1_states"], REFERENCE["test_1_options"]
    batched = test_1_oracle.options(states[:, :3], states[:, 3], states[:, 4])  # looked up block by block
    assert_reference(batched, expected)
    alone = LabelOracle(get_scene("test_1"), persist=False)
    for i in range(300, 340):  # near the ball, one at a time: each looked up whole (below WHOLE_BELOW)
        assert_reference(alone.options(states[i : i + 1, :3], states[i, 3], states[i, 4]), expected[[i]])


def test_test_1_states_with_the_wheel_unknown_get_the_reference_options():
    states, expected = REFERENCE["test_1_unknown_states"], REFERENCE["test_1_unknown_options"]
    oracle = LabelOracle(get_scene("test_1"), persist=False)
    assert_reference(oracle.options(states[:, :3], states[:, 3]), expected)
    for i in range(0, 100, 10):  # as a synthetic teacher asks: one state, no wheel
        assert_reference(oracle.options(states[i : i + 1, :3], states[i, 3]), expected[[i]])


@pytest.mark.parametrize(("index", "horizon"), [(0, {"horizon": 1.7, "switch": 0.3}), (1, {"switch": 2.96})])
def test_other_horizons_get_the_reference_options(index, horizon):
    """Blocks of lookups that do not divide the horizon; a switch that rounds to the horizon (no second segment)."""
    states = REFERENCE["test_1_states"][::4]
    oracle = LabelOracle(get_scene("test_1"), OracleConfig(horizon=HorizonConfig(**horizon)), persist=False)
    found = oracle.options(states[:, :3], states[:, 3], states[:, 4])
    assert_reference(found, REFERENCE[f"other_{index}_options"])


def test_a_drive_continued_where_another_ended_is_one_drive():
    car = CarConfig()
    rng = np.random.default_rng(0)
    x, y, heading = rng.uniform(0.0, 30.0, 50), rng.uniform(0.0, 30.0, 50), rng.uniform(-3.0, 3.0, 50)
    wheel, command = rng.uniform(-540.0, 540.0, 50), rng.uniform(-540.0, 540.0, 50)
    distance = rng.uniform(0.0, 0.5, 50)
    (wx, wy, wh), end = drive(x, y, heading, wheel, command, distance, car, 12)
    (ax, ay, ah), middle = drive(x, y, heading, wheel, command, distance, car, 5)
    (bx, by, bh), after = drive(ax[:, -1], ay[:, -1], ah[:, -1], middle, command, distance, car, 7)
    np.testing.assert_array_equal(np.hstack([ax, bx]), wx)
    np.testing.assert_array_equal(np.hstack([ay, by]), wy)
    np.testing.assert_array_equal(np.hstack([ah, bh]), wh)
    np.testing.assert_array_equal(after, end)
    assert np.abs(end - command).max() == 0.0  # 12 steps of 90 deg reach any command


@pytest.fixture(scope="module")
def test_1_paths(test_1_oracle):
    car = CarConfig()
    states = REFERENCE["test_1_states"][::4]
    commands = np.linspace(-540.0, 540.0, 41)
    return predict(states[:, :3], states[:, 3], states[:, 4], commands, car, 30).reshape(-1, 30, 3), states


def test_body_clearance_is_exact_to_the_first_contact_and_unlooked_after(test_1_oracle, test_1_paths):
    car, field = CarConfig(), test_1_oracle.field_
    paths, _ = test_1_paths
    assert len(paths) * 30 > WHOLE_BELOW  # the block-by-block lookup
    full = disc_clearance(field, paths, car)
    lazy = body_clearance(field, paths, car)
    touches = (full <= 0.0).any(axis=1)
    assert 0.2 < touches.mean() < 0.9
    first = np.where(touches, (full <= 0.0).argmax(axis=1), 29)
    for row in range(len(paths)):
        np.testing.assert_array_equal(lazy[row, : first[row] + 1], full[row, : first[row] + 1])
    assert np.isinf(lazy).any(axis=1)[touches].mean() > 0.5  # lookups after a contact were skipped
    np.testing.assert_array_equal(lazy[~touches], full[~touches])


def test_a_prediction_that_arrives_is_always_one_that_may(test_1_oracle, test_1_paths):
    car, field = CarConfig(), test_1_oracle.field_
    paths, states = test_1_paths
    arrives = arrival_time(field, paths, car, 1.0) < 30.0
    may = np.repeat(may_arrive(field, states[:, :3], states[:, 3], car, 1.0, 30), 41)
    assert arrives.sum() >= 20  # the states nearest the ball
    assert np.all(may[arrives])
    assert 0.0 < may.mean() < 0.9  # and most are too far to


def test_a_second_segment_that_touches_on_the_way_to_the_ball_is_driven_until_it_arrives():
    """Block by block, a second segment stops at its first contact unless it may still arrive; its contact and
    arrival times are those of the whole drive, also for one that clips a post and reaches the ball after it."""
    scene = Scene(
        "post_before_the_ball",
        40.0,
        40.0,
        Pose(5.0, 20.0, 0.0),
        Goal(30.0, 20.0),
        boxes=(BoxObstacle(26.0, 19.5, 26.6, 20.5),),
    )
    car, config = CarConfig(), HorizonConfig()
    field = LabelOracle(scene, persist=False).field_
    rng = np.random.default_rng(1)
    n, steps = 400, 20
    starts = np.column_stack([rng.uniform(20.0, 25.0, n), rng.uniform(18.5, 21.5, n), rng.normal(0.0, 0.15, n)])
    wheel, command = rng.uniform(-60.0, 60.0, n), rng.uniform(-90.0, 90.0, n)
    ds = np.full(n, 0.4)
    first_margin = arrival_margin(field, starts[:, None], car, config.arrival_radius)
    assert n * steps > WHOLE_BELOW  # block by block
    _, body, margin = second_segment(
        field, starts, wheel, command, ds, np.zeros(n, bool), first_margin, car, config, steps
    )
    (x, y, heading), _ = drive(*starts.T, wheel, command, ds, car, steps)
    whole = np.stack([x, y, heading], axis=-1)
    contact = crossing_time(disc_clearance(field, whole, car))
    arrival = crossing_time(np.hstack([first_margin, arrival_margin(field, whole, car, config.arrival_radius)]))
    np.testing.assert_array_equal(crossing_time(body), contact)
    np.testing.assert_array_equal(crossing_time(margin), arrival)
    touch_then_arrive = (contact < steps) & (arrival > contact + 1.0) & (arrival < steps + 1)
    assert touch_then_arrive.sum() >= 10
    assert np.isinf(body).any(axis=1).mean() > 0.3  # most contacts ended the lookups early
