"""What a command may write where: another artifact's folder, unrelated files, an input as the output, and an
artifact already there (replaced only with --overwrite) are refused with status 2, one line, nothing written."""

import hashlib
import json
import sys
from dataclasses import asdict
from pathlib import Path

import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "meld"))
from meld_fixtures import gain_frame  # noqa: E402

from mindmeld_lfd import artifacts  # noqa: E402
from mindmeld_lfd.cli import USAGE_ERROR, main  # noqa: E402


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A lab's folder: a data folder (calibration.csv), a model trained on it (2 epochs), and a policy folder."""
    root = tmp_path_factory.mktemp("lab")
    (root / "data").mkdir()
    data = root / "data" / "calibration.csv"
    gain_frame(tasks=4, steps=30).to_csv(data, index=False)
    assert main(["train", str(data), "--out", str(root / "model"), "--epochs", "2", "--quiet"]) == 0
    policy = root / "policy"
    policy.mkdir()  # what lfd.policy.Policy.save writes (its keys)
    meta = {"format_version": 1, "config": {}, "image_shape": [3, 32, 64], "rounds": 2, "losses": []}
    (policy / "config.json").write_text(json.dumps(meta))
    (policy / "weights.pt").write_bytes(b"weights")
    return root


def _digest(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative name) -> SHA-256 of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def refused(argv, folder: Path, capsys, *needles: str) -> str:
    """Run the command: status 2, one stderr line holding every needle, every file under ``folder`` unchanged."""
    before = _digest(folder)
    capsys.readouterr()
    status = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert status == USAGE_ERROR, err
    assert len(err.splitlines()) == 1 and err.startswith("mindmeld-lfd: error: "), err
    for needle in needles:
        assert needle in err, (needle, err)
    assert _digest(folder) == before
    return err


# --------------------------------------------------------------- telling folders apart
def test_each_writer_s_folder_is_told_apart_by_the_files_it_leaves(lab, tmp_path):
    from mindmeld_lfd.cli.simulate import CALIBRATION_OUTPUTS
    from mindmeld_lfd.demo import DemoConfig
    from mindmeld_lfd.store import StudyStore, export_study
    from mindmeld_lfd.store.records import StudyRecord
    from mindmeld_lfd.study.reciprocal_power import power_config
    from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig, study_options
    from mindmeld_lfd.study.study_config import StudyConfig
    from mindmeld_lfd.tasks.io import INDEX_FILE

    def folder(name, files: dict):
        path = tmp_path / name
        path.mkdir()
        for file, text in files.items():
            (path / file).write_text(text)
        return path

    store_folder = tmp_path / "store"
    store_folder.mkdir()
    with StudyStore.create(store_folder / "study.db") as store:
        store.add_study(StudyRecord("s", "mindmeld", {}, 0))
        export_study(store, "s", tmp_path / "export")
    reciprocal = study_options(ReciprocalStudyConfig(participants=3, rounds=2), "m", "t", None)
    expected = {
        lab / "model": artifacts.MODEL,
        lab / "policy": artifacts.POLICY,
        lab / "data": artifacts.OTHER,
        tmp_path / "export": artifacts.EXPORT,
        store_folder: artifacts.STORE,
        folder("calibration", dict.fromkeys(CALIBRATION_OUTPUTS, "x")): artifacts.CALIBRATION,
        folder("study", {"config.json": json.dumps(StudyConfig().to_dict()), "study.db": ""}): artifacts.MINDMELD_STUDY,
        folder("reciprocal", {"config.json": json.dumps(reciprocal)}): artifacts.RECIPROCAL_STUDY,
        folder("power", {"config.json": json.dumps(power_config(ReciprocalStudyConfig(), "m", "t"))}): artifacts.POWER,
        folder("tasks", {INDEX_FILE: "{}"}): artifacts.TASK_SET,
        folder("report", {"report_config.json": "{}", "report.md": ""}): artifacts.REPORT,
        folder("demo", {"config.json": json.dumps(asdict(DemoConfig())), "calibration.parquet": ""}): artifacts.DEMO,
        folder("coach_left", {"coach.json": "{}"}): artifacts.MODEL,
        folder("empty", {".hidden": ""}): None,
        tmp_path / "missing": None,
    }
    assert {path.name: artifacts.folder_kind(path) for path in expected} == {p.name: k for p, k in expected.items()}


