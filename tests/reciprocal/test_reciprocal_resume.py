"""What a lab meets resuming simulated Reciprocal studies: how 10 people split over 3 conditions, what Ctrl-C says,
a power folder's tables covering every size it holds, and a resume refused when the teacher factory's file or the
coach changed (compared by content; folders begun before compare what they recorded)."""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import replace

import pandas as pd
import pytest
from test_reciprocal_power import CONFIG, _dtw_rounds
from test_reciprocal_study import TASKS
from test_reciprocal_study_inputs import GOOD_FACTORY

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.reciprocal_study import (
    ReciprocalStudyConfig,
    assign_conditions,
    coach_identity,
    input_identity,
    study_options,
)
from mindmeld_lfd.teachers.learning import LearnerDistribution

# ---- 1. a count that is not a multiple of 3 ----


@pytest.mark.parametrize(("people", "counts"), [(10, [4, 3, 3]), (11, [4, 4, 3]), (27, [9, 9, 9])])
def test_people_are_split_as_evenly_as_possible_and_the_seed_draws_who_gets_one_more(people, counts):
    split = [Counter(assign_conditions(people, seed)) for seed in range(12)]
    assert all(sorted(c.values(), reverse=True) == counts for c in split)
    larger = {tuple(sorted(k for k, v in c.items() if v == max(counts))) for c in split}
    assert len(larger) > 1 or counts == [9, 9, 9]  # not always the first conditions: drawn by the seed


def test_the_help_says_how_a_count_not_a_multiple_of_3_is_split(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "reciprocal-study", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert (
        "split over the 3 conditions as evenly as possible: when the count is not a multiple of 3, the 1 or 2" in text
    )
    assert "left over go to different conditions drawn by --seed (10: 4/3/3)" in text
    assert "split evenly" not in text


# ---- 2. Ctrl-C says how to resume where a command resumes ----

OUT = "runs/x"


@pytest.mark.parametrize(
    ("argv", "module", "handler", "line"),
    [
        (["simulate", "reciprocal-study", "--out", OUT, "--model", "m", "--tasks", "t"], "reciprocal",
         "_simulate_study", "resume"),
        (["simulate", "reciprocal-power", "--out", OUT, "--model", "m", "--tasks", "t"], "reciprocal",
         "_simulate_power", "resume"),
        (["simulate", "mindmeld-study", "--out", OUT], "study", "_simulate_study", "resume"),
        (["coach", "m", "d.csv"], "reciprocal", "_coach", "plain"),
    ],
)  # fmt: skip
def test_ctrl_c_says_how_to_resume_for_the_commands_that_do(monkeypatch, capsys, argv, module, handler, line):
    import importlib

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib.import_module(f"mindmeld_lfd.cli.{module}"), handler, interrupted)
    assert main(argv) == 130
    expected = {
        "resume": f"mindmeld-lfd: interrupted; run the same command again to resume in {OUT} (finished work is kept)",
        "plain": "mindmeld-lfd: interrupted",
    }[line]
    assert capsys.readouterr().err.splitlines() == [expected]


# ---- 3. power.csv / power.md / power.png cover every size the folder holds ----


def test_the_power_tables_cover_every_size_the_folder_holds(tmp_path, monkeypatch):
    from mindmeld_lfd.study import reciprocal_power as power

    monkeypatch.setattr(power, "simulate_reciprocal_study", lambda *a, **k: (_dtw_rounds(), None))
    out = tmp_path / "pw"
    power.run_power(out, None, None, TASKS, CONFIG, 2, (24,), progress=False)
    table = power.run_power(out, None, None, TASKS, CONFIG, 1, (12,), progress=False)  # a second --participants
    assert sorted(set(pd.read_csv(out / "replications.csv")["participants"])) == [12, 24]
    stored = pd.read_csv(out / "power.csv")
    assert stored.groupby("participants")["replications"].max().to_dict() == {12: 1, 24: 2}
    assert (
        list(dict.fromkeys(stored["participants"])) == [12, 24] and len(stored) == 2 * 10
    )  # the 10 tests (Friedman too: DTW rounds)
    pd.testing.assert_frame_equal(stored, table, check_dtype=False)
    page = (out / "power.md").read_text()
    assert "from this run and earlier ones: 12 people (1 replication), 24 people (2 replications)." in page
    assert page.count("| 12 | over_under |") == 10 and page.count("| 24 | over_under |") == 10


# ---- 4. a teacher factory's file edited between a run and its resume ----


