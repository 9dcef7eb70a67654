"""Kinematic bicycle car, vectorized over a batch of cars.

Conventions (DESIGN.md): the steering *wheel* angle is in degrees in
[-540, 540], positive turns left (counter-clockwise). The wheel maps to the
front-wheel angle ``delta`` through the steering ratio (540 / 15 = 36 degrees at
full lock). The pose ``(x, y, heading)`` is the centre of the rear axle, heading
in radians counter-clockwise from +x, so that a constant front-wheel angle
drives a circle of radius ``L / tan(delta)`` exactly.

Integration: each control step ``dt`` is split into ``substeps``; in each
sub-step the wheel moves toward the command within the steering-rate limit, the
speed follows the throttle (or is held at the cruising speed), and the pose is
advanced along the exact arc of constant curvature. A batch of one is the same
code as a batch of many.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mindmeld_lfd.errors import ConfigError, require_positive

WHEEL_LIMIT_DEG = 540.0
"""Steering wheel range of the papers' Xbox wheel: [-540, 540] degrees."""


def first_outside_wheel_range(values, missing_ok: bool = False) -> int | None:
    """The index of the first of ``values`` that is not wheel degrees in ``[-WHEEL_LIMIT_DEG, WHEEL_LIMIT_DEG]``
    (NaN counts as in range when ``missing_ok``: no label given), or None when every one is."""
    values = np.asarray(values, dtype=float)
    inside = (values >= -WHEEL_LIMIT_DEG) & (values <= WHEEL_LIMIT_DEG)
    bad = ~(inside | np.isnan(values)) if missing_ok else ~inside
    return int(np.flatnonzero(bad)[0]) if bad.any() else None


def wheel_to_action(wheel_deg):
    """Wheel degrees -> normalized action in [-1, 1] (the one place this is converted)."""
    return np.asarray(wheel_deg, dtype=float) / WHEEL_LIMIT_DEG


def action_to_wheel(action):
    """Normalized action in [-1, 1] -> wheel degrees (inverse of :func:`wheel_to_action`)."""
    return np.asarray(action, dtype=float) * WHEEL_LIMIT_DEG


@dataclass(frozen=True)
class CarConfig:
    """Physical parameters of the car. Lengths in m, angles in degrees, time in s."""

    wheelbase: float = 2.5
    """L, distance between the axles."""
    length: float = 4.0
    """Body length (footprint)."""
    width: float = 1.8
    """Body width (footprint)."""
    rear_overhang: float = 0.75
    """Body extends this far behind the rear axle."""
    steering_ratio: float = 15.0
    """Steering wheel degrees per front-wheel degree."""
    max_front_wheel_deg: float = 36.0
    """Front-wheel lock; 540 / 15 = 36, so the whole wheel range is usable."""
    max_wheel_rate_deg: float = 900.0
    """Steering-rate limit of the wheel, degrees per second (a brisk human hand)."""
    cruise_speed: float = 4.0
    """Constant speed in m/s when no throttle is given (the papers fix the throttle)."""
    max_speed: float = 8.0
    max_acceleration: float = 3.0
    """m/s^2 at full throttle or brake."""
    dt: float = 0.1
    """Control step in seconds."""
    substeps: int = 4

    def __post_init__(self) -> None:
        require_positive(
            self,
            "wheelbase",
            "length",
            "width",
            "steering_ratio",
            "max_front_wheel_deg",
            "max_wheel_rate_deg",
            "max_speed",
            "max_acceleration",
            "dt",
        )
        if self.substeps < 1:
            raise ConfigError(f"CarConfig.substeps must be >= 1, got {self.substeps!r}")
        if not 0 <= self.cruise_speed <= self.max_speed:
            raise ConfigError(
                f"CarConfig.cruise_speed must be in [0, max_speed={self.max_speed}], got {self.cruise_speed!r}"
            )

    @property
    def min_turning_radius(self) -> float:
        """Radius of the tightest circle (rear axle), L / tan(delta_max), in m."""
        return self.wheelbase / np.tan(np.radians(self.max_front_wheel_deg))

    @property
    def footprint_center_offset(self) -> float:
        """Distance from the rear axle forward to the centre of the body rectangle."""
        return self.length / 2.0 - self.rear_overhang

    @property
    def circumscribed_radius(self) -> float:
        """Radius of the circle around the body rectangle, centred on the body centre."""
        return float(np.hypot(self.length / 2.0, self.width / 2.0))

    def with_overrides(self, **overrides) -> CarConfig:
        return replace(self, **overrides)


def front_wheel_angle(wheel_deg, config: CarConfig = CarConfig()):
    """Front-wheel angle delta in radians for a steering wheel angle in degrees."""
    delta_deg = np.clip(
        np.asarray(wheel_deg, dtype=float) / config.steering_ratio,
        -config.max_front_wheel_deg,
        config.max_front_wheel_deg,
    )
    return np.radians(delta_deg)


