"""What the task-set tests share: the rollout arrays a task set must keep bit for bit."""

ROLLOUT_ARRAYS = (
    "step",
    "time",
    "pose",
    "speed",
    "acceleration",
    "yaw_rate",
    "wheel",
    "command",
    "optimal_label",
    "final_pose",
)
