"""The one closed-loop rollout: ``n`` cars of a :class:`DriveToBallBatch` driven by a controller.

Every closed-loop driver of the package (a learned policy, a teacher driving,
the oracle, the scripted robot) is a *controller* handed to :func:`rollout`:
at each control step ``t`` it is shown a :class:`ControlInput` (the exact car
states, the learner's observation -- camera image and kinematics -- and which
cars still drive) and answers wheel commands in degrees ``(n,)``. Stepping,
collision, goal and time limit are decided here and only here:

- a car's episode ends at the first step whose pose collides with an obstacle or
  wall (``"collision"``, checked first), else reaches the ball (``"goal"``);
- the batch stops when the time limit (the scene's unless given) is reached
  (``"timeout"`` for every car still driving);
- a NaN command stops that car where it is (``"stopped"``: the controller could
  not answer, e.g. the planner failed).

Each car gets a frozen :class:`CarTrajectory` of ``T`` commands and ``T + 1``
states (the start included), ``T`` its own number of steps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.batch import DriveToBallBatch
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import CarConfig, CarState
from mindmeld_lfd.sim.scene import Scene

OUTCOMES = ("goal", "collision", "timeout", "stopped")
"""How a car's rollout ends (see the module docstring)."""

STATE_FIELDS = ("x", "y", "heading", "speed", "wheel", "acceleration", "yaw_rate")
"""Columns of :attr:`CarTrajectory.states`: m, m, rad, m/s, wheel degrees, m/s^2, rad/s."""


@dataclass(frozen=True)
class ControlInput:
    """What a controller is shown at control step ``t`` (every array has ``n`` rows)."""

    t: int
    time: float
    """Seconds since the start, ``t * dt``."""
    state: CarState
    """The exact (float64) state of every car, the actual wheel included."""
    kinematics: np.ndarray
    """``(n, 6)`` float32 ``[x, y, heading, speed, acceleration, yaw_rate]``: the learner's observation."""
    image: np.ndarray | None
    """``(n, H, W, 3)`` uint8 front camera images, ``None`` when the rollout has no camera."""
    active: np.ndarray
    """``(n,)`` bool: the cars still driving (commands for the others are ignored)."""
    previous_command: np.ndarray
    """``(n,)`` each car's command at ``t - 1`` (0 at the start)."""


Controller = Callable[[ControlInput, int], np.ndarray]
"""``controller(control_input, t) -> wheel commands in degrees (n,)``."""


@dataclass(frozen=True, eq=False)
class CarTrajectory:
    """One car's closed-loop rollout: ``T`` commands, ``T + 1`` states (start to end)."""

    scene: str
    dt: float
    states: np.ndarray
    """``(T + 1, 7)`` float64 car states, columns :data:`STATE_FIELDS`."""
    commands: np.ndarray
    """``(T,)`` the wheel commands, degrees, after clipping to [-540, 540]."""
    distance_to_goal: np.ndarray
    """``(T + 1,)`` the body's distance to the ball's surface, m."""
    images: np.ndarray | None
    """``(T + 1, H, W, 3)`` uint8 front camera images, or ``None``."""
    outcome: str
    """One of :data:`OUTCOMES`."""

    @property
    def steps(self) -> int:
        """``T``, the number of control steps driven."""
        return int(self.commands.shape[0])

    @property
    def time(self) -> float:
        """Seconds driven, ``T * dt``."""
        return round(self.steps * self.dt, 9)

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.steps + 1) * self.dt

    @property
    def poses(self) -> np.ndarray:
        """``(T + 1, 3)`` rear-axle ``[x, y, heading]``."""
        return self.states[:, :3]

    @property
    def speeds(self) -> np.ndarray:
        return self.states[:, 3]

    @property
    def wheels(self) -> np.ndarray:
        """``(T + 1,)`` the actual wheel position, degrees (it lags the command)."""
        return self.states[:, 4]

    @property
    def kinematics(self) -> np.ndarray:
        """``(T + 1, 6)`` float32 the learner's kinematics observation (as the env gives it)."""
        s = self.states
        return np.stack([s[:, 0], s[:, 1], s[:, 2], s[:, 3], s[:, 5], s[:, 6]], axis=-1).astype(np.float32)

    @property
    def final_distance(self) -> float:
        """Distance from the body to the ball's surface at the end, m (as the env measures it)."""
        return float(self.distance_to_goal[-1])

    @property
    def goal_reached(self) -> bool:
        return self.outcome == "goal"

    @property
    def collided(self) -> bool:
        return self.outcome == "collision"


