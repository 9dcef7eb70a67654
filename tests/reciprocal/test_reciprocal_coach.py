"""The coach (w*, boundaries, quartiles in one file) and `mindmeld-lfd coach` end to end."""

import json
import math

import numpy as np
import pytest
from reciprocal_fixtures import STYLES, styled_frame

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.reciprocal.coach import Coach

FIELDS = {
    "participant",
    "epsilon_over_under",
    "quartile",
    "direction",
    "message",
    "epsilon_delay",
    "delay_quartile",
    "delay_direction",
    "note",
}


@pytest.fixture(scope="module")
def coach(styled_coach):
    return styled_coach


@pytest.fixture(scope="module")
def files(styled_model, coach, tmp_path_factory):
    root = tmp_path_factory.mktemp("coach_cli")
    styled_model.save(root / "model")
    coach.save(root / "model")  # what `train --semantic` leaves beside the model
    styled_model.save(root / "bare_model")
    styled_frame().to_csv(root / "calibration.csv", index=False)
    return root


def test_coach_round_trips_through_its_file(coach, tmp_path):
    loaded = Coach.load(coach.save(tmp_path / "coach.json"))
    w = np.array([0.3, -0.4])
    assert loaded.epsilon(w) == pytest.approx(coach.epsilon(w), abs=1e-12)
    assert loaded.advise(w, condition="adversarial").message == coach.advise(w, condition="adversarial").message
    assert coach.labels_from_ == "dtw"
    assert set(coach.calibration_epsilon_["over_under"]) == set(STYLES)
    with pytest.raises(ConfigError, match="not a coach file"):
        Coach.from_dict({"kind": "something else"})


def test_coach_cli_json_direction_follows_the_true_gain(files, capsys):
    root = files
    argv = ["coach", str(root / "model"), str(root / "calibration.csv")]
    capsys.readouterr()
    assert main([*argv, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["participant"] for r in rows] == sorted(STYLES)
    for row in rows:
        assert set(row) == FIELDS
        assert row["direction"] in ("over", "under") and row["delay_direction"] in ("late", "early")
        assert row["quartile"] in (1, 2, 3, 4)
        gain, shift = STYLES[row["participant"]]
        if abs(math.log(gain)) > 0.15:
            assert row["direction"] == ("over" if gain > 1 else "under"), row
        if abs(shift) >= 2:
            assert row["delay_direction"] == ("late" if shift > 0 else "early"), row
    worst = max(rows, key=lambda r: abs(r["epsilon_over_under"]))
    assert worst["quartile"] == 4 and worst["message"].endswith("a lot more.") == (worst["direction"] == "under")
    assert main([*argv, "--json", "--condition", "adversarial", "--participants", worst["participant"]]) == 0
    (adversarial,) = json.loads(capsys.readouterr().out)
    assert adversarial["message"] == "Your feedback is good! Keep it up."


@pytest.mark.slow
def test_coach_cli_fits_the_coach_from_calibration_data(files, capsys):
    root = files
    data = str(root / "calibration.csv")
    capsys.readouterr()
    assert (
        main(["coach", str(root / "bare_model"), data, "--calibration", data, "--participants", "p_over", "--json"])
        == 0
    )
    (row,) = json.loads(capsys.readouterr().out)
    assert row["direction"] == "over" and row["delay_direction"] == "late"


def test_coach_cli_without_a_coach_file_is_a_usage_error(files, capsys):
    root = files
    assert main(["coach", str(root / "bare_model"), str(root / "calibration.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error:") and "--calibration" in err and len(err.strip().splitlines()) == 1


def test_simulate_reciprocal_study_bad_teacher_factory_is_a_usage_error(files, tmp_path, capsys):
    root = files
    argv = ["simulate", "reciprocal-study", "--out", str(tmp_path / "out"), "--model", str(root / "model")]
    assert main([*argv, "--tasks", str(tmp_path), "--teacher-factory", str(tmp_path / "nope.py") + ":make"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error: --teacher-factory") and "FILE.py:NAME" in err
    factory = tmp_path / "factory.py"
    factory.write_text("x = 1\n")
    assert main([*argv, "--tasks", str(tmp_path), "--teacher-factory", f"{factory}:x"]) == 2
    assert "has no function 'x'" in capsys.readouterr().err


def test_coach_warns_about_labels_in_another_unit(files, tmp_path, capsys):
    """``coach`` reads a lab's data as ``train`` does: labels in radians beside truth in degrees are flagged on
    stderr (tasks.checks), and the advice still comes."""
    import pandas as pd

    frame = pd.read_csv(files / "calibration.csv")
    frame["label_0"] = frame["label_0"] / 57.29577951308232
    radians = tmp_path / "radians.csv"
    frame.to_csv(radians, index=False)
    capsys.readouterr()
    assert main(["coach", str(files / "model"), str(radians), "--json"]) == 0
    captured = capsys.readouterr()
    assert len(json.loads(captured.out)) == len(STYLES)
    assert captured.err.startswith("mindmeld-lfd: warning:") and "x apart" in captured.err and "label_0" in captured.err
