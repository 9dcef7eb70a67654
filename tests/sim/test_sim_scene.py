"""Scenes: collision, goal and distance on hand-made cases; the procedural generator."""

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError, UnknownSceneError
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.procedural import generate_scene, grid_path_exists
from mindmeld_lfd.sim.scene import (
    NAMED_SCENES,
    BoxObstacle,
    CircleObstacle,
    Goal,
    Pose,
    Scene,
    get_scene,
)

CAR = CarConfig()  # body: 0.75 m behind the rear axle, 3.25 m ahead, 0.9 m to each side


def _scene(**kw):
    base = dict(name="hand", width=40.0, height=40.0, start=Pose(5, 20, 0), goal=Goal(35.0, 20.0))
    base.update(kw)
    return Scene(**base)


def test_circle_collision_at_the_front_bumper():
    scene = _scene(circles=(CircleObstacle(20.0, 20.0, 1.0),))
    # Heading east, the bumper is at x + 3.25: touching when x + 3.25 >= 19.
    assert not scene.collides([15.70, 20.0, 0.0], CAR)[0]
    assert scene.collides([15.80, 20.0, 0.0], CAR)[0]
    # Beside the circle: the side of the body is 0.9 m from the centre line.
    assert not scene.collides([19.0, 21.95, 0.0], CAR)[0]
    assert scene.collides([19.0, 21.85, 0.0], CAR)[0]


def test_box_collision_face_and_corner_cases():
    scene = _scene(boxes=(BoxObstacle(20.0, 10.0, 22.0, 30.0),))
    assert not scene.collides([16.70, 20.0, 0.0], CAR)[0]
    assert scene.collides([16.80, 20.0, 0.0], CAR)[0]
    # Heading 45 degrees: the front-right corner leads, at x + 3.25 cos 45 + 0.9 sin 45 = x + 2.934.
    assert not scene.collides([17.00, 20.0, np.pi / 4], CAR)[0]
    assert scene.collides([17.12, 20.0, np.pi / 4], CAR)[0]


@pytest.mark.parametrize("side_offset, hit", [(0.85, True), (0.95, False)])
def test_a_box_corner_into_the_side_of_a_rotated_car(side_offset, hit):
    # No corner of the car is in the box: only the separating axes of the car's own sides decide.
    heading = np.pi / 4
    c, s = np.cos(heading), np.sin(heading)
    centre = np.array([20.0, 20.0]) + CAR.footprint_center_offset * np.array([c, s])
    corner = centre + 0.5 * np.array([c, s]) + side_offset * np.array([-s, c])
    box = BoxObstacle(corner[0] - 0.4, corner[1], corner[0], corner[1] + 0.4)
    scene = _scene(boxes=(box,))
    assert bool(scene.collides([20.0, 20.0, heading], CAR)[0]) is hit


def test_walls():
    scene = _scene()
    assert not scene.collides([5.0, 20.0, 0.0], CAR)[0]
    assert scene.collides([0.5, 20.0, 0.0], CAR)[0]  # the rear overhang (0.75 m) is past x = 0
    assert not scene.collides([0.8, 20.0, 0.0], CAR)[0]
    assert scene.collides([20.0, 0.85, 0.0], CAR)[0]  # the side (0.9 m) is past y = 0
    assert scene.collides([36.8, 20.0, 0.0], CAR)[0]  # the bumper passes x = 40


def test_goal_reached_and_distance():
    scene = _scene()  # ball radius 1.5 at (35, 20), reach margin 0.5
    # Body centre is 1.25 m ahead of the rear axle; the bumper 3.25 m.
    assert scene.distance_to_goal([20.0, 20.0, 0.0], CAR)[0] == pytest.approx(35 - 21.25 - 1.5)
    assert not scene.goal_reached([29.7, 20.0, 0.0], CAR)[0]  # bumper at 32.95: 0.55 m from the ball
    assert scene.goal_reached([29.8, 20.0, 0.0], CAR)[0]  # 0.45 m: within the margin
    assert scene.distance_to_goal([34.0, 20.0, 0.0], CAR)[0] == 0.0  # never negative


def test_contacts_equal_the_separate_queries():
    scene = get_scene("test_1")
    poses = np.random.default_rng(1).uniform([0, 0, -3], [40, 40, 3], (2000, 3))
    c = scene.contacts(poses, CAR)
    np.testing.assert_array_equal(c.collision, scene.collides(poses, CAR))
    np.testing.assert_array_equal(c.goal_reached, scene.goal_reached(poses, CAR))
    np.testing.assert_allclose(c.distance_to_goal, scene.distance_to_goal(poses, CAR))
    assert 0.2 < c.collision.mean() < 0.9  # the cases are not all one kind


def test_named_scenes_start_free_and_have_a_path():
    assert len([n for n in NAMED_SCENES if n.startswith("calibration_")]) >= 4
    for scene in NAMED_SCENES.values():
        assert not scene.collides(scene.start.as_array(), CAR)[0], scene.name
        assert grid_path_exists(scene, CAR.width / 2 + 1.0), scene.name
    assert len(get_scene("test_1").circles) + len(get_scene("test_1").boxes) >= 5


def test_unknown_scene_names_the_known_ones():
    with pytest.raises(UnknownSceneError, match="calibration_1"):
        get_scene("calibration_9")


@pytest.mark.parametrize("difficulty", [0.0, 0.5, 1.0])
def test_generator_scenes_are_solvable_and_reproducible(difficulty):
    for seed in range(3):
        a, b = generate_scene(seed, difficulty), generate_scene(seed, difficulty)
        assert a == b
        assert grid_path_exists(a, CAR.width / 2 + 1.3)
        assert not a.collides(a.start.as_array(), CAR)[0]
        assert len(a.circles) + len(a.boxes) == int(round(2 + 10 * difficulty))
    assert generate_scene(0, difficulty) != generate_scene(1, difficulty)


def test_generator_rejects_a_bad_difficulty():
    with pytest.raises(ConfigError, match="difficulty"):
        generate_scene(0, 1.5)
