"""Where a round's labels come from: the teacher, MIND MELD's correction of the teacher, or the oracle.

A label source answers ``labels(trajectory, name, seed) -> (labels, raw_labels)`` for the ``T`` acting
states of a rollout, in wheel degrees:

- :class:`TeacherLabels` (DAgger): the teacher is shown the rollout tick by tick through the teacher
  interface (an episode in ``live`` mode: the robot moved as it went; each observation carries the robot's
  own command) and its answers are the labels ``a_t``;
- :class:`CorrectedLabels` (MIND MELD-DAgger): another source's labels mapped to ``a_t + d_hat_t`` by
  :meth:`mindmeld_lfd.meld.MindMeld.correct` with the teacher's embedding ``w^(p)``;
- :class:`OracleLabels` (oracle-DAgger, the upper bound): the optimal labels ``o_t`` along the rollout.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.sim.rollout import CarTrajectory
from mindmeld_lfd.sim.scene import Scene
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher


class LabelSource(Protocol):
    def labels(self, trajectory: CarTrajectory, name: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(labels, raw_labels)`` ``(T,)`` each, wheel degrees, at the rollout's acting states."""


def teacher_labels(teacher: Teacher, scene: Scene, trajectory: CarTrajectory, name: str, seed: int) -> np.ndarray:
    """The teacher's label at each of the rollout's ``T`` acting states, asked through the teacher interface."""
    t_steps = trajectory.steps
    teacher.begin_episode(Episode(name=name, scene=scene, dt=trajectory.dt, mode="live", seed=seed))
    labels = np.empty(t_steps)
    states, commands = trajectory.states, trajectory.commands
    for t in range(t_steps):
        labels[t] = teacher.act(
            Observation(
                step=t,
                time=t * trajectory.dt,
                pose=(float(states[t, 0]), float(states[t, 1]), float(states[t, 2])),
                speed=float(states[t, 3]),
                wheel=float(states[t, 4]),
                wheel_command=float(commands[t]),
            )
        )
    teacher.end_episode()
    return np.clip(labels, -540.0, 540.0)


class TeacherLabels:
    """The teacher's corrective labels on the robot's rollout (DAgger)."""

    def __init__(self, teacher: Teacher, scene: Scene):
        self.teacher, self.scene = teacher, scene

    def labels(self, trajectory: CarTrajectory, name: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
        a = teacher_labels(self.teacher, self.scene, trajectory, name, seed)
        return a, a


class CorrectedLabels:
    """``a_t + d_hat_t``: ``source``'s labels corrected by a fitted MIND MELD with embedding ``w``.

    ``gate``: a fitted :class:`~mindmeld_lfd.meld.gating.CorrectionGate`; the labels are then
    ``a_t + g_t d_hat_t``, falling back toward ``a_t`` off the calibration distribution (None: the paper's
    plain correction)."""

    def __init__(self, source: LabelSource, model, embedding, gate=None):
        if getattr(model, "k_", 1) != 1:
            raise ModelError(f"the MIND MELD model corrects k = {model.k_} labels; the wheel is k = 1")
        self.source, self.model, self.embedding, self.gate = source, model, embedding, gate

    def labels(self, trajectory: CarTrajectory, name: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
        _, raw = self.source.labels(trajectory, name, seed)
        if len(raw) == 0:
            return raw, raw
        states = self.states(trajectory)
        if self.gate is not None:
            return self.gate.correct(self.model, raw[:, None], self.embedding, states)[:, 0], raw
        return self.model.correct(raw[:, None], self.embedding, states)[:, 0], raw

    def states(self, trajectory: CarTrajectory) -> np.ndarray | None:
        """The model's state features along the rollout's acting states (None when it uses none)."""
        states = None
        if self.model.state_columns_:
            s = trajectory.states[: trajectory.steps]
            columns = {
                "state_x": s[:, 0],
                "state_y": s[:, 1],
                "state_heading": s[:, 2],
                "state_speed": s[:, 3],
                "state_wheel": s[:, 4],
                "state_command": trajectory.commands,
            }
            missing = [c for c in self.model.state_columns_ if c not in columns]
            if missing:
                raise ModelError(f"the MIND MELD model uses state feature {missing[0]!r}, which a rollout lacks")
            states = np.stack([columns[c] for c in self.model.state_columns_], axis=1)
        return states


class OracleLabels:
    """The optimal labels ``o_t`` along the rollout (``oracle.rollout_labels``): oracle-DAgger."""

    def __init__(self, oracle):
        self.oracle = oracle

    def labels(self, trajectory: CarTrajectory, name: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
        o = optimal_labels(self.oracle, trajectory)
        return o, o


def optimal_labels(oracle, trajectory: CarTrajectory) -> np.ndarray:
    """``o_t`` at the rollout's ``T`` acting states, with the hysteresis of one rollout."""
    t = trajectory.steps
    if t == 0:
        return np.zeros(0)
    s = trajectory.states[:t]
    return np.asarray(oracle.rollout_labels(s[:, :3], s[:, 3], s[:, 4]), dtype=float)
