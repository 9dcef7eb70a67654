"""DTW-based measures of a teacher's style: over/under-correction and delay/anticipation.

MIND MELD Sec. V-D and Reciprocal MIND MELD Sec. III-A: a person's tendencies are
measured by dynamic time warping between their labels and the optimal labels.
Pure functions over arrays; see :mod:`mindmeld_lfd.style.measures` for the formulas of one rollout and
:mod:`mindmeld_lfd.style.participants` for a person's and a dataset's.
"""

from mindmeld_lfd.style.dtw import WarpingPath, warping_path
from mindmeld_lfd.style.measures import StyleMeasureConfig, TaskStyle, measure_task, measure_task_multi
from mindmeld_lfd.style.participants import ParticipantStyle, aggregate_tasks, measure_dataset, weighted_median

__all__ = [
    "WarpingPath",
    "warping_path",
    "ParticipantStyle",
    "StyleMeasureConfig",
    "TaskStyle",
    "aggregate_tasks",
    "measure_dataset",
    "measure_task",
    "measure_task_multi",
    "weighted_median",
]
