"""The runner checks what a user can get wrong before writing anything, records the task set it ran on, keeps
a teacher factory's path absolute, and its workers stop writing once the runner is gone."""

import json
import os
from pathlib import Path

import pandas as pd
import pytest

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study import runner
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.study.study_folder import write_or_check_config
from mindmeld_lfd.study.study_setup import ensure_study
from mindmeld_lfd.study.teachers import participant_seed
from mindmeld_lfd.tasks.io import load_task_set, write_task_set

FACTORIES = """
from mindmeld_lfd.teachers import Population, Teacher


class NaNTeacher(Teacher):
    def act(self, observation):
        return float("nan")


def make(pid, seed):
    with open(__file__ + ".calls", "a") as log:
        log.write(f"{pid} {seed}\\n")
    return Population(1, seed).teacher(0)


def wrong(pid, seed):
    return 42


other = make


def boom(pid, seed):
    raise RuntimeError("factory exploded")


def nan(pid, seed):
    return NaNTeacher()
"""
TINY = [
    "--participants", "4,2", "--iterations", "1", "--policy-epochs", "1", "--policy-min-updates", "10",
    "--meld-epochs", "2", "--time-limit", "3", "--no-progress",
]  # fmt: skip


def tiny_config(**overrides) -> StudyConfig:
    values = dict(calibration_participants=4, test_participants=2, iterations=1, seed=1, policy_epochs=1)
    return StudyConfig(**{**values, "policy_min_updates": 10, "meld_epochs": 2, "time_limit": 3.0, **overrides})


@pytest.fixture(scope="module")
def task_dir(task_set, tmp_path_factory):
    folder = tmp_path_factory.mktemp("tasks")
    write_task_set(task_set, folder)
    return folder


@pytest.fixture
def factory(tmp_path):
    path = tmp_path / "fac.py"
    path.write_text(FACTORIES)
    return path


@pytest.fixture
def no_participants_run(monkeypatch):
    """run_study writes the folder and the store but runs no participant (the checks are what is tested)."""
    ran = []
    monkeypatch.setattr(runner, "fit_mindmeld", lambda *a, **k: None)
    monkeypatch.setattr(runner, "correct_calibration_labels", lambda *a, **k: 0)
    monkeypatch.setattr(runner, "_run_jobs", lambda directory, config, group, todo, *a, **k: ran.append(config))
    return ran