@pytest.fixture
def stops_at_the_model(monkeypatch):
    """The CLI's tasks are the fixture's; the model is not loaded: a run that passes the folder's check says so."""
    from mindmeld_lfd.cli import reciprocal

    monkeypatch.setattr(reciprocal, "_check_model_and_tasks", lambda args: list(TASKS))

    def reached(args):
        raise ConfigError("the folder's check passed")

    monkeypatch.setattr(reciprocal, "_model_and_coach", reached)


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cut(digest: str) -> str:
    return repr(digest)[:37] + "..."  # how a refusal shows a long value


def test_an_edited_teacher_factory_file_is_refused_and_an_older_folder_resumes(tmp_path, capsys, stops_at_the_model):
    factory, out = tmp_path / "people.py", tmp_path / "study"
    factory.write_text(GOOD_FACTORY.format(fail_at=None))
    spec = f"{factory}:make"
    config = ReciprocalStudyConfig(participants=3, rounds=2, seed=1, learners=LearnerDistribution())
    argv = ["simulate", "reciprocal-study", "--out", str(out), "--model", "m", "--tasks", "t", "--rounds", "2",
            "--participants", "3", "--seed", "1", "--teacher-factory", spec]  # fmt: skip
    inputs = input_identity("m", TASKS, teacher_factory=spec)
    assert inputs["teacher_factory"] == {"people.py": _sha(factory)}
    out.mkdir()
    (out / "config.json").write_text(json.dumps({**study_options(config, "m", "t", spec, inputs), "coach": {}}))
    assert main(argv) == 2
    assert capsys.readouterr().err.strip() == "mindmeld-lfd: error: the folder's check passed"  # the same file
    before = _sha(factory)
    factory.write_text(GOOD_FACTORY.format(fail_at=None) + "\n# gains halved since\n")
    assert main(argv) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"mindmeld-lfd: error: {out} holds a reciprocal study with another config (differs in: "
        f"inputs.teacher_factory.people.py (stored {_cut(before)}, given {_cut(_sha(factory))})); rerun with the "
        "same options to resume it, or choose another --out folder"
    ]
    # begun before the factory's content was recorded: it compares what it recorded, and resumes
    older = {**study_options(config, "m", "t", spec, input_identity("m", TASKS)), "coach": {}}
    (out / "config.json").write_text(json.dumps(older))
    assert main(argv) == 2
    assert capsys.readouterr().err.strip() == "mindmeld-lfd: error: the folder's check passed"


def test_the_runner_records_the_factory_file_and_refuses_it_edited(tmp_path, styled_model, styled_coach):
    from mindmeld_lfd.study.reciprocal_runner import run_reciprocal_study

    factory, out = tmp_path / "people.py", tmp_path / "study"
    factory.write_text(GOOD_FACTORY.format(fail_at=None))
    spec = f"{factory}:make"
    config = ReciprocalStudyConfig(participants=3, rounds=2, seed=1, measure_style=False)
    run_reciprocal_study(out, styled_model, styled_coach, TASKS[:1], config, teacher_factory=spec, progress=False)
    before = _sha(factory)
    assert json.loads((out / "config.json").read_text())["inputs"]["teacher_factory"] == {"people.py": before}
    factory.write_text(GOOD_FACTORY.format(fail_at=None) + "\n# edited\n")
    with pytest.raises(ConfigError) as refused:
        run_reciprocal_study(out, styled_model, styled_coach, TASKS[:1], config, teacher_factory=spec, progress=False)
    assert f"(differs in: inputs.teacher_factory.people.py (stored {_cut(before)}, given {_cut(_sha(factory))}))" in (
        str(refused.value)
    )


def _gains(index, truth):
    """A library caller's factory: a callable, not a FILE.py:NAME."""
    from mindmeld_lfd.teachers.learning import Learner, LearningTeacher
    from mindmeld_lfd.teachers.style_model import TeacherStyle

    return LearningTeacher(TeacherStyle(gain=0.7 + 0.3 * index), Learner(compliance=1.0), seed=index, truth=truth)


