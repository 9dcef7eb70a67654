"""A scripted driver: pure pursuit along the grid shortest path, for demos and smoke tests.

Not the ground-truth expert (that is ``expert/``: RRT* and MPC); this is the
simplest car that drives a scene end to end through the one rollout function
(:func:`mindmeld_lfd.sim.rollout.rollout`, the gymnasium env's batch core), so the demo can show a whole rollout: the top-down and
camera views and the trajectory.

Pure pursuit (Coulter 1992): steer the rear axle onto the circle through a
look-ahead point on the path, ``delta = atan(2 L sin(alpha) / l_d)``, where
``alpha`` is the bearing of the look-ahead point and ``l_d`` its distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mindmeld_lfd.errors import PlanningError
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import WHEEL_LIMIT_DEG, CarConfig
from mindmeld_lfd.sim.procedural import grid_shortest_path
from mindmeld_lfd.sim.rollout import rollout
from mindmeld_lfd.sim.scene import Scene

DEFAULT_CLEARANCES = (3.4, 3.0, 2.6, 2.2, 1.9)
"""Clearances (m, from the path to any obstacle) tried in turn: the widest that has a path wins."""


def plan_path(scene: Scene, clearances=DEFAULT_CLEARANCES, resolution: float = 0.5, spacing: float = 0.5) -> np.ndarray:
    """A smoothed path ``(k, 2)`` from the start to the ball: the grid shortest path with the widest
    clearance that has one, averaged over a 2 m window and resampled every ``spacing`` m."""
    for clearance in clearances:
        cells = grid_shortest_path(scene, clearance, resolution)
        if cells is not None:
            break
    else:
        raise PlanningError(
            f"no grid path from start to goal in scene {scene.name!r} with clearance "
            f">= {min(clearances)} m; the scene is not drivable"
        )
    points = np.vstack([[scene.start.x, scene.start.y], cells, [scene.goal.x, scene.goal.y]])
    window = 5
    padded = np.vstack([np.repeat(points[:1], window // 2, 0), points, np.repeat(points[-1:], window // 2, 0)])
    kernel = np.ones(window) / window
    smooth = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    seg = np.hypot(*np.diff(smooth, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.arange(0.0, along[-1], spacing)
    return np.stack([np.interp(at, along, smooth[:, 0]), np.interp(at, along, smooth[:, 1])], axis=1)


def pure_pursuit_wheel(poses, path, lookahead: float = 4.0, car: CarConfig = CarConfig()) -> np.ndarray:
    """Steering wheel commands (degrees, ``(n,)``) that pursue the point ``lookahead`` m along ``path``.

    The look-ahead point is measured along the path from the path point nearest to each car's rear axle.
    """
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    path = np.asarray(path, dtype=float)
    d = np.hypot(path[None, :, 0] - poses[:, None, 0], path[None, :, 1] - poses[:, None, 1])
    nearest = d.argmin(axis=1)
    seg = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    target = np.searchsorted(seg, seg[nearest] + lookahead).clip(max=len(path) - 1)
    tx, ty = path[target, 0] - poses[:, 0], path[target, 1] - poses[:, 1]
    alpha = np.arctan2(ty, tx) - poses[:, 2]
    distance = np.maximum(np.hypot(tx, ty), 1e-6)
    delta = np.arctan2(2.0 * car.wheelbase * np.sin(alpha), distance)
    return np.clip(np.degrees(delta) * car.steering_ratio, -WHEEL_LIMIT_DEG, WHEEL_LIMIT_DEG)


@dataclass(frozen=True)
class ScriptedRun:
    """One scripted rollout. ``poses``/``times``/``wheel`` have ``T + 1`` rows (start included)."""

    scene: Scene
    path: np.ndarray
    """``(k, 2)`` the followed path."""
    poses: np.ndarray
    """``(T + 1, 3)`` rear-axle poses."""
    times: np.ndarray
    wheel: np.ndarray
    """``(T + 1,)`` actual steering wheel angle, degrees."""
    commands: np.ndarray
    """``(T,)`` wheel commands, degrees."""
    images: np.ndarray | None
    """``(T + 1, H, W, 3)`` front camera images, or ``None`` when not recorded."""
    distance_to_goal: np.ndarray
    outcome: str
    """``"goal"``, ``"collision"`` or ``"timeout"``."""

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def drive_scripted(
    scene: Scene,
    car: CarConfig = CarConfig(),
    camera: CameraConfig | None = CameraConfig(),
    lookahead: float = 4.0,
    time_limit: float | None = None,
    path=None,
) -> ScriptedRun:
    """Drive a pure-pursuit car along :func:`plan_path` (or ``path``) until goal, collision or time limit.

    Deterministic: no randomness is involved. ``camera=None`` records no images (faster).
    """
    path = plan_path(scene) if path is None else np.asarray(path, dtype=float)
    (run,) = rollout(
        scene,
        lambda seen, t: pure_pursuit_wheel(seen.state.pose(), path, lookahead, car),
        1,
        car=car,
        camera=camera,
        time_limit=time_limit,
    )
    return ScriptedRun(
        scene, path, run.poses, run.times, run.wheels, run.commands, run.images, run.distance_to_goal, run.outcome
    )


def scene_picture(
    scene: Scene,
    pixels_per_meter: float = 12.0,
    car: CarConfig = CarConfig(),
    camera: CameraConfig = CameraConfig(),
    at_fraction: float = 0.7,
) -> np.ndarray:
    """A captioned picture of a scene, ``(H, W, 3)`` uint8: the scripted drive seen from above
    (planned path dashed, driven trajectory solid, the car at ``at_fraction`` of the drive with its
    camera's field of view) beside what the front camera sees at that moment (upscaled)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from mindmeld_lfd.sim.render import render_top_down

    run = drive_scripted(scene, car, camera)
    k = int(round(at_fraction * (len(run.poses) - 1)))
    top = render_top_down(
        scene,
        run.poses[k],
        wheel_deg=run.wheel[k],
        path=run.path,
        trajectory=run.poses[: k + 1],
        pixels_per_meter=pixels_per_meter,
        car=car,
        camera=camera,
    )
    view = run.images[k]
    dpi = 100
    cam_w = top.shape[1] * 1.05
    fig = Figure(figsize=((top.shape[1] + cam_w + 90) / dpi, (top.shape[0] + 70) / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    total_w = top.shape[1] + cam_w + 90
    total_h = top.shape[0] + 70
    ax_top = fig.add_axes((20 / total_w, 20 / total_h, top.shape[1] / total_w, top.shape[0] / total_h))
    ax_top.imshow(top, interpolation="nearest")
    ax_top.set_axis_off()
    ax_top.set_title(
        f"{scene.name}: {scene.description}\nscripted drive, t = {run.times[k]:.1f} s "
        f"of {run.duration:.1f} s ({run.outcome})",
        fontsize=10,
        loc="left",
    )
    cam_h = cam_w * view.shape[0] / view.shape[1]
    ax_cam = fig.add_axes(
        ((top.shape[1] + 70) / total_w, (20 + (top.shape[0] - cam_h) / 2) / total_h, cam_w / total_w, cam_h / total_h)
    )
    ax_cam.imshow(view, interpolation="nearest")
    ax_cam.set_axis_off()
    ax_cam.set_title(
        f"front camera, {view.shape[1]} x {view.shape[0]} px, {camera.fov_deg:g}° field of view",
        fontsize=10,
        loc="left",
    )
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
