"""What a participant's run costs: wall and CPU seconds per kind of work, recorded as a ``cost`` event.

A :class:`CostMeter` splits the time from a participant's start to its end into sections, each
second charged to exactly one: the innermost section open at the time (``oracle`` inside ``rollouts``
is the oracle's, not the rollout's); what no section covers is ``other``. The sections:

- ``oracle``: optimal labels ``o_t`` (:class:`MeteredOracle`; the synthetic teachers' truth, the
  labels kept beside every trial, oracle-DAgger's labels and the oracle's own drive);
- ``policy_training``: :meth:`Policy.fit <mindmeld_lfd.lfd.policy.Policy.fit>` (:class:`MeteredPolicy`);
- ``rollouts``: driving the scene (the policy's rollouts and evaluations, the teacher's demonstrations,
  the teacher's labelling of a rollout) less the oracle, MIND MELD and training inside;
- ``meld``: MIND MELD's embedding ``w^(p)`` and corrections ``a + d_hat`` (:class:`MeteredModel`);
- ``calibration``: the participant labelling the calibration tasks (less the oracle);
- ``store``: writes to the study store and the saved policies.

The meter is per process and only one is active at a time (:func:`metering`); outside it the
metered classes cost nothing extra. CPU seconds are the process's (``time.process_time``).
"""

from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from datetime import UTC, datetime

import pandas as pd

from mindmeld_lfd.expert.oracle import LabelOracle
from mindmeld_lfd.lfd import Policy

SECTIONS = ("oracle", "policy_training", "rollouts", "meld", "calibration", "store", "other")
EVENT_KIND = "cost"


class CostMeter:
    """Exclusive wall / CPU seconds per section since the meter was made."""

    def __init__(self) -> None:
        self.wall = dict.fromkeys(SECTIONS, 0.0)
        self.cpu = dict.fromkeys(SECTIONS, 0.0)
        self._stack: list[str] = []
        self._mark = (time.perf_counter(), time.process_time())
        self.rounds: list[dict] = []

    def _charge(self) -> None:
        now = (time.perf_counter(), time.process_time())
        name = self._stack[-1] if self._stack else "other"
        self.wall[name] += now[0] - self._mark[0]
        self.cpu[name] += now[1] - self._mark[1]
        self._mark = now

    @contextmanager
    def section(self, name: str):
        if name not in self.wall:
            raise ValueError(f"unknown cost section {name!r}; known: {', '.join(SECTIONS)}")
        self._charge()
        self._stack.append(name)
        try:
            yield self
        finally:
            self._charge()
            self._stack.pop()

    def totals(self) -> tuple[dict[str, float], dict[str, float]]:
        """``(wall, cpu)`` seconds per section so far."""
        self._charge()
        return dict(self.wall), dict(self.cpu)

    def payload(self, group: str) -> dict:
        """The ``cost`` event's payload: seconds per section, their totals, the rounds, the process."""
        wall, cpu = self.totals()
        return {
            "group": group,
            "wall_s": {k: round(v, 6) for k, v in wall.items()},
            "cpu_s": {k: round(v, 6) for k, v in cpu.items()},
            "total_wall_s": round(sum(wall.values()), 6),
            "total_cpu_s": round(sum(cpu.values()), 6),
            "rounds": self.rounds,
            "pid": os.getpid(),
        }


_ACTIVE: CostMeter | None = None


@contextmanager
def metering():
    """Make a new meter the process's active one for the duration (the metered classes charge to it)."""
    global _ACTIVE
    previous, _ACTIVE = _ACTIVE, CostMeter()
    try:
        yield _ACTIVE
    finally:
        _ACTIVE = previous


@contextmanager
def section(name: str):
    """Charge the time inside to section ``name`` of the active meter (nothing when none is active)."""
    if _ACTIVE is None:
        yield None
        return
    with _ACTIVE.section(name) as meter:
        yield meter


class MeteredOracle(LabelOracle):
    """A :class:`~mindmeld_lfd.expert.oracle.LabelOracle` whose label calls are charged to ``oracle``."""

    def labels(self, *args, **kwargs):
        with section("oracle"):
            return super().labels(*args, **kwargs)

    def rollout_labels(self, *args, **kwargs):
        with section("oracle"):
            return super().rollout_labels(*args, **kwargs)

    def options(self, *args, **kwargs):
        with section("oracle"):
            return super().options(*args, **kwargs)


class MeteredPolicy(Policy):
    """A :class:`~mindmeld_lfd.lfd.policy.Policy` whose training is charged to ``policy_training``."""

    def fit(self, *args, **kwargs):
        with section("policy_training"):
            return super().fit(*args, **kwargs)


