"""What `simulate reciprocal-study` / `reciprocal-power` and their Python API refuse, and when: a broken teacher
factory, seeds outside 0..2**32-1, a folder's stored config, duplicate study sizes -- all before anything is
written or the model is loaded."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest
from test_reciprocal_study import TASKS, _coach_stub

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.reciprocal_runner import STORE_FILE, STUDY, run_reciprocal_study
from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig
from mindmeld_lfd.teachers.learning import LearnerDistribution

SMALL = ReciprocalStudyConfig(participants=3, rounds=2, seed=1, learners=LearnerDistribution(), measure_style=False)

GOOD_FACTORY = """
from mindmeld_lfd.teachers.learning import Learner, LearningTeacher
from mindmeld_lfd.teachers.style_model import TeacherStyle

FAIL_AT = {fail_at}


def make(index, truth):
    if index == FAIL_AT:
        raise RuntimeError(f"no person {{index}}")
    return LearningTeacher(TeacherStyle(gain=0.7 + 0.3 * index), Learner(compliance=1.0), seed=index, truth=truth)
"""

BROKEN = {
    # name: (the file, what the one line must say)
    "syntax": ("def make(index, truth)\n    return 1\n", "importing {file} failed: SyntaxError"),
    "import": ("import no_such_module_of_ours\n", "importing {file} failed: ModuleNotFoundError"),
    "signature": (
        "def make(participant_id):\n    return None\n",
        "raised TypeError: make() takes 1 positional argument but 2 were given (making r001 as NAME(0, truth); "
        "a reciprocal factory is NAME(index, truth) -> Teacher)",
    ),
    "none": ("def make(index, truth):\n    return None\n", "returned NoneType for r001, not a Teacher"),
    "raises": (
        "def make(index, truth):\n    raise RuntimeError('no people today')\n",
        "raised RuntimeError: no people today (making r001",
    ),
    "labels": (
        textwrap.dedent(
            """
            from mindmeld_lfd.teachers import Teacher

            class Wild(Teacher):
                def act(self, observation):
                    return 1e6

            def make(index, truth):
                return Wild()
            """
        ),
        "participant r001, task_00 tick 0: the teacher's label must be a finite wheel angle in [-540, 540] "
        "degrees, got 1000000.0",
    ),
}


@pytest.fixture
def no_model(monkeypatch):
    """The CLI's tasks are the fixture's; loading the model fails the test: a refusal must come before it."""
    from mindmeld_lfd.cli import reciprocal

    monkeypatch.setattr(reciprocal, "_check_model_and_tasks", lambda args: list(TASKS))

    def loaded(args):
        raise AssertionError("the model was loaded before the refusal")

    monkeypatch.setattr(reciprocal, "_model_and_coach", loaded)


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_broken_teacher_factory_is_one_line_status_2_before_the_model_or_a_file(tmp_path, capsys, no_model, case):
    text, message = BROKEN[case]
    factory = tmp_path / f"{case}.py"
    factory.write_text(text)
    out = tmp_path / "study"
    argv = ["simulate", "reciprocal-study", "--out", str(out), "--model", "m", "--tasks", "t", "--rounds", "2"]
    assert main([*argv, "--participants", "3", "--teacher-factory", f"{factory}:make"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mindmeld-lfd: error: --teacher-factory"), err
    assert message.format(file=factory) in err[0], err
    assert not out.exists()  # no config.json, software.json or study.db of pending people


def test_the_api_makes_the_first_person_before_writing(tmp_path):
    def none(index, truth):
        return None

    out = tmp_path / "study"
    with pytest.raises(ConfigError, match="returned NoneType for r001, not a Teacher"):
        run_reciprocal_study(out, None, _coach_stub(), TASKS[:2], SMALL, teacher_factory=none)
    assert not out.exists()


def test_a_factory_failing_mid_study_keeps_the_finished_people_and_resumes(
    tmp_path, styled_model, styled_coach, monkeypatch
):
    out, factory = tmp_path / "study", tmp_path / "people.py"
    # the cause lies outside the file (an environment variable); an edited file is refused on the rerun
    factory.write_text(GOOD_FACTORY.format(fail_at='int(__import__("os").environ.get("MM_FAIL_AT", "-1"))'))
    monkeypatch.setenv("MM_FAIL_AT", "1")
    spec = f"{factory}:make"
    with pytest.raises(ConfigError) as caught:
        run_reciprocal_study(out, styled_model, styled_coach, TASKS[:2], SMALL, teacher_factory=spec)
    message = str(caught.value)
    assert f"--teacher-factory {spec} raised RuntimeError: no person 1 (making r002" in message
    assert (
        f"the people finished so far are kept in {out}: rerun with the same options to resume it (with the teacher "
        "factory's file as it was: an edited one is refused" in message
    )
    with StudyStore.open(out / STORE_FILE) as store:
        status = store.participants(STUDY).set_index("participant")["status"].to_dict()
        assert len(store.trials(STUDY)) == 2 * 2  # r001's rounds x tasks, nothing of r002
    assert status == {"r001": "complete", "r002": "pending", "r003": "pending"}
    assert json.loads((out / "config.json").read_text())["teacher_factory"] == spec
    original = factory.read_text()
    factory.write_text(GOOD_FACTORY.format(fail_at=None))  # edited: its people would come from two versions
    with pytest.raises(ConfigError, match="differs in: inputs.teacher_factory.people.py \\(stored '"):
        run_reciprocal_study(out, styled_model, styled_coach, TASKS[:2], SMALL, teacher_factory=spec)
    factory.write_text(original)
    monkeypatch.delenv("MM_FAIL_AT")  # the cause fixed: the rerun does r002 and r003
    for name in [m for m in sys.modules if m.startswith("_mindmeld_teacher_factory_")]:
        del sys.modules[name]  # as a new process would, read the file again
    summary = run_reciprocal_study(out, styled_model, styled_coach, TASKS[:2], SMALL, teacher_factory=spec)
    assert summary["participants"]["complete"] == 3 and summary["trials"]["calibration"] == 3 * 2 * 2


# ---- seeds: 0..2**32-1, refused outside it where they enter; the same draws inside it ----


@pytest.mark.parametrize("seed", [-1, 2**32, 2**64])
def test_a_seed_outside_32_bits_is_refused_where_it_enters(seed):
    from mindmeld_lfd.study.reciprocal_study import assign_conditions
    from mindmeld_lfd.teachers.learning import LearningTeacher
    from mindmeld_lfd.teachers.style_model import TeacherStyle

    limits = r"must be a whole number in 0\.\.4294967295 \(0\.\.2\*\*32-1\), got "
    with pytest.raises(ConfigError, match="ReciprocalStudyConfig.seed " + limits):
        ReciprocalStudyConfig(seed=seed)
    with pytest.raises(ConfigError, match="LearningTeacher.seed " + limits):
        LearningTeacher(TeacherStyle(), seed=seed)
    with pytest.raises(ConfigError, match="the study seed " + limits):
        assign_conditions(27, seed)


def test_the_largest_seed_draws_what_it_drew_before_the_check():
    """Pinned from the code before the seed check (which masked with 0xFFFFFFFF): bit for bit the same."""
    from mindmeld_lfd.study.reciprocal_study import assign_conditions, study_teacher, task_truth, true_style
    from mindmeld_lfd.teachers.learning import Instruction, Learner, LearningTeacher
    from mindmeld_lfd.teachers.style_model import TeacherStyle

    top = 2**32 - 1
    assert assign_conditions(28, top)[:5] == ["cooperative", "cooperative", "none", "none", "adversarial"]
    config = ReciprocalStudyConfig(participants=6, rounds=3, seed=top)
    assert study_teacher(2, config, task_truth(TASKS)).seed == 1671281649
    assert true_style(1, config)["log_gain"] == -0.28568509302527745
    teacher = LearningTeacher(TeacherStyle(), Learner(compliance=0.7), seed=top)
    for advice in ([Instruction("over_under", "more", 2), Instruction("delay", "earlier", 1)], []):
        teacher.hear(advice)
    assert [s.log_gain for s in teacher.styles_] == [0.0, 0.16680335843466068, 0.19004508775937692]
    assert [s.delay for s in teacher.styles_] == [0.0, -0.019600094697607987, -0.013003684306823329]


def test_a_study_at_the_largest_seed_runs_every_person(styled_model, styled_coach):
    from mindmeld_lfd.study.reciprocal_study import rounds_seed, simulate_reciprocal_study

    # seed * 100 + index is past 2**32 here: run_rounds gets it modulo 2**32 (the same episode seeds)
    assert rounds_seed(2**32 - 1, 2) == ((2**32 - 1) * 100 + 2) % 2**32 == 4294967198
    config = ReciprocalStudyConfig(participants=3, rounds=2, seed=2**32 - 1, measure_style=False)
    rounds, labels = simulate_reciprocal_study(styled_model, styled_coach, TASKS[:1], config)
    assert len(rounds) == 3 * 2 and labels["round"].nunique() == 2


def _power_argv(tmp_path, *options):
    out = tmp_path / "pw"
    # the model folder does not exist: an option refused before it is looked at names the option
    return out, ["simulate", "reciprocal-power", "--out", str(out), "--tasks", str(tmp_path),
                 "--model", str(tmp_path / "no_model"), *options]  # fmt: skip


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            ["--seed", "4294967295", "--replications", "2"],
            "--seed 4294967295 with --replications 2: replication r uses seed + r, and the last one (4294967296) is "
            "past 4294967295 (2**32-1); give --seed <= 4294967294",
        ),
        (
            ["--participants", "27,54,27"],
            "--participants: 27 given more than once (27,54,27); give each study size once, e.g. 27,54",
        ),
    ],
)
def test_power_options_refused_before_the_model_is_looked_at(tmp_path, capsys, options, message):
    out, argv = _power_argv(tmp_path, *options)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mindmeld-lfd: error: {message}"]
    assert not out.exists()


def test_the_last_seed_that_fits_is_accepted_and_run_power_checks_it_too(tmp_path):
    from mindmeld_lfd.study.reciprocal_power import check_power_inputs, check_replication_seeds, run_power

    check_replication_seeds(2**32 - 2, 2)  # replications 0 and 1: seeds 2**32-2 and 2**32-1
    with pytest.raises(ConfigError, match="the last one \\(4294967296\\)"):
        run_power(tmp_path / "pw", None, None, TASKS, replace_seed(SMALL, 2**32 - 1), 2, (12,), progress=False)
    assert not (tmp_path / "pw").exists()
    with pytest.raises(ConfigError, match="12 given more than once"):
        check_power_inputs(2, (12, 12))


def replace_seed(config, seed):
    from dataclasses import replace

    return replace(config, seed=seed)


# ---- cheap refusals are cheap: no statistics library, no model ----


def test_a_bad_power_option_is_refused_without_importing_the_statistics(tmp_path):
    import subprocess

    probe = (
        "import sys, time\n"
        "started = time.perf_counter()\n"
        "from mindmeld_lfd.cli import main\n"
        "code = main(sys.argv[1:])\n"
        "heavy = sorted(m for m in ('pingouin', 'statsmodels', 'torch') if m in sys.modules)\n"
        "print('loaded:', heavy, 'exit', code)\n"
    )
    for option in (["--replications", "0"], ["--alpha", "1.5"], ["--participants", "5"]):
        out, argv = _power_argv(tmp_path, *option)
        proc = subprocess.run([sys.executable, "-c", probe, *argv], capture_output=True, text=True, cwd=tmp_path)
        assert "loaded: [] exit 2" in proc.stdout, (option, proc.stdout[-300:], proc.stderr[-300:])
        assert proc.stderr.count("\n") == 1 and not out.exists()


def _stored_study(out) -> bytes:
    from mindmeld_lfd.study.reciprocal_study import study_options

    out.mkdir()
    stored = {**study_options(SMALL, "other_model", "t", None), "coach": {"w": [0.0]}}
    (out / "config.json").write_text(json.dumps(stored))
    return (out / "config.json").read_bytes()


def test_a_folder_of_another_study_is_refused_before_the_model_is_loaded(tmp_path, capsys, no_model):
    out = tmp_path / "study"
    before = _stored_study(out)  # the same people, another model folder; the CLI measures the DTW style
    argv = ["simulate", "reciprocal-study", "--out", str(out), "--model", "m", "--tasks", "t", "--rounds", "2"]
    assert main([*argv, "--participants", "3", "--seed", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"mindmeld-lfd: error: {out} holds a reciprocal study with another config (differs in: measure_style (stored "
        "False, given True), model (stored 'other_model', given 'm')); rerun with the same options to resume it, or choose "
        "another --out folder"
    ]
    assert (out / "config.json").read_bytes() == before and sorted(p.name for p in out.iterdir()) == ["config.json"]


def test_a_power_folder_of_other_people_is_refused_before_the_model_is_loaded(tmp_path, capsys, no_model):
    from dataclasses import replace

    from mindmeld_lfd.study.reciprocal_power import power_config

    out = tmp_path / "pw"
    out.mkdir()
    stored = power_config(replace(SMALL, rounds=4, seed=0, measure_style=False), "m", "t")
    (out / "config.json").write_text(json.dumps({**stored, "dimensions": "both"}))
    argv = ["simulate", "reciprocal-power", "--out", str(out), "--model", "m", "--tasks", "t", "--participants", "12"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"mindmeld-lfd: error: {out} holds a power simulation with another config (differs in: dimensions (stored "
        "'both', given 'over_under')); rerun with the same options to resume it, or choose another --out folder"
    ]
    assert sorted(p.name for p in out.iterdir()) == ["config.json"]


# ---- what the user sees: a bar of participants, a dash for an effect the ANOVA has not ----


def test_the_study_shows_a_bar_of_participants_on_stderr(tmp_path, capsys, styled_model, styled_coach):
    run_reciprocal_study(tmp_path / "study", styled_model, styled_coach, TASKS[:1], SMALL)
    captured = capsys.readouterr()
    assert "participants: 100%" in captured.err and "3/3" in captured.err and "participants" not in captured.out
    run_reciprocal_study(tmp_path / "study", styled_model, styled_coach, TASKS[:1], SMALL, progress=False)
    assert capsys.readouterr().err == ""


def test_power_md_shows_a_dash_for_the_anova_s_effect():
    import pandas as pd

    from mindmeld_lfd.study.reciprocal_power import power_markdown, power_table

    frame = pd.DataFrame(
        [
            {"participants": 12, "replication": r, "seed": r, "dimension": "over_under", "test": t, "p": p, "effect": e}
            for r in range(2)
            for t, p, e in (("anova", 0.01, float("nan")), ("tukey cooperative vs none", 0.03, 0.25))
        ]
    )
    lines = power_markdown(power_table(frame), 0.05).splitlines()
    anova = next(line for line in lines if "| anova |" in line)
    tukey = next(line for line in lines if "| tukey cooperative vs none |" in line)
    assert anova.endswith("| 100% | 34%-100% | 0.01 | \u2014 |") and "nan" not in anova, anova
    assert tukey.endswith("| 0.03 | +0.250 |"), tukey
