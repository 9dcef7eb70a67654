"""The teacher interface: what a protocol asks of a teacher at every tick, person or model alike.

A protocol (calibration, DAgger, a live demonstration) opens an :class:`Episode`,
shows the teacher one :class:`Observation` per control step and receives a wheel
angle in degrees (the teacher's label ``a_t``, DESIGN.md units: [-540, 540],
positive = left). It sees nothing else: the same three calls drive a synthetic
teacher (:class:`mindmeld_lfd.teachers.synthetic.SyntheticTeacher`) and a device
adapter reading a person's steering wheel, so a protocol cannot tell them apart.

What a person would see is all an observation holds: the time, the robot's pose
and speed, its wheel position and wheel command, and the scene (through the
episode). The optimal label is *not* in it: a synthetic teacher gets the truth
through a privileged channel handed to it by whoever built it (the simulation
runner), never through the protocol.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.scene import Scene

EPISODE_MODES = ("replay", "live")
"""``replay``: the teacher corrects a pre-recorded robot rollout (a calibration task);
``live``: the robot moves as the episode goes (a DAgger rollout, or the teacher drives)."""


@dataclass(frozen=True)
class Episode:
    """One stretch of teaching: a task in a scene, stepped every ``dt`` seconds."""

    name: str
    """The task's name (a calibration task, ``"demonstration"``, a DAgger round ...)."""
    scene: Scene
    dt: float
    mode: str = "live"
    steps: int | None = None
    """Number of steps when known in advance (a replayed rollout)."""
    seed: int = 0
    """Set by the protocol per episode; a synthetic teacher mixes it into its noise."""

    def __post_init__(self) -> None:
        if self.mode not in EPISODE_MODES:
            raise ConfigError(f"Episode.mode must be one of {EPISODE_MODES}, got {self.mode!r}")
        if not self.dt > 0:
            raise ConfigError(f"Episode.dt must be > 0 seconds, got {self.dt!r}")


@dataclass(frozen=True)
class Observation:
    """What the teacher is shown at one tick of an episode."""

    step: int
    time: float
    """Seconds since the episode began."""
    pose: tuple[float, float, float]
    """The robot's rear-axle ``(x, y, heading)``: m, m, rad CCW from +x."""
    speed: float
    """m/s."""
    wheel: float
    """The robot's actual wheel position, degrees."""
    wheel_command: float
    """What the robot commands at this tick, degrees (its own policy, before correction)."""


class Teacher(abc.ABC):
    """Gives a wheel angle for each observation. Implemented by synthetic teachers and device adapters.

    Call order: ``begin_episode`` once, ``act`` once per tick in step order,
    ``end_episode`` once. ``act`` must answer for every tick it is shown.
    """

    def begin_episode(self, episode: Episode) -> None:  # noqa: B027 - optional hook
        """A new episode starts (a person is told which task comes; a model resets its state)."""

    @abc.abstractmethod
    def act(self, observation: Observation) -> float:
        """The teacher's wheel angle in degrees at this tick."""

    def end_episode(self) -> None:  # noqa: B027 - optional hook
        """The episode is over."""