@dataclass(frozen=True)
class CarState:
    """State of a batch of ``n`` cars; every field has shape ``(n,)``.

    ``wheel`` is the actual steering wheel position (degrees), which lags the
    command through the steering-rate limit. ``acceleration`` is longitudinal
    (m/s^2) and ``yaw_rate`` is d(heading)/dt (rad/s), both over the last step.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    wheel: np.ndarray
    acceleration: np.ndarray
    yaw_rate: np.ndarray

    @property
    def size(self) -> int:
        return int(self.x.shape[0])

    def pose(self) -> np.ndarray:
        """Poses as an ``(n, 3)`` array of ``[x, y, heading]``."""
        return np.stack([self.x, self.y, self.heading], axis=-1)

    def kinematics(self) -> np.ndarray:
        """``(n, 6)`` float32 ``[x, y, heading, speed, acceleration, yaw_rate]`` (the env's observation)."""
        return np.stack([self.x, self.y, self.heading, self.speed, self.acceleration, self.yaw_rate], axis=-1).astype(
            np.float32
        )

    def select(self, index) -> CarState:
        """The cars at ``index`` (an int, slice or mask), still as a batch."""
        index = np.atleast_1d(np.arange(self.size)[index])
        return CarState(*(getattr(self, f)[index] for f in _FIELDS))


_FIELDS = ("x", "y", "heading", "speed", "wheel", "acceleration", "yaw_rate")


def initial_state(poses, speed=None, wheel=0.0, config: CarConfig = CarConfig()) -> CarState:
    """Cars at rest-free start: ``poses`` is ``(n, 3)`` or ``(3,)``; speed defaults to cruising."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    if poses.shape[-1] != 3:
        raise ConfigError(f"poses must have 3 columns [x, y, heading], got shape {poses.shape}")
    n = poses.shape[0]
    speed = np.broadcast_to(np.asarray(config.cruise_speed if speed is None else speed, dtype=float), (n,)).copy()
    wheel = np.broadcast_to(np.asarray(wheel, dtype=float), (n,)).copy()
    zeros = np.zeros(n)
    return CarState(
        poses[:, 0].copy(),
        poses[:, 1].copy(),
        poses[:, 2].copy(),
        speed,
        np.clip(wheel, -WHEEL_LIMIT_DEG, WHEEL_LIMIT_DEG),
        zeros,
        zeros.copy(),
    )


def wrap_angle(angle):
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def step(state: CarState, wheel_command, throttle=None, config: CarConfig = CarConfig()) -> CarState:
    """Advance a batch of cars by one control step ``config.dt``.

    ``wheel_command``: steering wheel command in degrees, shape ``(n,)`` or scalar,
    clipped to [-540, 540]. ``throttle``: ``None`` holds the cruising speed;
    otherwise values in [-1, 1] scale ``max_acceleration`` (negative brakes, the
    car never reverses).
    """
    n = state.size
    command = np.clip(np.broadcast_to(np.asarray(wheel_command, dtype=float), (n,)), -WHEEL_LIMIT_DEG, WHEEL_LIMIT_DEG)
    h = config.dt / config.substeps
    max_wheel_change = config.max_wheel_rate_deg * h
    if throttle is None:
        accel = (config.cruise_speed - state.speed) / config.dt  # reach cruise within one step
        accel = np.clip(accel, -config.max_acceleration, config.max_acceleration)
    else:
        accel = np.clip(np.broadcast_to(np.asarray(throttle, dtype=float), (n,)), -1.0, 1.0) * config.max_acceleration

    # The wheel and speed recurrences are cheap and sequential; the arcs are then evaluated for
    # all sub-steps at once ((substeps, n) arrays, accumulated in order so the result equals the
    # sub-step loop exactly), which keeps a batch of one fast.
    wheels, speeds = [], [state.speed]
    wheel, speed = state.wheel, state.speed
    for _ in range(config.substeps):
        wheel = wheel + np.minimum(np.maximum(command - wheel, -max_wheel_change), max_wheel_change)
        speed = np.minimum(np.maximum(speed + accel * h, 0.0), config.max_speed)
        wheels.append(wheel)
        speeds.append(speed)
    speeds = np.stack(speeds)
    distance = 0.5 * (speeds[:-1] + speeds[1:]) * h  # (substeps, n)
    curvature = np.tan(front_wheel_angle(np.stack(wheels), config)) / config.wheelbase
    turn = curvature * distance
    headings = np.cumsum(np.concatenate([state.heading[None], turn]), axis=0)  # heading before/after each
    sin_h, cos_h = np.sin(headings), np.cos(headings)
    straight = np.abs(turn) < 1e-9
    safe_curvature = np.where(straight, 1.0, curvature)
    # Exact arc of constant curvature; the straight-line limit where it vanishes.
    dx = np.where(straight, distance * cos_h[:-1], (sin_h[1:] - sin_h[:-1]) / safe_curvature)
    dy = np.where(straight, distance * sin_h[:-1], (cos_h[:-1] - cos_h[1:]) / safe_curvature)
    x = np.cumsum(np.concatenate([state.x[None], dx]), axis=0)[-1]
    y = np.cumsum(np.concatenate([state.y[None], dy]), axis=0)[-1]
    total_turn = np.cumsum(np.concatenate([np.zeros((1, n)), turn]), axis=0)[-1]
    return CarState(
        x, y, wrap_angle(headings[-1]), speed, wheel, (speed - state.speed) / config.dt, total_turn / config.dt
    )


def footprint_corners(poses, config: CarConfig = CarConfig()) -> np.ndarray:
    """Corners of the body rectangle, ``(n, 4, 2)``, counter-clockwise from rear-right."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    rear, front = -config.rear_overhang, config.length - config.rear_overhang
    half = config.width / 2.0
    local = np.array([[rear, -half], [front, -half], [front, half], [rear, half]])
    xs = poses[:, None, 0] + local[None, :, 0] * c[:, None] - local[None, :, 1] * s[:, None]
    ys = poses[:, None, 1] + local[None, :, 0] * s[:, None] + local[None, :, 1] * c[:, None]
    return np.stack([xs, ys], axis=-1)


def footprint_centers(poses, config: CarConfig = CarConfig()) -> np.ndarray:
    """Centre of the body rectangle for each pose, ``(n, 2)``."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    off = config.footprint_center_offset
    return np.stack([poses[:, 0] + off * np.cos(poses[:, 2]), poses[:, 1] + off * np.sin(poses[:, 2])], axis=-1)