@pytest.mark.parametrize(
    "name, says",
    [
        ("wrong", "returned int for c001, not a Teacher"),
        ("boom", "fac.py:boom raised RuntimeError: factory exploded (making c001)"),
        ("nan", "participant c001, task_01 tick 0: the teacher's label must be a finite wheel angle"),
    ],
)
def test_a_bad_factory_is_one_line_status_2_and_writes_nothing(tmp_path, factory, task_dir, capsys, name, says):
    out = tmp_path / "out"
    code = main(["simulate", "mindmeld-study", "--out", str(out), *TINY, "--tasks", str(task_dir),
                 "--teacher-factory", f"{factory}:{name}"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("tasks", ["missing", "empty"])
def test_a_bad_tasks_folder_is_status_2_and_writes_nothing(tmp_path, capsys, tasks):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "out"
    code = main(["simulate", "mindmeld-study", "--out", str(out), *TINY, "--tasks", str(tmp_path / tasks)])
    assert code == 2 and "tasks build --out DIR" in capsys.readouterr().err
    assert not out.exists()


def test_the_factory_is_checked_once_for_the_first_participant_with_its_seed(
    tmp_path, factory, task_set, no_participants_run
):
    run_study_config = tiny_config(teacher_factory=f"{factory}:make")
    runner.run_study(tmp_path / "out", run_study_config, progress=False, tasks=task_set)
    calls = Path(str(factory) + ".calls").read_text().split("\n")[:-1]
    assert calls == [f"c001 {participant_seed(1, 'calibration', 0)}"]


def test_an_error_seen_mid_study_says_the_study_is_kept_and_how_to_start_over(
    tmp_path, task_set, monkeypatch, no_participants_run
):
    def bad_label(*args, **kwargs):
        raise ConfigError("participant t002, task_01 tick 0: the teacher's label must be ..., got nan")

    monkeypatch.setattr(runner, "_run_jobs", bad_label)
    with pytest.raises(ConfigError) as error:
        runner.run_study(tmp_path / "out", tiny_config(), progress=False, tasks=task_set)
    message = str(error.value)
    assert message.startswith("participant t002, task_01 tick 0")
    assert "rerun with the same options to resume it" in message
    assert f"delete {tmp_path / 'out'} to start over" in message


def test_the_task_set_is_recorded_and_another_one_refused_on_resume(tmp_path, task_set, task_dir, no_participants_run):
    out = tmp_path / "out"
    runner.run_study(out, tiny_config(), progress=False, tasks=task_dir)
    recorded = json.loads((out / "config.json").read_text())["task_set"]
    assert recorded == {"seed": 0, "fingerprint": runner.task_set_fingerprint(task_set)}
    assert len(recorded["fingerprint"]) == 64
    # the copy in DIR/tasks (written and read back) has the same fingerprint as the set it was written from
    assert runner.task_set_fingerprint(load_task_set(out / "tasks")) == recorded["fingerprint"]
    other = tmp_path / "other"
    write_task_set(task_set, other)
    rollout = next((other / "rollouts").glob("*.parquet"))
    frame = pd.read_parquet(rollout)
    frame.loc[0, "optimal_label"] += 1.0  # one label of one task one degree off
    frame.to_parquet(rollout, index=False)
    assert runner.task_set_fingerprint(load_task_set(other)) != recorded["fingerprint"]
    with pytest.raises(ConfigError, match="another calibration task set"):
        runner.run_study(out, tiny_config(), progress=False, tasks=other)
    runner.run_study(out, tiny_config(), progress=False, tasks=task_dir)  # the same set resumes
    runner.run_study(out, tiny_config(), progress=False)  # and so does no --tasks (DIR/tasks is used)


def test_a_study_folder_written_before_the_task_set_was_recorded_resumes(tmp_path, task_set, no_participants_run):
    out, config = tmp_path / "out", tiny_config()
    out.mkdir()
    write_or_check_config(out, config.to_dict(), added=runner.ADDED_OPTIONS)  # the old config.json
    write_task_set(task_set, out / "tasks")
    ensure_study(StudyStore.create(out / "study.db"), config, task_set)
    runner.run_study(out, config, progress=False)
    assert "task_set" not in json.loads((out / "config.json").read_text())  # kept as it was
    assert len(no_participants_run) == 2


def test_the_factory_path_is_stored_absolute_and_resumes_from_another_folder(
    tmp_path, factory, task_set, monkeypatch, no_participants_run
):
    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)
    runner.run_study(out, tiny_config(teacher_factory="fac.py:make"), progress=False, tasks=task_set)
    assert json.loads((out / "config.json").read_text())["teacher_factory"] == f"{factory}:make"
    assert no_participants_run[-1].teacher_factory == f"{factory}:make"  # what the workers load
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    runner.run_study(out, tiny_config(teacher_factory="../fac.py:make"), progress=False)
    with pytest.raises(ConfigError, match="differs in: teacher_factory"):
        runner.run_study(out, tiny_config(teacher_factory=f"{factory}:other"), progress=False)


def test_a_study_begun_with_a_relative_factory_path_resumes_with_the_same_one(
    tmp_path, factory, task_set, monkeypatch, no_participants_run
):
    out, config = tmp_path / "out", tiny_config(teacher_factory="fac.py:make")
    monkeypatch.chdir(tmp_path)
    out.mkdir()
    write_or_check_config(out, config.to_dict(), added=runner.ADDED_OPTIONS)  # as typed, the old way
    write_task_set(task_set, out / "tasks")
    ensure_study(StudyStore.create(out / "study.db"), config, task_set)
    runner.run_study(out, tiny_config(teacher_factory=f"{factory}:make"), progress=False)  # same file, absolute
    assert no_participants_run[-1].teacher_factory == "fac.py:make"  # the store's config is unchanged


def test_one_parser_reads_a_factory_spec_for_the_path_the_file_and_its_identity(tmp_path, factory, monkeypatch):
    import hashlib

    from mindmeld_lfd.study.teachers import factory_identity, load_teacher_factory, parse_factory_spec

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert parse_factory_spec("fac.py:make") == (factory.resolve(), "make")
    assert parse_factory_spec("~/people/fac.py:make") == ((tmp_path / "home" / "people" / "fac.py").resolve(), "make")
    assert [parse_factory_spec(s) for s in ("fac.py", "fac.py:", ":make", "")] == [None] * 4
    # the runner's absolute spelling and the loader are that parse
    assert runner._absolute_factory("./fac.py:make") == f"{factory.resolve()}:make"
    assert runner._absolute_factory("gains of 0.7") == "gains of 0.7"  # not FILE.py:NAME: as it is
    assert load_teacher_factory("./fac.py:make").__name__ == "make"
    # a spec that names no existing file has no file to hash: None, not an error
    sha = hashlib.sha256(factory.read_bytes()).hexdigest()
    assert factory_identity("fac.py:make") == {"fac.py": sha}
    assert factory_identity("gains of 0.7 (a lab notebook)") is None
    assert factory_identity("lab notebook: gains 0.7") is None and factory_identity("missing.py:make") is None


def test_a_factory_file_edited_since_the_study_began_is_refused_and_an_older_folder_resumes(
    tmp_path, factory, task_set, no_participants_run
):
    import hashlib

    out = tmp_path / "out"
    config = tiny_config(teacher_factory=f"{factory}:make")
    runner.run_study(out, config, progress=False, tasks=task_set)
    recorded = hashlib.sha256(factory.read_bytes()).hexdigest()
    stored = json.loads((out / "config.json").read_text())
    assert stored["inputs"] == {"teacher_factory": {"fac.py": recorded}}
    runner.run_study(out, config, progress=False)  # the same file: resumes
    factory.write_text(FACTORIES + "\n# every teacher slower since\n")
    edited = hashlib.sha256(factory.read_bytes()).hexdigest()
    with pytest.raises(ConfigError) as refused:
        runner.run_study(out, config, progress=False)
    assert (
        f"(differs in: inputs.teacher_factory.fac.py (stored {repr(recorded)[:37]}..., given {repr(edited)[:37]}...)); "
        "rerun with the same options" in str(refused.value)
    )
    stored.pop("inputs")  # a folder begun before the factory's content was recorded compares its path, as it did
    (out / "config.json").write_text(json.dumps(stored))
    runner.run_study(out, config, progress=False)
    assert len(no_participants_run) == 2 * 3


def _calibration_job_folder(tmp_path, task_set):
    config = tiny_config()
    write_task_set(task_set, tmp_path / "tasks")
    ensure_study(StudyStore.create(tmp_path / "study.db"), config, task_set)
    return config, json.dumps(config.to_dict(), sort_keys=True)


def test_a_guarded_store_refuses_every_call_once_its_runner_is_gone(tmp_path):
    store = StudyStore.create(tmp_path / "study.db")
    assert runner.GuardedStore(store, os.getppid()).studies() == []
    with pytest.raises(runner.ParentGone, match="pid 999999999"):
        runner.GuardedStore(store, 999_999_999).studies()


def test_a_worker_whose_runner_is_gone_exits_before_its_first_write(tmp_path, task_set, monkeypatch):
    config, config_json = _calibration_job_folder(tmp_path, task_set)
    exits = []

    def fake_exit(code):
        exits.append(code)
        raise SystemExit(code)

    monkeypatch.setattr(runner.os, "_exit", fake_exit)
    runner.study_context.cache_clear()
    with pytest.raises(SystemExit):
        runner._job(str(tmp_path), config_json, "calibration", 0, None, parent=999_999_999)
    store = StudyStore.open(tmp_path / "study.db")
    assert exits == [3] and len(store.trials(config.study)) == 0
    assert store.participant(config.study, "c001")[1] == "pending"
    # the same job under its live runner labels every task
    runner.study_context.cache_clear()
    assert runner._job(str(tmp_path), config_json, "calibration", 0, None, parent=os.getppid()) == "c001"
    assert len(store.trials(config.study)) == len(task_set.tasks)
    runner.study_context.cache_clear()