def test_a_writer_interrupted_before_its_marker_leaves_a_folder_of_its_kind(tmp_path):
    """Report, export and task set write their marker last: without it (an interrupted run, or a report older than
    report_config.json) the folder is still theirs, so --overwrite replaces it; one stranger file makes it other."""
    from mindmeld_lfd.store import StudyStore, export_study
    from mindmeld_lfd.store.records import StudyRecord

    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(StudyRecord("s", "reciprocal", {}, 0))
        export_study(store, "s", tmp_path / "export")
    export = tmp_path / "export"
    assert {p.name for p in export.iterdir()} <= artifacts.LEFTOVERS[artifacts.EXPORT]  # the writer's own names
    (export / "study.json").unlink()
    (export / "events.parquet.partial").write_text("")
    report = tmp_path / "report"
    (report / "figures").mkdir(parents=True)
    for name in ("report.md", "report.html", "summary.json"):
        (report / name).write_text("")
    tasks = tmp_path / "tasks"
    (tasks / "rollouts").mkdir(parents=True)
    assert [artifacts.folder_kind(f) for f in (export, report, tasks)] == [artifacts.EXPORT, artifacts.REPORT,
                                                                           artifacts.TASK_SET]  # fmt: skip
    (report / "notes.txt").write_text("mine")
    assert artifacts.folder_kind(report) == artifacts.OTHER
    assert main(["study", "export", str(tmp_path), "--out", str(export), "--overwrite"]) == 0
    assert (export / "study.json").exists() and not (export / "events.parquet.partial").exists()


def test_the_file_names_are_the_writers_own():
    from mindmeld_lfd.analysis.report_config import REPORT_CONFIG
    from mindmeld_lfd.cli.simulate import CALIBRATION_OUTPUTS
    from mindmeld_lfd.lfd import policy
    from mindmeld_lfd.meld import model_files
    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE
    from mindmeld_lfd.store.export import STUDY_FILE
    from mindmeld_lfd.study import reciprocal_runner, study_config, study_folder
    from mindmeld_lfd.tasks.io import INDEX_FILE

    assert artifacts.CONFIG_FILE == model_files.CONFIG_FILE == policy.CONFIG_FILE == study_folder.CONFIG_FILE
    assert artifacts.WEIGHTS_FILE == model_files.WEIGHTS_FILE == policy.WEIGHTS_FILE
    assert artifacts.STORE_FILE == study_config.STORE_FILE == reciprocal_runner.STORE_FILE
    assert (artifacts.TASKS_INDEX, artifacts.REPORT_CONFIG, artifacts.EXPORT_INFO) == (
        INDEX_FILE,
        REPORT_CONFIG,
        STUDY_FILE,
    )
    assert set(artifacts.CALIBRATION_FILES) <= set(CALIBRATION_OUTPUTS) and artifacts.COACH_FILE == COACH_FILE


# --------------------------------------------------------------- output folders
def test_train_refuses_a_model_already_there_and_replaces_it_with_overwrite(lab, tmp_path, capsys):
    model = tmp_path / "model"
    data = lab / "data" / "calibration.csv"
    assert main(["train", str(data), "--out", str(model), "--epochs", "2", "--quiet"]) == 0
    first = json.loads((model / "config.json").read_text())
    train = ["train", data, "--out", model, "--epochs", "1", "--quiet"]
    refused(train, model, capsys, f"--out {model} already holds a MIND MELD model", "pass --overwrite")
    assert main([*map(str, train), "--overwrite"]) == 0
    second = json.loads((model / "config.json").read_text())
    assert (first["history"]["epochs"], second["history"]["epochs"]) == (2, 1)


def test_train_refuses_a_data_folder_and_a_calibration_simulation(lab, tmp_path, capsys):
    data = lab / "data" / "calibration.csv"
    refused(["train", data, "--out", lab / "data", "--overwrite"], lab, capsys, "holds other files (calibration.csv)")
    simulation = tmp_path / "sim"
    simulation.mkdir()
    for name in ("calibration.parquet", "styles.parquet"):
        (simulation / name).write_bytes(b"simulated")
    (simulation / "config.json").write_text('{"command": "simulate calibration"}')
    refused(["train", data, "--out", simulation, "--overwrite"], simulation, capsys, "holds a calibration simulation")


def test_simulate_calibration_into_a_model_leaves_the_model_as_it_was(lab, capsys):
    argv = ["simulate", "calibration", "--participants", "3", "--out", lab / "model", "--overwrite"]
    refused(argv, lab, capsys, f"--out {lab / 'model'} holds a MIND MELD model", "not a calibration simulation")
    assert main(["embed", str(lab / "model"), str(lab / "data" / "calibration.csv")]) == 0  # still a model


