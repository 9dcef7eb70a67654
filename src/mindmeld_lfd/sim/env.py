"""The gymnasium environment ``mindmeld_lfd/DriveToBall-v0``.

The papers' task (MIND MELD Sec. V-A): drive to a large orange ball while
avoiding obstacles; the learner sees a front camera image and the car's
kinematics (position, velocity, acceleration); the action is the steering
wheel, -540 to 540 degrees, here normalized as ``wheel / 540`` in [-1, 1].

:class:`DriveToBallEnv` is the batch core (:class:`mindmeld_lfd.sim.batch.DriveToBallBatch`:
car model, contacts, camera, reward, termination) with ``n = 1`` behind the gymnasium
API: the spaces, the reset options, the checks of an action and the rendering.
The reward and the start pose rules are the batch's (:mod:`mindmeld_lfd.sim.batch`).
"""

from __future__ import annotations

import gymnasium
import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.batch import BatchStep, DriveToBallBatch, RewardConfig
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import WHEEL_LIMIT_DEG, CarConfig, CarState, action_to_wheel
from mindmeld_lfd.sim.procedural import generate_scene
from mindmeld_lfd.sim.scene import NAMED_SCENES, Scene, get_scene

ENV_ID = "mindmeld_lfd/DriveToBall-v0"

_ACTION_TOLERANCE = 1.5
"""Actions up to this magnitude are clipped to [-1, 1]; beyond it they are refused (most likely wheel degrees)."""


def _action(action) -> np.ndarray:
    """The env's action as a ``(1,)`` float array clipped to [-1, 1], or a :class:`ConfigError` that says why not."""
    valid = (
        "an action is one finite number, the steering wheel angle in degrees / 540 in [-1, 1] "
        "(a float32 array of shape (1,) as action_space says, or a scalar)"
    )
    try:
        a = np.asarray(action)
    except (TypeError, ValueError):
        a = np.asarray(None)
    if a.dtype.kind not in "iuf" or a.shape not in ((), (1,)):
        raise ConfigError(f"{valid}; got {action!r}")
    a = a.astype(float).reshape(1)
    if not np.isfinite(a).all():
        raise ConfigError(f"{valid}; got {action!r}, which is not finite")
    if np.abs(a[0]) > _ACTION_TOLERANCE:
        wheel = float(a[0])
        raise ConfigError(
            f"action {wheel!r} is far outside [-1, 1]: {valid}, so a wheel of {wheel:g} degrees is the action "
            f"{wheel / WHEEL_LIMIT_DEG:.4g} (mindmeld_lfd.sim.car.wheel_to_action converts)"
        )
    return np.clip(a, -1.0, 1.0)


def _kinematics_bounds(car: CarConfig):
    """Bounds of ``[x, y, heading, speed, acceleration, yaw_rate]``: loose on position (any arena),
    exact on heading, speed and acceleration, and the tightest turn at top speed on yaw rate."""
    yaw = car.max_speed / car.min_turning_radius * 1.01
    acc = car.max_acceleration * 1.01
    low = np.array([-1e4, -1e4, -np.pi, 0.0, -acc, -yaw], dtype=np.float32)
    high = np.array([1e4, 1e4, np.pi, car.max_speed, acc, yaw], dtype=np.float32)
    return low, high


_OPTION_KEYS = ("scene", "scene_seed", "difficulty", "start_pose", "time_limit", "car", "camera")