class MeteredModel:
    """A fitted MIND MELD model whose ``embed`` and ``correct`` are charged to ``meld`` (everything else is the
    model's own)."""

    def __init__(self, model) -> None:
        self._model = model

    def __getattr__(self, name):
        return getattr(self._model, name)

    def embed(self, *args, **kwargs):
        with section("meld"):
            return self._model.embed(*args, **kwargs)

    def correct(self, *args, **kwargs):
        with section("meld"):
            return self._model.correct(*args, **kwargs)


def record_cost(store, study: str, participant: str, meter: CostMeter, group: str) -> None:
    """Log the meter's totals as the participant's ``cost`` event (events survive a reset: the latest counts)."""
    from mindmeld_lfd.store import EventRecord

    with meter.section("store"):
        payload = meter.payload(group)
        store.record_event(study, EventRecord(participant, EVENT_KIND, datetime.now(UTC), payload))


# ---------------------------------------------------------------- reading the costs back
def participant_costs(events: pd.DataFrame) -> pd.DataFrame:
    """One row per participant (its latest ``cost`` event): ``participant, group, wall_SECTION, cpu_SECTION,
    total_wall, total_cpu, pid``, seconds."""
    rows = []
    costs = events[events["kind"] == EVENT_KIND] if len(events) else events
    for participant, mine in costs.groupby("participant", sort=True):
        payload = mine.iloc[-1]["payload"]
        payload = json.loads(payload) if isinstance(payload, str) else dict(payload)
        row = {"participant": participant, "group": payload.get("group")}
        for kind in ("wall", "cpu"):
            values = payload.get(f"{kind}_s", {})
            row.update({f"{kind}_{s}": float(values.get(s, 0.0)) for s in SECTIONS})
            row[f"total_{kind}"] = float(payload.get(f"total_{kind}_s", sum(values.values())))
        row["pid"] = payload.get("pid")
        rows.append(row)
    columns = ["participant", "group", *(f"{k}_{s}" for k in ("wall", "cpu") for s in SECTIONS)]
    return pd.DataFrame(rows, columns=[*columns, "total_wall", "total_cpu", "pid"])


def cost_summary(events: pd.DataFrame, meld_fit: dict | None = None) -> dict:
    """``{"groups": {group: {"participants", "wall_s": {section: mean}, "cpu_s": {...}, "total_wall_s",
    "total_cpu_s", "sum_wall_s", "sum_cpu_s"}}, "meld_fit": {...} | None}``: the mean seconds per participant
    of each section, per group, and MIND MELD's training (``meld_fit``, from the model folder's marker)."""
    frame = participant_costs(events)
    groups = {}
    for group, rows in frame.groupby("group", sort=True):
        groups[str(group)] = {
            "participants": int(len(rows)),
            "wall_s": {s: round(float(rows[f"wall_{s}"].mean()), 3) for s in SECTIONS},
            "cpu_s": {s: round(float(rows[f"cpu_{s}"].mean()), 3) for s in SECTIONS},
            "total_wall_s": round(float(rows["total_wall"].mean()), 3),
            "total_cpu_s": round(float(rows["total_cpu"].mean()), 3),
            "sum_wall_s": round(float(rows["total_wall"].sum()), 3),
            "sum_cpu_s": round(float(rows["total_cpu"].sum()), 3),
        }
    return {"groups": groups, "meld_fit": meld_fit}


def cost_table(summary: dict) -> list[str]:
    """The cost summary as text lines: mean seconds per participant by section and group (wall / CPU)."""
    groups = summary.get("groups", {})
    if not groups:
        return ["costs: no participant has a cost event yet"]
    lines = [f"{'cost per participant (s)':<24} " + " ".join(f"{g + ' wall/cpu':>22}" for g in groups)]
    for s in (*SECTIONS, "total"):
        cells = []
        for row in groups.values():
            wall = row["total_wall_s"] if s == "total" else row["wall_s"][s]
            cpu = row["total_cpu_s"] if s == "total" else row["cpu_s"][s]
            share = wall / row["total_wall_s"] if row["total_wall_s"] > 0 else 0.0
            cells.append(f"{wall:>8.2f} /{cpu:>7.2f} ({share:>4.0%})")
        lines.append(f"{s:<24} " + " ".join(f"{c:>22}" for c in cells))
    lines.append("people with costs: " + ", ".join(f"{g} {row['participants']}" for g, row in groups.items()))
    fit = summary.get("meld_fit")
    if fit:
        lines.append(
            f"MIND MELD training: {fit.get('wall_s', float('nan')):.1f} s wall, {fit.get('cpu_s', float('nan')):.1f} s CPU"
        )
    return lines
