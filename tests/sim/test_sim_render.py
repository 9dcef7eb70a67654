"""The top-down view, the side-by-side picture, and the scripted driver."""

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.render import BALL_RGB, CAR_RGB, render_top_down, save_png, side_by_side
from mindmeld_lfd.sim.scene import NAMED_SCENES, get_scene
from mindmeld_lfd.sim.scripted import drive_scripted, plan_path, pure_pursuit_wheel

PPM = 10.0


def _pixel(scene, x, y, margin=1.0):
    """Row, column of world point (x, y) in a top-down image."""
    return int((scene.height + margin - y) * PPM), int((x + margin) * PPM)


def test_ball_car_and_obstacles_where_the_scene_says():
    scene = get_scene("calibration_2")
    img = render_top_down(scene, [10.0, 20.0, 0.0], pixels_per_meter=PPM)
    assert img.shape == ((scene.height + 2) * PPM, (scene.width + 2) * PPM, 3)
    r, c = _pixel(scene, scene.goal.x + 0.5, scene.goal.y - 0.5)  # off the highlight
    assert np.abs(img[r, c].astype(int) - BALL_RGB).max() < 10
    r, c = _pixel(scene, 10.0 + 1.25, 20.0)  # the centre of the body
    assert np.abs(img[r, c].astype(int) - CAR_RGB).max() < 10
    r, c = _pixel(scene, 21.5, 10.0)  # inside the box
    assert img[r, c, 2] > img[r, c, 0] + 10  # slate blue-grey, not floor
    r, c = _pixel(scene, 30.0, 10.0)  # floor
    assert img[r, c].min() > 200


def test_front_wheels_turn_with_the_wheel_angle():
    scene = get_scene("calibration_1")
    straight = render_top_down(scene, [10.0, 10.0, 0.0], wheel_deg=0.0, pixels_per_meter=PPM)
    turned = render_top_down(scene, [10.0, 10.0, 0.0], wheel_deg=540.0, pixels_per_meter=PPM)
    rows, cols = np.nonzero((straight != turned).any(axis=2))
    xs = cols / PPM - 1.0
    assert len(xs) > 0 and xs.min() > 10.0 + 2.5 - 0.6  # only around the front axle


def test_path_and_trajectory_overlays_change_the_picture():
    scene = get_scene("calibration_3")
    base = render_top_down(scene, None, pixels_per_meter=PPM)
    path = plan_path(scene)
    with_path = render_top_down(scene, None, path=path, trajectory=path[:20], pixels_per_meter=PPM)
    assert (base != with_path).any(axis=2).sum() > 500


def test_side_by_side_and_save_png(tmp_path):
    top = np.zeros((420, 420, 3), np.uint8)
    cam = np.full((32, 64, 3), 200, np.uint8)
    both = side_by_side(top, cam)
    assert both.shape[0] == 420 and both.shape[1] > 420 + 64 * 6
    path = save_png(both, tmp_path / "out" / "x.png")
    import matplotlib.image

    back = matplotlib.image.imread(path)
    assert back.shape[:2] == both.shape[:2]
    with pytest.raises(ConfigError, match=".png"):
        save_png(both, tmp_path / "x.jpg")


@pytest.mark.parametrize("name", list(NAMED_SCENES))
def test_the_scripted_car_reaches_the_ball(name):
    run = drive_scripted(NAMED_SCENES[name], camera=None)
    assert run.outcome == "goal"
    assert run.duration < NAMED_SCENES[name].time_limit
    assert run.poses.shape == (len(run.times), 3) and len(run.commands) == len(run.times) - 1


def test_pure_pursuit_steers_toward_the_path():
    path = np.stack([np.linspace(0, 30, 61), np.full(61, 10.0)], axis=1)
    left = pure_pursuit_wheel([[0.0, 8.0, 0.0]], path)  # path is to the left: steer left (+)
    right = pure_pursuit_wheel([[0.0, 12.0, 0.0]], path)
    assert left[0] > 50 and right[0] < -50
    assert pure_pursuit_wheel([[0.0, 10.0, 0.0]], path)[0] == pytest.approx(0.0, abs=1e-9)


def test_render_top_down_refuses_non_finite_and_oversized_pixels_per_meter():
    scene = get_scene("calibration_1")
    for bad in (float("nan"), float("inf"), 0.0, -1.0):
        with pytest.raises(ConfigError, match="pixels_per_meter must be a finite number > 0"):
            render_top_down(scene, None, pixels_per_meter=bad)
    with pytest.raises(ConfigError, match=r"5,000 px a side .* pixels_per_meter <= 119\.04 for this 42 m view"):
        render_top_down(scene, None, pixels_per_meter=1e9)
    from mindmeld_lfd.sim.render import MAX_IMAGE_SIDE, top_down_size

    assert max(top_down_size(scene, 119.04)) == MAX_IMAGE_SIDE  # the largest value named still fits
    with pytest.raises(ConfigError, match="5,006 x 5,006 px"):
        render_top_down(scene, None, pixels_per_meter=119.2)
    assert render_top_down(scene, None, pixels_per_meter=PPM).shape[:2] == top_down_size(scene, PPM) == (420, 420)