class DriveToBallEnv(gymnasium.Env):
    """Drive to the orange ball: ``Dict(image, kinematics)`` observations, wheel / 540 actions.

    Parameters (all also accepted by ``reset(options=...)``, except that the
    observation space is fixed by the constructor: a new camera must keep its image
    size, and a new car must not exceed its car's top speed, acceleration and yaw
    rate; a car of higher limits needs a new env):

    - ``scene``: a named scene (``mindmeld-lfd scene list``), a :class:`Scene`, or
      ``"generated"`` for :func:`generate_scene` with ``scene_seed`` (default: drawn
      from the reset seed) and ``difficulty``.
    - ``car``, ``camera``: :class:`CarConfig`, :class:`CameraConfig`.
    - ``start_pose``: ``[x, y, heading]`` overriding the scene's start.
    - ``time_limit``: seconds, overriding the scene's.
    - ``reward``: :class:`RewardConfig`.

    ``step(action)`` takes one finite number, the wheel angle in degrees / 540: a
    ``(1,)`` array as ``action_space`` says, or a scalar. A value just outside
    [-1, 1] (up to 1.5 in magnitude) is clipped to it; anything else (NaN, inf, a
    larger value, most likely wheel degrees, another shape, a string or ``None``)
    is a :class:`ConfigError`.

    An episode that starts in a collision or at the ball ends at its first step
    (``terminated=True``, reward 0). Stepping on after the end (undefined in
    gymnasium) does no harm: a terminated car stays where it is, earns 0 and every
    further step reports ``terminated=True`` again; after a truncation the car
    drives on and each step is truncated again unless it terminates.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        scene: str | Scene = "calibration_1",
        scene_seed: int | None = None,
        difficulty: float = 0.5,
        car: CarConfig = CarConfig(),
        camera: CameraConfig = CameraConfig(),
        start_pose=None,
        time_limit: float | None = None,
        reward: RewardConfig = RewardConfig(),
    ) -> None:
        gym = gymnasium
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            a_scene = isinstance(render_mode, Scene) or render_mode == "generated" or render_mode in NAMED_SCENES
            shown = f"the Scene {render_mode.name!r}" if isinstance(render_mode, Scene) else repr(render_mode)
            raise ConfigError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {shown}"
                + ("; the first argument is render_mode: give the scene as scene=..." if a_scene else "")
            )
        self.render_mode = render_mode
        self._settings = {
            "scene": scene,
            "scene_seed": scene_seed,
            "difficulty": difficulty,
            "start_pose": start_pose,
            "time_limit": time_limit,
            "car": car,
            "camera": camera,
        }
        self.reward_config = reward
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / car.dt)))
        self.observation_space = gym.spaces.Dict(
            {
                "image": gym.spaces.Box(0, 255, camera.shape, dtype=np.uint8),
                "kinematics": gym.spaces.Box(*_kinematics_bounds(car), dtype=np.float32),
            }
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._batch: DriveToBallBatch | None = None
        self._trajectory: list[np.ndarray] = []

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        settings = dict(self._settings)
        if options:
            unknown = sorted(set(options) - set(_OPTION_KEYS))
            if unknown:
                raise ConfigError(f"unknown reset option(s) {unknown}; known: {', '.join(_OPTION_KEYS)}")
            settings.update(options)
        camera, car = settings["camera"], settings["car"]
        space = self.observation_space["kinematics"]
        low, high = _kinematics_bounds(car)
        if (low < space.low).any() or (high > space.high).any():
            raise ConfigError(
                f"a car given at reset must fit the observation space of the env's car "
                f"(speed <= {space.high[3]:g} m/s, |acceleration| <= {space.high[4]:g} m/s^2, "
                f"|yaw rate| <= {space.high[5]:g} rad/s), got max_speed={car.max_speed!r}, "
                f"max_acceleration={car.max_acceleration!r}, yaw rate up to {high[5]:g} rad/s; "
                f"make a new DriveToBallEnv(car=...) for a car of other limits"
            )
        if camera.shape != self.observation_space["image"].shape:
            raise ConfigError(
                f"a camera given at reset must keep the image shape "
                f"{self.observation_space['image'].shape}, got {camera.shape}"
            )
        scene = self._resolve_scene(settings)
        batch = DriveToBallBatch(scene, 1, car, camera, self.reward_config, settings["time_limit"])
        first = batch.reset(settings["start_pose"])  # None: the scene's start; the batch checks a given one
        self._batch = batch
        self._trajectory = [batch.state.pose()[0]]
        return self._observation(first), self._info(first)

    def step(self, action):
        if self._batch is None:
            raise ConfigError("call reset() before step()")
        out = self._batch.step(action_to_wheel(_action(action)))
        self._trajectory.append(self._batch.state.pose()[0])
        return (
            self._observation(out),
            float(out.reward[0]),
            bool(self._batch.done[0]),  # ended now, at reset, or before: terminated until reset
            bool(out.truncated[0]),
            self._info(out),
        )

    def render(self):
        if self.render_mode != "rgb_array" or self._batch is None:
            return None
        from mindmeld_lfd.sim.render import render_top_down

        b = self._batch
        return render_top_down(
            b.scene, b.state, trajectory=np.array(self._trajectory), car=b.car, camera=b.camera_config
        )

    # ------------------------------------------------------------- helpers
    @property
    def scene(self) -> Scene | None:
        """The scene of the current episode."""
        return None if self._batch is None else self._batch.scene

    @property
    def state(self) -> CarState | None:
        """The car's state (a batch of one)."""
        return None if self._batch is None else self._batch.state

    def _resolve_scene(self, settings) -> Scene:
        scene = settings["scene"]
        if isinstance(scene, Scene):
            return scene
        if scene == "generated":
            seed = settings["scene_seed"]
            if seed is None:
                seed = int(self.np_random.integers(0, 2**31 - 1))
            return generate_scene(int(seed), float(settings["difficulty"]), car=settings["car"])
        if isinstance(scene, str):
            return get_scene(scene)
        raise ConfigError(f"scene must be a scene name, 'generated' or a Scene, got {scene!r}")

    @staticmethod
    def _observation(out: BatchStep) -> dict:
        return {"image": out.image[0], "kinematics": out.kinematics[0]}

    def _info(self, out: BatchStep) -> dict:
        b = self._batch
        return {
            "distance_to_goal": float(out.distance_to_goal[0]),
            "collision": bool(out.collision[0]),
            "goal_reached": bool(out.goal_reached[0]),
            "pose": b.state.pose()[0],
            "wheel": float(b.state.wheel[0]),
            "time": b.time,
            "scene": b.scene.name,
        }
