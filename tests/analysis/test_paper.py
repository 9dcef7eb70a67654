"""The "Paper vs this run" and Table I cells on hand-made evaluations: nothing read past the data, and why not."""

from __future__ import annotations

import pandas as pd
import pytest

from mindmeld_lfd.analysis.distance import distance_anova, distance_summary
from mindmeld_lfd.analysis.paper import goal_probabilities, paper_rows, table_one
from mindmeld_lfd.analysis.repeated import TooFewParticipants
from mindmeld_lfd.analysis.survival import goal_curves, probability_at
from mindmeld_lfd.errors import AnalysisError


def _trials(outcomes: dict, distance: float = 38.57) -> pd.DataFrame:
    """(participant, condition) -> goal per iteration 1, 2, ...: the evaluation rows the report reads."""
    rows = [
        (participant, condition, iteration, bool(goal), distance)
        for (participant, condition), goals in outcomes.items()
        for iteration, goal in enumerate(goals, start=1)
    ]
    return pd.DataFrame(rows, columns=["participant", "condition", "iteration", "goal_reached", "final_distance"])


ONE_ITERATION = {("p1", c): [0] for c in ("mindmeld", "dagger", "bc")}


def test_past_the_last_iteration_the_goal_probability_is_not_observed():
    curves = goal_curves(_trials(ONE_ITERATION))
    assert probability_at(curves, 1, "mindmeld", 1) == 0.0  # observed: nobody reached the goal at iteration 1
    assert pd.isna(probability_at(curves, 1, "mindmeld", 7))  # was 0.0, carried past the data
    readings = goal_probabilities(curves)
    assert [(e["condition"], e["iteration"], e["probability"], e["observed_to"]) for e in readings] == [
        ("mindmeld", 7, None, 1),
        ("mindmeld", 9, None, 1),
        ("dagger", 9, None, 1),
        ("bc", 9, None, 1),
    ]
    assert {e["this_run"] for e in readings} == {"- (not observed: the study ran 1 iteration)"}
    rows = {r[0]: r[2] for r in paper_rows({"curves": curves})}
    assert rows["P(goal once) of MIND MELD after iteration 7"] == "- (not observed: the study ran 1 iteration)"
    assert not any("0.0 %" in cell for cell in rows.values())


def test_within_the_data_the_probability_is_read_and_a_shorter_condition_is_named():
    # mindmeld reached the goal at iteration 2 and was followed to 9: P(once by 7) = 1 is observed, not carried
    outcomes = {("p1", "mindmeld"): [0, 1, 0, 0, 0, 0, 0, 0, 0], ("p1", "dagger"): [0] * 9, ("p1", "bc"): [0] * 5}
    readings = {(e["condition"], e["k"]): e for e in goal_probabilities(goal_curves(_trials(outcomes)))}
    assert readings["mindmeld", 1]["probability"] == 1.0 and readings["mindmeld", 1]["this_run"] == "100.0 %"
    assert readings["dagger", 3]["probability"] == 0.0 and readings["dagger", 3]["this_run"] == "0.0 %"
    assert readings["bc", 3]["probability"] is None and readings["bc", 3]["observed_to"] == 5
    assert readings["bc", 3]["this_run"] == "- (not observed: bc ran to iteration 5)"


def test_table_one_says_too_few_participants_not_no_data():
    trials = _trials(ONE_ITERATION)
    with pytest.raises(TooFewParticipants) as refused:
        distance_anova(trials)
    assert (refused.value.have, refused.value.need) == (1, 4)
    _, rows = table_one(refused.value, {})
    distance = next(r for r in rows if r[0] == "distance")
    assert distance[1:4] == ["too few participants (1; the test needs 4)"] * 3
    workload = next(r for r in rows if r[0] == "workload")
    assert workload[1:4] == ["no data"] * 3  # no answers at all: no data is the truth
    _, rows = table_one(AnalysisError("something else"), {})
    assert next(r for r in rows if r[0] == "distance")[1] == "could not run (see What could not run)"


def test_one_participant_has_no_sd_and_the_cell_says_so():
    rows = {r[0]: r[2] for r in paper_rows({"distance_summary": distance_summary(_trials(ONE_ITERATION))})}
    assert rows["mean final distance, mindmeld"] == "M = 38.6, SD = -"


def test_a_family_of_correlations_that_could_not_run_is_not_a_dash():
    h4 = pd.DataFrame(
        {
            "test": ["H4 DTW measure ~ advantage"] * 2,
            "groups": ["over_under ~ advantage", "delay ~ advantage"],
            "statistic": [float("nan")] * 2,
            "df": [float("nan")] * 2,
            "p": [float("nan")] * 2,
            "effect_size_name": [""] * 2,
        }
    )
    rows = {r[0]: r[2] for r in paper_rows({"h4": h4})}
    assert rows["H4 delay ~ MIND MELD's advantage over DAgger"] == "could not run"
