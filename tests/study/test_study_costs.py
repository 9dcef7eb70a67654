"""The cost meter: every second charged to exactly one section (the innermost open), read back per participant."""

import json
import time

import pandas as pd
import pytest

from mindmeld_lfd.study import costs
from mindmeld_lfd.study.costs import SECTIONS, CostMeter, cost_summary, cost_table, participant_costs


def _busy(seconds: float) -> None:
    """Burn ``seconds`` of this thread's CPU (the process's CPU clock also counts other threads, which would let
    it pass ``seconds`` in less wall time than that)."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_nested_sections_are_charged_exclusively_and_add_up_to_the_elapsed_time():
    started = time.perf_counter()
    meter = CostMeter()
    with meter.section("rollouts"):
        time.sleep(0.05)  # wall, almost no CPU
        with meter.section("oracle"):
            _busy(0.12)
        with meter.section("policy_training"):
            time.sleep(0.08)
    time.sleep(0.03)  # outside every section: other
    wall, cpu = meter.totals()
    elapsed = time.perf_counter() - started
    assert sum(wall.values()) == pytest.approx(elapsed, abs=0.01)
    assert wall["rollouts"] == pytest.approx(0.05, abs=0.03)
    assert wall["oracle"] >= 0.12 and cpu["oracle"] == pytest.approx(0.12, abs=0.02)
    assert wall["policy_training"] == pytest.approx(0.08, abs=0.03) and cpu["policy_training"] < 0.03
    assert wall["other"] == pytest.approx(0.03, abs=0.03)
    assert wall["meld"] == wall["store"] == 0.0
    with pytest.raises(ValueError, match="unknown cost section 'nope'"):
        with meter.section("nope"):
            pass


def test_module_sections_charge_only_the_active_meter():
    with costs.section("oracle") as none:  # no meter active: a no-op
        assert none is None
    with costs.metering() as outer:
        with costs.metering() as inner:
            with costs.section("meld"):
                _busy(0.05)
        with costs.section("store"):
            _busy(0.05)
    assert inner.cpu["meld"] == pytest.approx(0.05, abs=0.02) and inner.cpu["store"] == 0.0
    assert outer.cpu["store"] == pytest.approx(0.05, abs=0.02) and outer.cpu["meld"] == 0.0


def _event(participant, group, wall, kind="cost"):
    payload = {"group": group, "wall_s": wall, "cpu_s": {k: v / 2 for k, v in wall.items()}}
    payload |= {"total_wall_s": sum(wall.values()), "total_cpu_s": sum(wall.values()) / 2, "pid": 1}
    return {"participant": participant, "kind": kind, "time": None, "payload": json.dumps(payload)}


def test_the_latest_cost_event_of_a_participant_counts_and_groups_are_averaged():
    events = pd.DataFrame(
        [
            _event("t001", "test", {"oracle": 9.0, "policy_training": 9.0}),  # cut off and redone: superseded
            {"participant": "t001", "kind": "begin", "time": None, "payload": "{}"},
            _event("t001", "test", {"oracle": 1.0, "policy_training": 3.0}),
            _event("t002", "test", {"oracle": 3.0, "policy_training": 5.0}),
            _event("c001", "calibration", {"calibration": 2.0}),
        ]
    )
    frame = participant_costs(events).set_index("participant")
    assert frame.loc["t001", "wall_oracle"] == 1.0 and frame.loc["t001", "total_wall"] == 4.0
    assert frame.loc["t001", "cpu_policy_training"] == 1.5 and frame.loc["c001", "wall_oracle"] == 0.0
    summary = cost_summary(events, {"wall_s": 7.0, "cpu_s": 6.0})
    test = summary["groups"]["test"]
    assert test["participants"] == 2 and test["wall_s"]["oracle"] == 2.0 and test["wall_s"]["policy_training"] == 4.0
    assert test["total_wall_s"] == 6.0 and test["sum_wall_s"] == 12.0 and test["total_cpu_s"] == 3.0
    assert summary["groups"]["calibration"]["wall_s"]["calibration"] == 2.0
    assert set(test["wall_s"]) == set(SECTIONS)
    text = "\n".join(cost_table(summary))
    assert "policy_training" in text and "MIND MELD training: 7.0 s wall" in text
    assert cost_table(cost_summary(pd.DataFrame(columns=["participant", "kind", "time", "payload"])))[0].startswith(
        "costs: no participant"
    )
