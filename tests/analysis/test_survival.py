"""Goal events of Fig. 4 on hand-made evaluations: the k-th goal's iteration, censoring, and a pair without events."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mindmeld_lfd.analysis.survival import goal_events, logrank_tests


def _trials(outcomes: dict) -> pd.DataFrame:
    rows = [
        (participant, condition, iteration, goal)
        for (participant, condition), goals in outcomes.items()
        for iteration, goal in enumerate(goals, start=1)
    ]
    return pd.DataFrame(rows, columns=["participant", "condition", "iteration", "goal_reached"])


def test_kth_goal_is_the_event_and_an_agent_short_of_k_goals_is_censored_at_its_last_iteration():
    trials = _trials({("p1", "mindmeld"): [0, 1, 0, 1, 1], ("p1", "bc"): [0, 0, 1, 0, 0]})
    for k, expected in ((1, {"mindmeld": (2, 1), "bc": (3, 1)}), (2, {"mindmeld": (4, 1), "bc": (5, 0)})):
        events = goal_events(trials, k).set_index("condition")
        for condition, (duration, event) in expected.items():
            assert (events.loc[condition, "duration"], events.loc[condition, "event"]) == (duration, event)


def test_a_pair_without_any_event_is_a_note_not_a_p_value():
    durations = np.array([3, 5, 5, 5, 5, 5], float)
    events = np.array([1, 0, 0, 0, 0, 0])
    groups = np.array(["mindmeld", "mindmeld", "dagger", "dagger", "bc", "bc"], dtype=object)
    frame = logrank_tests(durations, events, groups).set_index("groups")
    assert np.isnan(frame.loc["dagger vs bc", "p"]) and "could not run: no events" in frame.loc["dagger vs bc", "note"]
    assert np.isnan(frame.loc["dagger vs bc", "df"])  # a test that did not run has no degrees of freedom either
    assert np.isfinite(frame.loc["mindmeld vs dagger", "p"]) and np.isfinite(frame.loc["mindmeld vs dagger vs bc", "p"])
