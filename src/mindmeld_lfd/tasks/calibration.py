"""The calibration task set: 16 Wizard-of-Oz robot rollouts with the optimal label at every step.

MIND MELD (Sec. V-B) learns a teacher's style from *calibration tasks*: pre-recorded
robot rollouts, "representative of successful and unsuccessful trajectories", that a
person watches and corrects, and for which the optimal label ``o_t`` is known at
every step (the paper: RRT* and an MPC controller along its path; here
:class:`mindmeld_lfd.expert.oracle.LabelOracle`, a cost-to-go field and a receding-horizon MPC). The first four are practice tasks,
not used to train MIND MELD (Sec. V-E).

The robot of each rollout is a scripted driver (:mod:`mindmeld_lfd.tasks.robot`):
a pure-pursuit follower of the scene's grid shortest path
(:func:`mindmeld_lfd.sim.procedural.grid_shortest_path`) with one of five perturbations (:data:`BEHAVIOURS`): none (it reaches the ball),
mirrored steering for a while (turns the wrong way), a steering gain too low
(drifts wide), a reaction delay (turns late), or a switch of target to an
obstacle (heads straight for it). Its perturbation parameters are drawn from the
seed; a draw is kept only if the rollout lasts 8-20 s and ends as the plan of
that task asks (goal, collision or timeout), so the same seed always gives the
same 16 rollouts and every seed gives a set with the same mix of outcomes.

Everything here is a pure function of the configuration and the seed, except
the label oracle's disk cache; files are written by :mod:`mindmeld_lfd.tasks.io`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mindmeld_lfd.errors import ConfigError, require_positive
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.scene import CALIBRATION_SCENES, TEST_SCENES, Pose, Scene, get_scene
from mindmeld_lfd.tasks.robot import (  # the scripted robot; re-exported, the names predate its module
    draw_parameters,
    lookahead_point,
    obstacle_center,
    pure_pursuit_command,
    reference_path,
    simulate_rollout,
)
from mindmeld_lfd.tasks.rollout import OUTCOMES, Rollout

__all__ = [
    "BEHAVIOURS",
    "DEFAULT_PLAN",
    "OUTCOMES",
    "Behaviour",
    "CalibrationConfig",
    "CalibrationTask",
    "CalibrationTaskSet",
    "Rollout",
    "TaskPlan",
    "TestTask",
    "build_task_set",
    "default_test_tasks",
    "draw_parameters",
    "generate_rollout",
    "lookahead_point",
    "obstacle_center",
    "pure_pursuit_command",
    "reference_path",
    "simulate_rollout",
    "task_name",
]


# ---------------------------------------------------------------- behaviours
@dataclass(frozen=True)
class Behaviour:
    """A scripted robot behaviour: what the person sees the robot do wrong (or right)."""

    name: str
    description: str


BEHAVIOURS: dict[str, Behaviour] = {
    b.name: b
    for b in (
        Behaviour("reaches_ball", "follows the path around the obstacles and reaches the ball"),
        Behaviour("wrong_way", "turns the wrong way (mirrored steering) for a while"),
        Behaviour("drifts_wide", "steers too little (gain too low) and drifts wide of the path"),
        Behaviour("turns_late", "reacts late (a reaction delay) and turns in after the bend"),
        Behaviour("heads_for_obstacle", "leaves the path and heads straight for an obstacle"),
    )
}


@dataclass(frozen=True)
class TaskPlan:
    """One entry of the calibration plan: a scene, a behaviour and the outcome it must end with."""

    scene: str
    behaviour: str
    outcome: str


def _default_plan() -> tuple[TaskPlan, ...]:
    # Round-robin over the four scenes so that the first four (the practice tasks) show
    # every scene once; each round mixes success and failure.
    c1, c2, c3, c4 = CALIBRATION_SCENES
    return (
        TaskPlan(c1, "reaches_ball", "goal"),
        TaskPlan(c2, "heads_for_obstacle", "collision"),
        TaskPlan(c3, "drifts_wide", "goal"),
        TaskPlan(c4, "turns_late", "collision"),
        TaskPlan(c1, "wrong_way", "collision"),
        TaskPlan(c2, "reaches_ball", "goal"),
        TaskPlan(c3, "turns_late", "collision"),
        TaskPlan(c4, "drifts_wide", "goal"),
        TaskPlan(c1, "turns_late", "goal"),
        TaskPlan(c2, "wrong_way", "collision"),
        TaskPlan(c3, "reaches_ball", "goal"),
        TaskPlan(c4, "heads_for_obstacle", "collision"),
        TaskPlan(c1, "drifts_wide", "goal"),
        TaskPlan(c2, "turns_late", "goal"),
        TaskPlan(c3, "heads_for_obstacle", "collision"),
        TaskPlan(c4, "reaches_ball", "goal"),
    )


DEFAULT_PLAN: tuple[TaskPlan, ...] = _default_plan()


# ---------------------------------------------------------------- configuration
@dataclass(frozen=True)
class CalibrationConfig:
    """How the calibration task set is generated. Saved in ``tasks.json`` beside the rollouts."""

    seed: int = 0
    """Seed of every perturbation draw; the same seed gives bit-identical rollouts."""
    plan: tuple[TaskPlan, ...] = DEFAULT_PLAN
    """Scene, behaviour and required outcome of each task, in order."""
    practice_tasks: int = 4
    """The first this many tasks are practice, kept out of training (MIND MELD Sec. V-E)."""
    speed: float = 3.0
    """m/s. Slower than the car's cruise speed so that a rollout in the 40 m arena lasts
    long enough (8-20 s) for a person to watch it and correct it."""
    min_duration: float = 8.0
    """Shortest accepted rollout, s."""
    max_duration: float = 20.0
    """Longest rollout, s: a rollout still running then ends with outcome ``timeout``."""
    path_clearance: float = 2.6
    """m between the followed grid path and the obstacles (half the car width plus a margin)."""
    lookahead: float = 4.5
    """Pure-pursuit look-ahead distance, m (drawn within +-20 % per rollout)."""
    max_attempts: int = 400
    """Perturbation draws tried per task before giving up with a ConfigError."""

    def __post_init__(self) -> None:
        if not self.plan:
            raise ConfigError("CalibrationConfig.plan is empty; give at least one TaskPlan")
        for i, entry in enumerate(self.plan):
            if entry.behaviour not in BEHAVIOURS:
                raise ConfigError(
                    f"CalibrationConfig.plan[{i}].behaviour {entry.behaviour!r} is unknown; "
                    f"known: {', '.join(BEHAVIOURS)}"
                )
            if entry.outcome not in OUTCOMES:
                raise ConfigError(
                    f"CalibrationConfig.plan[{i}].outcome {entry.outcome!r} is unknown; "
                    f"expected one of {', '.join(OUTCOMES)}"
                )
            get_scene(entry.scene)  # raises UnknownSceneError naming the known scenes
        if not 0 <= self.practice_tasks <= len(self.plan):
            raise ConfigError(
                f"CalibrationConfig.practice_tasks must be in [0, {len(self.plan)}], got {self.practice_tasks!r}"
            )
        if not 0 < self.min_duration <= self.max_duration:
            raise ConfigError(
                f"CalibrationConfig needs 0 < min_duration <= max_duration, got "
                f"{self.min_duration!r} and {self.max_duration!r}"
            )
        require_positive(self, "speed", "path_clearance", "lookahead")
        if self.max_attempts < 1:
            raise ConfigError(f"CalibrationConfig.max_attempts must be >= 1, got {self.max_attempts!r}")

    def car_config(self) -> CarConfig:
        """The car the robot drives: the default car cruising at :attr:`speed`."""
        return CarConfig(cruise_speed=self.speed)


@dataclass(frozen=True, eq=False)
class CalibrationTask:
    """A calibration task: a scene, a scripted robot rollout in it, and its metadata."""

    name: str
    index: int
    scene: Scene
    behaviour: str
    outcome: str
    practice: bool
    parameters: dict
    """The perturbation draw that produced the rollout (plain floats; see :func:`simulate_rollout`)."""
    rollout: Rollout

    @property
    def description(self) -> str:
        return BEHAVIOURS[self.behaviour].description


@dataclass(frozen=True)
class TestTask:
    """A test task for learning from demonstration: a harder scene, where to start, how long."""

    __test__ = False  # not a pytest test class, despite the name

    name: str
    scene_name: str
    start: Pose
    time_limit: float

    @property
    def scene(self) -> Scene:
        return get_scene(self.scene_name)


def default_test_tasks() -> tuple[TestTask, ...]:
    """One test task per named test scene, starting at its start pose, with its time limit."""
    return tuple(TestTask(name, name, get_scene(name).start, get_scene(name).time_limit) for name in TEST_SCENES)


@dataclass(frozen=True, eq=False)
class CalibrationTaskSet:
    """The calibration tasks (in order, practice first) and the test tasks, with their config."""

    config: CalibrationConfig
    oracle_config: object
    """The :class:`~mindmeld_lfd.expert.oracle.OracleConfig` that produced the optimal labels."""
    tasks: tuple[CalibrationTask, ...]
    test_tasks: tuple[TestTask, ...]

    @property
    def practice_tasks(self) -> tuple[CalibrationTask, ...]:
        return tuple(t for t in self.tasks if t.practice)

    @property
    def training_tasks(self) -> tuple[CalibrationTask, ...]:
        """The tasks MIND MELD learns from: every task that is not practice."""
        return tuple(t for t in self.tasks if not t.practice)

    def task(self, name: str) -> CalibrationTask:
        for t in self.tasks:
            if t.name == name:
                return t
        raise ConfigError(f"unknown calibration task {name!r}; known: {', '.join(t.name for t in self.tasks)}")


def task_name(index: int) -> str:
    """``task_01`` .. ``task_16``: zero-padded so that names sort in task order."""
    return f"task_{index + 1:02d}"


def generate_rollout(index: int, config: CalibrationConfig) -> tuple[Rollout, str, dict]:
    """The rollout of task ``index``: the first seeded draw that meets its plan.

    A draw is accepted when the rollout lasts ``min_duration`` to ``max_duration`` s and
    ends with the planned outcome. The draws come from ``default_rng([seed, index])``,
    so each task is reproducible on its own.
    """
    plan = config.plan[index]
    scene = get_scene(plan.scene)
    path = reference_path(scene, config.path_clearance)
    rng = np.random.default_rng([config.seed, index])
    for _ in range(config.max_attempts):
        params = draw_parameters(plan.behaviour, rng, scene, config.lookahead)
        rollout, outcome = simulate_rollout(scene, path, params, config)
        if outcome == plan.outcome and config.min_duration - 1e-9 <= rollout.duration <= config.max_duration + 1e-9:
            return rollout, outcome, params
    raise ConfigError(
        f"task {task_name(index)} ({plan.behaviour} in {plan.scene}): no draw in "
        f"{config.max_attempts} ended with {plan.outcome!r} after {config.min_duration}-"
        f"{config.max_duration} s; change the plan or raise CalibrationConfig.max_attempts"
    )


def build_task_set(
    config: CalibrationConfig = CalibrationConfig(),
    oracle_config=None,
    cache_dir=None,
    progress: Callable[[str], None] | None = None,
) -> CalibrationTaskSet:
    """Generate the calibration task set: the scripted rollouts, then the optimal label at every step.

    The optimal labels come from one :class:`~mindmeld_lfd.expert.oracle.LabelOracle` per
    scene (``oracle_config``, default ``OracleConfig()``; its disk cache in ``cache_dir``),
    batched over every state of that scene's rollouts. ``progress`` is called once per
    generated rollout and once per labelled scene.
    """
    from mindmeld_lfd.expert.oracle import LabelOracle, OracleConfig

    oracle_config = OracleConfig() if oracle_config is None else oracle_config
    drawn = []
    for index in range(len(config.plan)):
        drawn.append(generate_rollout(index, config))
        if progress is not None:
            progress(f"rollout {task_name(index)}")
    labelled = [rollout for rollout, _, _ in drawn]
    for scene_name in dict.fromkeys(p.scene for p in config.plan):
        members = [i for i, p in enumerate(config.plan) if p.scene == scene_name]
        oracle = LabelOracle(get_scene(scene_name), config=oracle_config, cache_dir=cache_dir)
        # All of a scene's states in one batch (the fast path), then each rollout's labels in time
        # order, so that the oracle's hysteresis follows what a person watching it would have seen.
        oracle.options(
            np.concatenate([labelled[i].pose for i in members]),
            np.concatenate([labelled[i].speed for i in members]),
            np.concatenate([labelled[i].wheel for i in members]),
        )
        for i in members:
            rollout = labelled[i]
            labelled[i] = rollout.with_labels(oracle.rollout_labels(rollout.pose, rollout.speed, rollout.wheel))
        oracle.flush()
        if progress is not None:
            progress(f"labels {scene_name}")
    tasks = tuple(
        CalibrationTask(
            name=task_name(i),
            index=i,
            scene=get_scene(plan.scene),
            behaviour=plan.behaviour,
            outcome=outcome,
            practice=i < config.practice_tasks,
            parameters=params,
            rollout=labelled[i],
        )
        for i, (plan, (_, outcome, params)) in enumerate(zip(config.plan, drawn))
    )
    return CalibrationTaskSet(config=config, oracle_config=oracle_config, tasks=tasks, test_tasks=default_test_tasks())
