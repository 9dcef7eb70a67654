"""Learning from demonstration: the policy ``pi_n``, BC, DAgger, MIND MELD-DAgger, oracle-DAgger, evaluation.

- :mod:`~mindmeld_lfd.lfd.data`: ``Trajectory``, ``Transition``, ``Transitions`` (the aggregated dataset);
- :mod:`~mindmeld_lfd.lfd.policy`: ``Policy``, ``PolicyConfig`` (CNN over the camera + MLP over kinematics);
- :mod:`~mindmeld_lfd.lfd.labels`: the label sources (teacher, MIND MELD-corrected, oracle);
- :mod:`~mindmeld_lfd.lfd.learners`: ``Learner`` (rounds: collect, extend, update) and the four conditions;
- :mod:`~mindmeld_lfd.lfd.evaluate`: ``evaluate`` policies on a scene, ``Evaluation``.
"""

from mindmeld_lfd.lfd.data import Trajectory, Transition, Transitions
from mindmeld_lfd.lfd.evaluate import Evaluation, evaluate
from mindmeld_lfd.lfd.labels import CorrectedLabels, OracleLabels, TeacherLabels, optimal_labels, teacher_labels
from mindmeld_lfd.lfd.learners import (
    Corrections,
    Demonstrations,
    Learner,
    LearnerConfig,
    RoundRecord,
    bc,
    copy_policy,
    dagger,
    demonstrate,
    demonstration_transitions,
    initial_policy,
    kept_steps,
    mindmeld_dagger,
    oracle_dagger,
)
from mindmeld_lfd.lfd.policy import Policy, PolicyConfig

__all__ = [
    "Trajectory",
    "Transition",
    "Transitions",
    "Evaluation",
    "evaluate",
    "CorrectedLabels",
    "OracleLabels",
    "TeacherLabels",
    "optimal_labels",
    "teacher_labels",
    "Corrections",
    "Demonstrations",
    "Learner",
    "LearnerConfig",
    "RoundRecord",
    "bc",
    "copy_policy",
    "dagger",
    "demonstrate",
    "demonstration_transitions",
    "initial_policy",
    "kept_steps",
    "mindmeld_dagger",
    "oracle_dagger",
    "Policy",
    "PolicyConfig",
]