def test_the_study_commands_refuse_another_artifact_s_folder(lab, capsys):
    for argv in (
        ["simulate", "mindmeld-study", "--out", lab / "model"],
        ["simulate", "reciprocal-study", "--out", lab / "model", "--model", lab / "model", "--tasks", lab],
        ["simulate", "reciprocal-power", "--out", lab / "policy", "--model", lab / "model", "--tasks", lab],
        ["tasks", "build", "--out", lab / "model", "--overwrite"],
        ["demo", "--quick", "--out", lab / "data"],
        ["report", lab, "--out", lab / "policy", "--overwrite"],
        ["study", "export", lab, "--out", lab / "data", "--overwrite"],
    ):
        err = refused(argv, lab, capsys, "(nothing was written)")
        assert "holds a MIND MELD model" in err or "holds a policy folder" in err or "holds other files" in err


def test_report_and_export_refuse_their_own_kind_without_overwrite(tmp_path, capsys):
    report, export = tmp_path / "report", tmp_path / "export"
    for folder, name in ((report, "report_config.json"), (export, "study.json")):
        folder.mkdir()
        (folder / name).write_text('{"format": "mindmeld-lfd study export"}')
    refused(["report", tmp_path, "--out", report], tmp_path, capsys, f"--out {report} already holds a report")
    refused(["study", "export", tmp_path, "--out", export], tmp_path, capsys, "already holds a study export")


def test_a_study_folder_is_resumed_without_overwrite(lab, tmp_path, capsys, monkeypatch):
    from mindmeld_lfd.study import runner
    from mindmeld_lfd.study.study_config import StudyConfig

    ran = []

    def resumed(directory, config, **kwargs):
        ran.append(directory)
        return {"participants": {"complete": 3, "total": 3}}

    monkeypatch.setattr(runner, "run_study", resumed)
    study = tmp_path / "study"
    study.mkdir()
    (study / "config.json").write_text(json.dumps(StudyConfig().to_dict()))
    assert main(["simulate", "mindmeld-study", "--out", str(study), "--no-progress"]) == 0
    assert ran == [str(study)] and "3 of 3 participants complete" in capsys.readouterr().out
    refused(["simulate", "mindmeld-study", "--out", lab / "model"], lab, capsys, "holds a MIND MELD model")
    assert len(ran) == 1


# --------------------------------------------------------------- output files
def test_correct_never_writes_over_its_input_and_replaces_another_file_only_with_overwrite(lab, tmp_path, capsys):
    data = tmp_path / "people.parquet"
    gain_frame(tasks=2, steps=30).to_parquet(data, index=False)
    correct = ["correct", lab / "model", data, "--new"]
    refused([*correct, "--out", data, "--overwrite"], tmp_path, capsys, f"--out {data} is this command's input")
    old = tmp_path / "corrected.parquet"
    old.write_bytes(b"an earlier result")
    refused([*correct, "--out", old], tmp_path, capsys, f"--out {old} already exists", "pass --overwrite")
    assert main([*map(str, correct), "--out", str(old), "--overwrite"]) == 0
    assert len(pd.read_parquet(old)["corrected_0"]) == 300  # 5 people x 2 tasks x 30 steps


def test_study_dataset_refuses_an_existing_file_and_its_own_store(tmp_path, capsys):
    existing = tmp_path / "new_people.parquet"
    existing.write_bytes(b"a lab's data")
    refused(["study", "dataset", tmp_path, "--out", existing], tmp_path, capsys, "already exists", "--overwrite")
    store = tmp_path / "store.csv"  # a store file given with --db, named as the output would be
    store.write_bytes(b"SQLite")
    argv = ["study", "dataset", "--db", store, "--out", store, "--overwrite"]
    refused(argv, tmp_path, capsys, f"--out {store} is this command's input {store}")


# --------------------------------------------------------------- loading a model
def test_a_model_folder_of_another_kind_says_what_it_is(lab, capsys):
    data = lab / "data" / "calibration.csv"
    refused(["embed", lab / "policy", data], lab, capsys, f"{lab / 'policy'} is a policy folder (lfd policy state), "
            "not a MIND MELD model: give the folder `mindmeld-lfd train` wrote")  # fmt: skip
    refused(["evaluate", lab / "data", data], lab, capsys, "not a MIND MELD model directory (needs config.json")