def test_a_callable_factory_described_in_free_text_records_no_file_and_resumes(tmp_path, styled_model, styled_coach):
    from mindmeld_lfd.study.reciprocal_runner import run_reciprocal_study

    out = tmp_path / "study"
    config = ReciprocalStudyConfig(participants=3, rounds=2, seed=1, measure_style=False)
    options = dict(teacher_factory=_gains, teacher_factory_spec="gains 0.7 + 0.3 i: a notebook's", progress=False)
    first = run_reciprocal_study(out, styled_model, styled_coach, TASKS[:1], config, **options)
    stored = json.loads((out / "config.json").read_text())
    assert stored["teacher_factory"] == "gains 0.7 + 0.3 i: a notebook's"
    assert stored["inputs"]["teacher_factory"] is None  # no file to hash
    assert first["participants"]["complete"] == 3
    again = run_reciprocal_study(out, styled_model, styled_coach, TASKS[:1], config, **options)  # resumes
    assert again["participants"]["complete"] == 3 and again["trials"] == first["trials"]


# ---- 5. reciprocal-power's coach: --calibration's data or coach.json, by content ----


def _power_folder(out, model: str, coach: dict | None) -> None:
    """A power folder's config.json as the CLI writes it; ``coach`` None: begun before the coach was recorded."""
    from mindmeld_lfd.study.reciprocal_power import power_config

    inputs = input_identity(model, TASKS, coach=coach)
    out.mkdir(exist_ok=True)
    stored = power_config(replace(CONFIG, rounds=4, seed=0, population=ReciprocalStudyConfig().population,
                                  learners=LearnerDistribution()), model, "t", inputs)  # fmt: skip
    (out / "config.json").write_text(json.dumps(stored))


def test_a_power_resume_with_another_coach_is_refused_before_the_model_is_loaded(tmp_path, capsys, stops_at_the_model):
    model, out = tmp_path / "model", tmp_path / "pw"
    model.mkdir()
    (model / "coach.json").write_text('{"w": 1}')
    first, second = tmp_path / "calib.csv", tmp_path / "calib2.csv"
    first.write_text("participant,task\na,b\n")
    second.write_text("participant,task\na,c\n")
    argv = ["simulate", "reciprocal-power", "--out", str(out), "--model", str(model), "--tasks", "t",
            "--participants", "12"]  # fmt: skip
    refused = f"mindmeld-lfd: error: {out} holds a power simulation with another config (differs in: "
    tail = "); rerun with the same options to resume it, or choose another --out folder"
    passed = ["mindmeld-lfd: error: the folder's check passed"]

    _power_folder(out, str(model), coach_identity(model))
    assert coach_identity(model) == {"coach.json": _sha(model / "coach.json")}
    assert main(argv) == 2 and capsys.readouterr().err.strip().splitlines() == passed
    before = _sha(model / "coach.json")
    (model / "coach.json").write_text('{"w": 2}')  # an edited coach
    assert main(argv) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"{refused}inputs.coach.coach.json (stored {_cut(before)}, given {_cut(_sha(model / 'coach.json'))}){tail}"
    ]

    _power_folder(out, str(model), coach_identity(model, first))  # fitted on --calibration calib.csv
    assert main([*argv, "--calibration", str(first)]) == 2 and capsys.readouterr().err.strip().splitlines() == passed
    assert main([*argv, "--calibration", str(second)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"{refused}inputs.coach.calibration (stored {_cut(_sha(first))}, given {_cut(_sha(second))}){tail}"
    ]
    assert main(argv) == 2  # the model's coach.json instead of the fit
    assert capsys.readouterr().err.strip().splitlines() == [
        f"{refused}inputs.coach.calibration (stored {_cut(_sha(first))}, given None), inputs.coach.coach.json "
        f"(stored None, given {_cut(_sha(model / 'coach.json'))}){tail}"
    ]

    _power_folder(out, str(model), None)  # begun before the coach was recorded
    assert main([*argv, "--calibration", str(second)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == passed


def test_run_power_records_the_coach_it_was_given(tmp_path, monkeypatch):
    from mindmeld_lfd.study import reciprocal_power as power

    monkeypatch.setattr(power, "simulate_reciprocal_study", lambda *a, **k: (_dtw_rounds(), None))
    data = tmp_path / "calib.csv"
    data.write_text("participant,task\na,b\n")
    power.run_power(tmp_path / "pw", None, None, TASKS, CONFIG, 1, (12,), calibration=data, progress=False)
    stored = json.loads((tmp_path / "pw" / "config.json").read_text())
    assert stored["inputs"]["coach"] == {"calibration": _sha(data)}
    data.write_text("participant,task\na,c\n")
    with pytest.raises(ConfigError, match="differs in: inputs.coach.calibration \\(stored '"):
        power.run_power(tmp_path / "pw", None, None, TASKS, CONFIG, 1, (12,), calibration=data, progress=False)
