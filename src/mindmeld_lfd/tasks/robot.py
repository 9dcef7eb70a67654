"""The Wizard-of-Oz robot of the calibration tasks: a perturbed pure-pursuit driver.

The robot follows the scene's grid shortest path (:func:`reference_path`) by pure
pursuit (:func:`pure_pursuit_command`) with one of the perturbations of
:data:`mindmeld_lfd.tasks.calibration.BEHAVIOURS`, drawn by :func:`draw_parameters`,
and :func:`simulate_rollout` drives it until goal, collision or time limit. Pure
functions of the scene, the parameters and the configuration; which draws make a
calibration task is decided in :mod:`mindmeld_lfd.tasks.calibration`.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from mindmeld_lfd.errors import PlanningError
from mindmeld_lfd.sim.car import CarConfig, footprint_centers, initial_state, step, wrap_angle
from mindmeld_lfd.sim.procedural import grid_shortest_path
from mindmeld_lfd.sim.scene import Scene
from mindmeld_lfd.tasks.rollout import Rollout

if TYPE_CHECKING:
    from mindmeld_lfd.tasks.calibration import CalibrationConfig


def reference_path(scene: Scene, clearance: float, spacing: float = 0.25) -> np.ndarray:
    """The path the robot follows: the grid shortest path, smoothed and resampled, ``(m, 2)``.

    Cached per (scene, clearance, spacing): four tasks share each scene.

    The 8-connected grid path zig-zags; a moving average (about 4 m wide) removes the
    zig-zag and resampling at ``spacing`` makes arc length proportional to the index.
    The path starts at the scene's start and ends at the ball's centre.
    """
    return _reference_path(scene, float(clearance), float(spacing)).copy()


@functools.lru_cache(maxsize=32)
def _reference_path(scene: Scene, clearance: float, spacing: float) -> np.ndarray:
    grid = grid_shortest_path(scene, clearance)
    if grid is None:
        raise PlanningError(
            f"scene {scene.name!r}: no grid path with clearance {clearance} m; lower CalibrationConfig.path_clearance"
        )
    points = np.vstack([[scene.start.x, scene.start.y], grid, [scene.goal.x, scene.goal.y]])
    points = _resample(points, spacing)
    half = int(round(2.0 / spacing))
    padded = np.vstack([np.repeat(points[:1], half, axis=0), points, np.repeat(points[-1:], half, axis=0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    smooth = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    smooth[0], smooth[-1] = points[0], points[-1]
    return _resample(smooth, spacing)


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    points, arc = points[keep], np.concatenate([[0.0], np.cumsum(seg[seg > 1e-9])])
    samples = np.linspace(0.0, arc[-1], max(int(np.ceil(arc[-1] / spacing)) + 1, 2))
    return np.stack([np.interp(samples, arc, points[:, 0]), np.interp(samples, arc, points[:, 1])], axis=1)


def pure_pursuit_command(pose: np.ndarray, target: np.ndarray, car: CarConfig) -> float:
    """Wheel degrees that steer the rear axle on the arc through ``target`` (pure pursuit).

    ``delta = atan(2 L sin(alpha) / l_d)``, alpha the bearing of the target in the car
    frame and ``l_d`` its distance; the wheel is ``delta`` times the steering ratio.
    """
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    distance = max(float(np.hypot(dx, dy)), 1e-6)
    alpha = float(wrap_angle(np.arctan2(dy, dx) - pose[2]))
    delta = np.arctan2(2.0 * car.wheelbase * np.sin(alpha), distance)
    return float(np.degrees(delta) * car.steering_ratio)


def lookahead_point(
    path: np.ndarray, pose: np.ndarray, progress: int, lookahead: float, spacing: float
) -> tuple[np.ndarray, int]:
    """The path point ``lookahead`` m beyond the path point nearest ``pose`` (searched from ``progress`` on),
    and the index of that nearest point."""
    # Search forward only (within about 6 m) so that a bend that passes near an
    # earlier part of the path never sends the robot back.
    window = path[progress : progress + int(6.0 / spacing) + 1]
    nearest = progress + int(np.argmin(np.hypot(window[:, 0] - pose[0], window[:, 1] - pose[1])))
    target = min(nearest + int(round(lookahead / spacing)), len(path) - 1)
    return path[target], nearest


def draw_parameters(behaviour: str, rng: np.random.Generator, scene: Scene, lookahead: float) -> dict:
    """One seeded draw of a behaviour's perturbation parameters (plain floats, JSON-able).

    Every behaviour has a steering gain, a look-ahead, and smooth steering noise
    (an Ornstein-Uhlenbeck process, ``noise_deg`` stationary std, 1 s time constant)
    so that no two rollouts look alike; on top of that:

    - ``wrong_way``: steering mirrored (``-command``) from ``mirror_start`` for ``mirror_duration`` s;
    - ``drifts_wide``: ``gain`` well below 1;
    - ``turns_late``: the robot acts on what it saw ``delay`` s ago;
    - ``heads_for_obstacle``: from ``switch_time`` on it pursues the centre of obstacle ``obstacle``.
    """
    params = {
        "gain": float(rng.uniform(0.9, 1.1)),
        "lookahead": float(lookahead * rng.uniform(0.8, 1.2)),
        "noise_deg": float(rng.uniform(5.0, 25.0)),
        "noise_seed": int(rng.integers(2**31)),
        "mirror_start": 0.0,
        "mirror_duration": 0.0,
        "delay": 0.0,
        "switch_time": -1.0,
        "obstacle": -1,
    }
    if behaviour == "wrong_way":
        params.update(mirror_start=float(rng.uniform(0.5, 6.0)), mirror_duration=float(rng.uniform(1.5, 5.0)))
    elif behaviour == "drifts_wide":
        params.update(gain=float(rng.uniform(0.15, 0.6)))
    elif behaviour == "turns_late":
        params.update(delay=float(rng.uniform(0.6, 2.0)))
    elif behaviour == "heads_for_obstacle":
        n_obstacles = len(scene.circles) + len(scene.boxes)
        params.update(switch_time=float(rng.uniform(1.0, 10.0)), obstacle=int(rng.integers(n_obstacles)))
    return params


def obstacle_center(scene: Scene, index: int) -> np.ndarray:
    """Centre ``(x, y)`` of obstacle ``index`` of a scene: its circles first, then its boxes."""
    if index < len(scene.circles):
        c = scene.circles[index]
        return np.array([c.x, c.y])
    b = scene.boxes[index - len(scene.circles)]
    return np.array([(b.x_min + b.x_max) / 2.0, (b.y_min + b.y_max) / 2.0])


def simulate_rollout(
    scene: Scene, path: np.ndarray, params: dict, config: CalibrationConfig, spacing: float = 0.25
) -> tuple[Rollout, str]:
    """Drive the scripted robot with ``params`` until goal, collision or ``max_duration``.

    Returns the rollout (optimal labels still NaN) and its outcome. Pure and deterministic.
    """
    car = config.car_config()
    dt = car.dt
    max_steps = int(round(config.max_duration / dt))
    delay_steps = int(round(params["delay"] / dt))
    noise_rng = np.random.default_rng(params["noise_seed"])
    decay = np.exp(-dt / 1.0)
    noise = 0.0
    state = initial_state(scene.start.as_array(), speed=config.speed, config=car)
    rows: list[tuple] = []
    reach = car.circumscribed_radius + 1e-6
    goal_reach = scene.goal.radius + scene.goal.reach_margin + reach
    seen: list[np.ndarray] = []  # poses the robot has observed, for the reaction delay
    progress = 0
    outcome = "timeout"
    for t in range(max_steps):
        pose = state.pose()[0]
        seen.append(pose)
        observed = seen[max(len(seen) - 1 - delay_steps, 0)]
        target, progress = lookahead_point(path, observed, progress, params["lookahead"], spacing)
        time = t * dt
        if params["switch_time"] >= 0 and time >= params["switch_time"]:
            target = obstacle_center(scene, int(params["obstacle"]))
        command = params["gain"] * pure_pursuit_command(observed, target, car)
        if params["mirror_start"] <= time < params["mirror_start"] + params["mirror_duration"]:
            command = -command
        noise = decay * noise + np.sqrt(1.0 - decay**2) * params["noise_deg"] * noise_rng.standard_normal()
        command = float(np.clip(command + noise, -540.0, 540.0))
        rows.append((t, time, *pose, state.speed[0], state.acceleration[0], state.yaw_rate[0], state.wheel[0], command))
        state = step(state, np.array([command]), config=car)
        final = state.pose()
        # The exact body tests are the costly part of a step; skip them while the circle
        # around the body is clear of every obstacle, wall and the ball's reach (conservative).
        center = footprint_centers(final, car)[0]
        if scene.signed_distance(center) <= reach and scene.collides(final, car)[0]:
            outcome = "collision"
            break
        if (
            np.hypot(center[0] - scene.goal.x, center[1] - scene.goal.y) <= goal_reach
            and scene.goal_reached(final, car)[0]
        ):
            outcome = "goal"
            break
    table = np.array(rows, dtype=float)
    rollout = Rollout(
        dt=dt,
        step=table[:, 0].astype(np.int64),
        time=table[:, 1],
        pose=table[:, 2:5].copy(),
        speed=table[:, 5].copy(),
        acceleration=table[:, 6].copy(),
        yaw_rate=table[:, 7].copy(),
        wheel=table[:, 8].copy(),
        command=table[:, 9].copy(),
        optimal_label=np.full(len(table), np.nan),
        final_pose=state.pose()[0].copy(),
    )
    return rollout, outcome
