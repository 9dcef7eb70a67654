"""The Poisson regression of goal counts refuses, in words, a condition whose rate is 0."""

from __future__ import annotations

import pandas as pd
import pytest

from mindmeld_lfd.analysis.counts import goal_count_regression
from mindmeld_lfd.errors import AnalysisError


def _trials(goals: dict) -> pd.DataFrame:
    """condition -> goals of two participants (two evaluations each)."""
    rows = [
        (participant, condition, iteration, iteration <= reached)
        for condition, per in goals.items()
        for participant, reached in zip(("p1", "p2"), per)
        for iteration in (1, 2)
    ]
    return pd.DataFrame(rows, columns=["participant", "condition", "iteration", "goal_reached"])


def _refusal(goals: dict) -> str:
    with pytest.raises(AnalysisError) as refused:
        goal_count_regression(_trials(goals))
    return str(refused.value)


def test_no_condition_reached_the_goal_is_zero_over_zero_not_infinite():
    message = _refusal({"mindmeld": (0, 0), "dagger": (0, 0), "bc": (0, 0)})
    assert message == (
        "no condition reached the goal (0 goals under each of mindmeld, dagger, bc): every rate is 0, so every "
        "rate ratio is 0/0, undefined"
    )
    assert "infinite" not in message and "Poisson regression" not in message  # the report names the test


def test_one_condition_at_zero_gives_ratios_of_zero_or_infinity():
    message = _refusal({"mindmeld": (1, 2), "dagger": (1, 0), "bc": (0, 0)})
    assert message == (
        "condition bc never reached the goal (0 goals): its rate is 0, so each rate ratio of it with mindmeld, dagger "
        "is 0 or infinite, which the model cannot estimate"
    )


def test_two_conditions_at_zero_name_both_cases():
    message = _refusal({"mindmeld": (1, 2), "dagger": (0, 0), "bc": (0, 0)})
    assert message.startswith("conditions dagger, bc never reached the goal (0 goals each)")
    assert "with mindmeld is 0 or infinite" in message and message.endswith("between two of them is 0/0, undefined")