def _state_rows(state: CarState) -> np.ndarray:
    return np.stack([getattr(state, f) for f in STATE_FIELDS], axis=-1).astype(float)


def rollout(
    scene: Scene,
    controller: Controller,
    n: int = 1,
    *,
    car: CarConfig = CarConfig(),
    camera: CameraConfig | None = None,
    time_limit: float | None = None,
    starts=None,
    keep_images: bool = True,
) -> list[CarTrajectory]:
    """Drive ``n`` cars in ``scene`` with ``controller`` until each reaches the ball, collides, is stopped
    or the time limit passes; one :class:`CarTrajectory` per car.

    ``starts``: ``(n, 3)`` or ``(3,)`` start poses (default: the scene's start). ``camera``: render the
    front camera for the controller (``None``: kinematics only, faster); ``keep_images`` keeps them in
    the trajectories. Deterministic given a deterministic controller.
    """
    batch = DriveToBallBatch(scene, n, car, camera, time_limit=time_limit)
    first = batch.reset(starts)
    states = [_state_rows(batch.state)]
    distances = [first.distance_to_goal.copy()]
    keep = camera is not None and keep_images
    images = [first.image] if keep else None
    commands: list[np.ndarray] = []
    outcome = np.full(n, "", dtype=object)
    outcome[first.collision] = "collision"
    outcome[first.goal_reached & ~first.collision] = "goal"
    ended = np.where(batch.done, 0, -1)  # the step count at which each car ended; -1 while driving
    observation, previous, t = first, np.zeros(n), 0
    while (ended < 0).any():
        active = ended < 0
        command = np.asarray(
            controller(
                ControlInput(t, batch.time, batch.state, observation.kinematics, observation.image, active, previous),
                t,
            ),
            dtype=float,
        )
        if command.shape != (n,):
            raise ConfigError(f"a controller must return {n} wheel commands (degrees), got shape {command.shape}")
        stopped = active & np.isnan(command)
        if stopped.any():
            outcome[stopped] = "stopped"
            ended[stopped] = t
            batch.done = batch.done | stopped
            active = active & ~stopped
            if not active.any():
                break
        command = np.clip(np.where(active, command, 0.0), -540.0, 540.0)
        observation = batch.step(command)
        t += 1
        commands.append(command)
        states.append(_state_rows(batch.state))
        distances.append(observation.distance_to_goal.copy())
        if keep:
            images.append(observation.image)
        collided = active & observation.collision
        reached = active & observation.goal_reached & ~observation.collision
        timed_out = active & observation.truncated
        outcome[collided], outcome[reached], outcome[timed_out] = "collision", "goal", "timeout"
        ended[collided | reached | timed_out] = t
        previous = np.where(active, command, previous)
    states_a, distances_a = np.stack(states), np.stack(distances)
    commands_a = np.stack(commands) if commands else np.zeros((0, n))
    images_a = np.stack(images) if keep else None
    return [
        CarTrajectory(
            scene=scene.name,
            dt=car.dt,
            states=states_a[: ended[i] + 1, i].copy(),
            commands=commands_a[: ended[i], i].copy(),
            distance_to_goal=distances_a[: ended[i] + 1, i].copy(),
            images=None if images_a is None else images_a[: ended[i] + 1, i].copy(),
            outcome=str(outcome[i]),
        )
        for i in range(n)
    ]
