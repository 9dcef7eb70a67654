"""The batch core of the environment: ``n`` cars driving in one scene, stepped together with numpy.

:class:`DriveToBallBatch` advances every car by the car model, checks contacts with
the scene, renders the front cameras and computes the reward; the gymnasium
environment (:class:`mindmeld_lfd.sim.env.DriveToBallEnv`) is this batch with
``n = 1``, and the closed-loop rollout (:mod:`mindmeld_lfd.sim.rollout`) drives it
with ``n`` cars, so the single env and the batch are one code path.

Reward (for RL users; learning from demonstration ignores it)::

    r_t = progress_weight * (d_{t-1} - d_t)           # metres gained toward the ball's surface
          + goal_bonus          if the ball is reached at t
          - collision_penalty   if the car hit an obstacle or a wall at t

An episode terminates on goal or collision and is truncated when its time
reaches the time limit (the scene's unless overridden). Cars of a batch that
have terminated stay where they are and earn nothing until reset.

A start pose must be finite and inside the scene's arena (a heading outside
[-pi, pi] is wrapped into it); anything else is a :class:`ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.camera import CameraConfig, CameraRenderer
from mindmeld_lfd.sim.car import CarConfig, CarState, initial_state, step, wrap_angle
from mindmeld_lfd.sim.scene import Pose, Scene


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the progress reward (see the module docstring)."""

    progress_weight: float = 1.0
    goal_bonus: float = 10.0
    collision_penalty: float = 10.0


@dataclass(frozen=True)
class BatchStep:
    """One step of a batch of ``n`` cars; every array has ``n`` rows."""

    image: np.ndarray | None
    """``(n, H, W, 3)`` uint8 front camera images (``None`` when the batch has no camera)."""
    kinematics: np.ndarray
    """``(n, 6)`` float32 ``[x, y, heading, speed, acceleration, yaw_rate]``."""
    reward: np.ndarray
    terminated: np.ndarray
    """Cars that terminated at this step (at reset: cars that start in a collision or at the ball)."""
    truncated: np.ndarray
    """Cars not terminated whose time has reached the time limit."""
    collision: np.ndarray
    goal_reached: np.ndarray
    distance_to_goal: np.ndarray


def _start_pose(value) -> np.ndarray:
    """``[x, y, heading]`` (or ``(n, 3)``) as floats, checked finite, a heading outside [-pi, pi] wrapped into
    it (pi itself, calibration_3's start, is kept: a recorded drive must not change)."""
    try:
        pose = value.as_array() if isinstance(value, Pose) else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        pose = None
    if pose is None or pose.shape[-1:] != (3,):
        raise ConfigError(f"start_pose must be [x, y, heading] (or a Pose), got {value!r}")
    bad = ~np.isfinite(pose).all(axis=-1).reshape(-1)
    if bad.any():
        which = pose.reshape(-1, 3)[int(np.flatnonzero(bad)[0])].tolist()
        raise ConfigError(f"a start pose must be finite [x, y, heading] (metres, metres, radians), got {which}")
    heading = pose[..., 2]
    outside = ~((heading >= -np.pi) & (heading <= np.pi))
    if outside.any():  # headings already in range are kept bit for bit
        pose = pose.copy()
        pose[..., 2] = np.where(outside, wrap_angle(heading), heading)
    return pose


class DriveToBallBatch:
    """``n`` cars driving in one scene, stepped together (the env's core).

    ``camera=None`` skips rendering (kinematics-only rollouts). ``reset`` puts
    every car at ``poses`` (default: the scene's start pose).
    """

    def __init__(
        self,
        scene: Scene,
        n: int = 1,
        car: CarConfig = CarConfig(),
        camera: CameraConfig | None = CameraConfig(),
        reward: RewardConfig = RewardConfig(),
        time_limit: float | None = None,
    ) -> None:
        if n < 1:
            raise ConfigError(f"a batch needs at least one car, got n={n!r}")
        self.scene, self.n, self.car, self.reward_config = scene, int(n), car, reward
        self.camera_config = camera
        self.camera = None if camera is None else CameraRenderer(scene, camera, car)
        self.time_limit = float(scene.time_limit if time_limit is None else time_limit)
        if not self.time_limit > 0:
            raise ConfigError(f"time_limit must be > 0 seconds, got {time_limit!r}")
        self.reset()

    def reset(self, poses=None, speed=None, wheel=0.0) -> BatchStep:
        poses = self.scene.start.as_array() if poses is None else _start_pose(poses)
        poses = np.broadcast_to(np.atleast_2d(poses), (self.n, 3))
        w, h = self.scene.width, self.scene.height
        outside = ~((poses[:, 0] >= 0) & (poses[:, 0] <= w) & (poses[:, 1] >= 0) & (poses[:, 1] <= h))
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise ConfigError(
                f"a start pose must be inside the arena [0, {w:g}] x [0, {h:g}] m of scene "
                f"{self.scene.name!r}, got [x, y, heading] = {poses[i].tolist()}"
            )
        self.state: CarState = initial_state(poses, speed=speed, wheel=wheel, config=self.car)
        self.steps = 0
        contacts = self.scene.contacts(self.state.pose(), self.car)
        self.distance = contacts.distance_to_goal
        self.done = contacts.collision | contacts.goal_reached
        zeros = np.zeros(self.n)
        false = np.zeros(self.n, dtype=bool)
        return BatchStep(
            self._images(),
            self.state.kinematics(),
            zeros,
            self.done.copy(),
            false,
            contacts.collision,
            contacts.goal_reached,
            contacts.distance_to_goal,
        )

    @property
    def time(self) -> float:
        """Seconds since reset."""
        return self.steps * self.car.dt

    def _images(self):
        return None if self.camera is None else self.camera.render(self.state.pose())

    def step(self, wheel_command, throttle=None) -> BatchStep:
        """Advance every car by ``car.dt`` with wheel commands in degrees ``(n,)`` (or a scalar)."""
        moved = step(self.state, wheel_command, throttle, self.car)
        active = ~self.done
        if not active.all():  # finished cars stay put
            moved = CarState(
                *(
                    np.where(active, getattr(moved, f), getattr(self.state, f))
                    for f in ("x", "y", "heading", "speed", "wheel")
                ),
                np.where(active, moved.acceleration, 0.0),
                np.where(active, moved.yaw_rate, 0.0),
            )
        self.state = moved
        self.steps += 1
        contacts = self.scene.contacts(moved.pose(), self.car)
        rc = self.reward_config
        reward = (
            rc.progress_weight * (self.distance - contacts.distance_to_goal)
            + rc.goal_bonus * contacts.goal_reached
            - rc.collision_penalty * contacts.collision
        )
        reward = np.where(active, reward, 0.0)
        self.distance = contacts.distance_to_goal
        terminated = contacts.collision | contacts.goal_reached
        self.done = self.done | terminated
        truncated = ~self.done & (self.time >= self.time_limit - 1e-9)
        return BatchStep(
            self._images(),
            moved.kinematics(),
            reward,
            terminated & active,
            truncated,
            contacts.collision,
            contacts.goal_reached,
            contacts.distance_to_goal,
        )
