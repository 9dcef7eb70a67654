"""A teacher who never moves the wheel reads as the floor of under-correction; a measure that cannot be taken
is NaN and says why (task, participant, dataset and ``style evaluate``)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.style.measures import StyleMeasureConfig, measure_task, measure_task_multi
from mindmeld_lfd.style.participants import measure_dataset
from mindmeld_lfd.tasks.dataset import from_frame, write_dataset

DT = 0.1
FLOOR = float(np.log(StyleMeasureConfig().gain_range[0]))  # log 0.05 = -2.9957
STEPS = 200


def optimal(task: int) -> np.ndarray:
    """Smooth turns within +-300 degrees, one period per task."""
    return 300.0 * np.sin(2 * np.pi * np.arange(STEPS) * DT / (6.0 + task))


def _frame(teachers: dict[str, object], tasks: int = 3) -> pd.DataFrame:
    """``teachers``: name -> function of the optimal labels giving that person's labels."""
    rows = []
    for task in range(tasks):
        o = optimal(task)
        for name, teach in teachers.items():
            rows.append(
                pd.DataFrame(
                    {
                        "participant": name,
                        "task": f"t{task}",
                        "step": np.arange(STEPS),
                        "time": np.arange(STEPS) * DT,
                        "label_0": teach(o),
                        "truth_0": o,
                    }
                )
            )
    return pd.concat(rows, ignore_index=True)


def test_a_teacher_who_never_moves_the_wheel_reads_as_the_floor_of_under_correction():
    """All-zero labels were 'uninformative' (NaN, NaN) while a constant 100 degrees read as the floor."""
    o = optimal(0)
    never = measure_task(np.zeros(STEPS), o, DT)
    assert never.over_under == pytest.approx(FLOOR, abs=1e-12)
    assert never.informative and never.gain_weight > 0.5 * np.sum(o**2)
    assert np.isnan(never.delay) and never.delay_weight == 0
    assert never.note == "the labels never change, so they show no timing"
    # the same reading as a teacher who holds the wheel at 100 degrees, and as a 2-d teacher who never moves
    assert measure_task(np.full(STEPS, 100.0), o, DT).over_under == pytest.approx(FLOOR, abs=1e-12)
    both = measure_task_multi(np.zeros((STEPS, 2)), np.stack([o, optimal(1)], axis=1), DT)
    assert both.over_under == pytest.approx(FLOOR, abs=1e-12) and np.isnan(both.delay)
    assert both.note == "the labels never change, so they show no timing"


def test_in_a_dataset_the_still_teacher_ranks_below_every_under_corrector():
    measured = measure_dataset(
        from_frame(_frame({"p001": np.zeros_like, "p002": lambda o: 0.5 * o, "p003": lambda o: 0.2 * o}))
    )
    assert measured["over_under"].tolist() == pytest.approx([FLOOR, np.log(0.5), np.log(0.2)], abs=1e-3)
    assert measured["tasks"].tolist() == [3, 3, 3]
    assert np.isnan(measured["delay"].iloc[0]) and measured["delay"].iloc[1:].tolist() == pytest.approx([0, 0])
    assert measured.attrs["notes"] == {
        "p001": "no delay: the labels never change, so they show no timing (3 of 3 tasks)"
    }


def test_a_task_too_short_to_measure_says_so():
    """A single-step task printed 'p001 nan nan' with nothing said."""
    one = _frame({"p001": np.zeros_like}, tasks=1).iloc[:1]
    measured = measure_dataset(from_frame(one, "one.csv"))
    assert np.isnan(measured["over_under"].iloc[0]) and np.isnan(measured["delay"].iloc[0])
    assert measured["tasks"].iloc[0] == 0
    assert measured.attrs["notes"] == {"p001": "no over_under and delay: fewer than 5 steps (1 of 1 task)"}
    assert measured.attrs["source"] == "one.csv"
    assert measure_task(np.ones(4), np.ones(4), DT).note == "fewer than 5 steps"


def test_flat_optimal_labels_stay_uninformative_and_say_why():
    """Optimal labels that never move carry no gain information, whatever the teacher does."""
    flat = measure_task(np.zeros(STEPS), np.zeros(STEPS), DT)
    assert np.isnan(flat.over_under) and np.isnan(flat.delay) and flat.gain_weight == 0
    assert flat.note == "the optimal labels barely move (rms below 1e-09): no gain or timing"
    config = StyleMeasureConfig(min_signal=5.0)
    assert measure_task(0.5 * optimal(0), np.full(STEPS, 4.0), DT, config).note == (
        "the optimal labels barely move (rms below 5): no gain or timing"
    )


def test_style_evaluate_names_the_dataset_and_who_has_no_finite_measure(tmp_path, capsys):
    """It blamed styles.parquet ('only 2 participant(s) have finite style measures') and named no one."""
    from mindmeld_lfd.cli import main

    frame = _frame({"p001": np.zeros_like, "p002": lambda o: 0.5 * o, "p003": lambda o: 1.5 * o})
    write_dataset(from_frame(frame), tmp_path / "calibration.parquet")
    styles = pd.DataFrame({"participant": ["p001", "p002", "p003"], "log_gain": [-3.0, -0.7, 0.4], "tau": 0.0})
    styles.to_parquet(tmp_path / "styles.parquet", index=False)
    assert main(["style", "evaluate", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.endswith(
        f"{tmp_path / 'calibration.parquet'}: only 2 of 3 participant(s) have finite style measures; need at "
        "least 3 to correlate; not finite: p001: no delay: the labels never change, so they show no timing "
        "(3 of 3 tasks)"
    )
    assert "styles.parquet" not in err


def test_style_measure_tells_why_a_measure_is_missing(tmp_path, capsys):
    """The command printed 'still  nan' with nothing on stderr; now one note line per person whose measure is
    NaN, and the JSON carries the note."""
    import json

    from mindmeld_lfd.cli import main

    path = tmp_path / "calibration.parquet"
    write_dataset(from_frame(_frame({"p1": lambda o: 0.8 * o, "still": lambda o: np.zeros_like(o)})), path)
    assert main(["style", "measure", str(path)]) == 0
    captured = capsys.readouterr()
    notes = [line for line in captured.err.splitlines() if line.startswith("mindmeld-lfd: note: ")]
    assert notes == [
        "mindmeld-lfd: note: still: no delay: the labels never change, so they show no timing (3 of 3 tasks)"
    ]
    assert main(["style", "measure", str(path), "--json"]) == 0
    rows = {r["participant"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["still"]["delay"] is None and rows["still"]["note"].startswith("no delay: the labels never change")
    assert rows["p1"]["note"] == "" and rows["p1"]["over_under"] == pytest.approx(np.log(0.8), abs=0.05)
