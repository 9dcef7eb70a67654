"""The command line's error contract: a user mistake is one line and status 2, a bug one line, status 1 and
a traceback file."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mindmeld_lfd.cli.scene as scene_commands
from mindmeld_lfd.cli import INTERNAL_ERROR, USAGE_ERROR, main


def test_an_internal_error_is_one_line_naming_the_traceback_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MINDMELD_LFD_CACHE", str(tmp_path / "cache"))

    def broken(args):
        return {}["no such key"] + 1  # a bug of ours

    monkeypatch.setattr(scene_commands, "_scene_list", broken)
    assert main(["scene", "list"]) == INTERNAL_ERROR
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mindmeld-lfd: internal error: KeyError")
    files = list((tmp_path / "cache" / "crash").iterdir())
    assert len(files) == 1 and str(files[0]) in err
    text = files[0].read_text()
    assert "Traceback (most recent call last)" in text and "no such key" in text and "'scene', 'list'" in text
    assert f"numpy {np.__version__}" in text.splitlines()[0]  # the software, for the bug report


def test_a_database_url_s_password_lands_in_no_message_and_no_crash_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MINDMELD_LFD_CACHE", str(tmp_path / "cache"))
    url = "postgresql+psycopg://lab:s3cret@db.example:badport/study"  # a port that is not a number
    assert main(["report", "--db", url, "--out", str(tmp_path / "r")]) == USAGE_ERROR
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot read database URL" in err and "lab:***@db.example" in err, err
    assert "s3cret" not in err and not (tmp_path / "r").exists()

    from mindmeld_lfd.cli import _write_traceback  # a bug met while a --db URL was given: its traceback file

    try:
        raise RuntimeError(f"while opening {url}")
    except RuntimeError:
        written = _write_traceback(["report", "--db", url])
    text = written.read_text()  # the command line and the exception both quote the URL
    assert "s3cret" not in text and text.count("lab:***@db.example") == 2, text


def test_an_output_path_the_system_refuses_is_a_user_mistake(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    assert main(["scene", "render", "calibration_1", "--out", str(blocker / "scene.png")]) == USAGE_ERROR
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mindmeld-lfd: error: ") and str(blocker) in err


@pytest.mark.parametrize(
    ("error", "status", "says"),
    [
        (OSError(28, "No space left on device", "out/x.parquet"), USAGE_ERROR, "free some space or write elsewhere"),
        (OSError(30, "Read-only file system", "out/x.parquet"), USAGE_ERROR, "free some space or write elsewhere"),
        (OSError(5, "Input/output error"), INTERNAL_ERROR, "internal error: OSError"),
    ],
)
def test_a_full_disk_is_one_line_not_a_bug_of_ours(error, status, says, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MINDMELD_LFD_CACHE", str(tmp_path / "cache"))

    def full(args):
        raise error

    monkeypatch.setattr(scene_commands, "_scene_list", full)
    assert main(["scene", "list"]) == status
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err
    assert (status == USAGE_ERROR) == err.startswith(f"mindmeld-lfd: error: out/x.parquet: {error.strerror}")


def test_the_module_runs_as_a_program_from_any_folder(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mindmeld_lfd.cli", "scene", "render", "no_such_scene", "--out", "x.png"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == USAGE_ERROR, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "no_such_scene" in proc.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("command", ["scene", "expert", "tasks", "simulate", "style", "train", "evaluate", "demo"])
def test_every_command_group_is_registered(command, capsys):
    with pytest.raises(SystemExit) as raised:
        main([command, "--help"])
    assert raised.value.code == 0 and command in capsys.readouterr().out


def test_the_version_names_the_numerical_libraries_for_a_bug_report(capsys):
    import torch

    from mindmeld_lfd import __version__

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    out = capsys.readouterr().out.strip()
    assert stop.value.code == 0 and out.startswith(f"mindmeld-lfd {__version__} (Python ")
    assert f"numpy {np.__version__}" in out and f"torch {torch.__version__}" in out


HEAVY = ("torch", "pandas", "scipy", "sqlalchemy", "matplotlib", "fastapi", "sklearn")


def test_help_and_a_usage_mistake_start_without_the_numerical_libraries(tmp_path):
    """A command whose options need a layer builds them when it is asked for, so `--help` and a mistake in
    another command cost no torch / pandas import (5-6 s before, 0.5 s after)."""
    probe = (
        "import sys\n"
        "from mindmeld_lfd.cli import main\n"
        "try:\n"
        "    main(sys.argv[1:])\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print('loaded:', sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    for argv in (["--help"], ["simulate", "--help"], ["train", "data.parquet", "--epochs", "many"]):
        proc = subprocess.run([sys.executable, "-c", probe, *argv], capture_output=True, text=True, cwd=tmp_path)
        assert "loaded: []" in proc.stdout, (argv, proc.stdout[-300:], proc.stderr[-300:])
    assert "--epochs" in proc.stderr and proc.stderr.count("\n") == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["embed", "no_model", "data.parquet"],
        ["correct", "no_model", "data.parquet", "--out", "x.parquet"],
        ["evaluate", "no_model", "data.parquet"],
        ["coach", "no_model", "data.parquet"],
        ["simulate", "reciprocal-study", "--model", "no_model", "--tasks", "t", "--out", "o"],
    ],
)
def test_a_wrong_model_folder_is_answered_before_torch_is_imported(argv, tmp_path):
    """The model folder's two files are looked for first (meld/model_files.py): 2.5 s instead of 7.7 s."""
    probe = (
        "import sys\n"
        "from mindmeld_lfd.cli import main\n"
        "code = main(sys.argv[1:])\n"
        "print('loaded:', 'torch' in sys.modules, 'exit', code)\n"
    )
    proc = subprocess.run([sys.executable, "-c", probe, *argv], capture_output=True, text=True, cwd=tmp_path)
    assert "loaded: False exit 2" in proc.stdout, (proc.stdout[-300:], proc.stderr[-300:])
    assert "no_model: not a MIND MELD model directory (needs config.json and weights.pt" in proc.stderr
    assert proc.stderr.count("\n") == 1 and not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["simulate", "mindmeld-study", "--help"], "--warm-trainable {all,last_conv,head}"),
        (["simulate", "reciprocal-study", "--help"], "--learner-step"),
        (["simulate", "reciprocal-power", "--help"], "--replications"),
        (["bot", "--help"], "--protocol {mindmeld-calibration,"),
    ],
)
def test_the_commands_built_on_demand_show_their_options(argv, option, capsys):
    with pytest.raises(SystemExit) as raised:
        main(argv)
    assert raised.value.code == 0 and option in capsys.readouterr().out


def test_a_command_built_on_demand_parses_its_defaults_from_the_layer():
    from mindmeld_lfd.cli import build_parser
    from mindmeld_lfd.study.study_config import StudyConfig

    args = build_parser().parse_args(["simulate", "mindmeld-study", "--out", "x"])
    d = StudyConfig()
    assert (args.iterations, args.meld_epochs, args.policy_epochs, args.warm_trainable) == (
        d.iterations,
        d.meld_epochs,
        d.policy_epochs,
        d.warm_trainable,
    )
    assert args.handler.__name__ == "_simulate_study"
    with pytest.raises(SystemExit) as raised:
        build_parser().parse_args(["simulate", "mindmeld-study", "--out", "x", "--warm-trainable", "some"])
    assert raised.value.code == 2


@pytest.mark.parametrize(
    "argv",
    [
        ["expert", "check", "--scenes", "0", "--cache-dir"],
        ["tasks", "build", "--out", "tasks", "--cache-dir"],
        ["simulate", "calibration", "--out", "sim", "--cache-dir"],
        ["simulate", "mindmeld-study", "--out", "study", "--cache-dir"],
        ["demo", "--quick", "--out", "demo", "--cache-dir"],
        ["tasks", "build", "--out"],
        ["simulate", "calibration", "--out"],
        ["simulate", "mindmeld-study", "--out"],
        ["demo", "--quick", "--out"],
        ["train", "data.csv", "--out"],
        ["serve", "--cache-dir"],
        ["bot", "--url", "http://127.0.0.1:1", "--token", "t", "--cache-dir"],
        ["simulate", "reciprocal-study", "--model", "m", "--tasks", "t", "--out"],
        ["simulate", "reciprocal-power", "--model", "m", "--tasks", "t", "--out"],
    ],
    ids=lambda argv: " ".join(argv[:2] + argv[-1:]),
)
def test_a_folder_to_write_that_is_a_file_is_refused_before_any_work(argv, tmp_path, monkeypatch, capsys):
    """`expert check --cache-dir FILE` failed only after driving every scene, `train --out FILE` after training."""
    monkeypatch.chdir(tmp_path)
    Path("notes.txt").write_text("mine")
    with pytest.raises(SystemExit) as raised:
        main([*argv, "notes.txt"])
    err = capsys.readouterr().err.strip()
    assert raised.value.code == USAGE_ERROR and len(err.splitlines()) == 1
    assert argv[-1] in err and "notes.txt is a file, not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"] and Path("notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "mindmeld-study", "--out", "study", "--workers"],
        ["simulate", "reciprocal-study", "--model", "m", "--tasks", "t", "--out", "r", "--jobs"],
        ["simulate", "reciprocal-power", "--model", "m", "--tasks", "t", "--out", "p", "--jobs"],
    ],
    ids=lambda argv: f"{argv[1]} {argv[-1]}",
)
@pytest.mark.parametrize("count", ["0", "-2", "two"])
def test_a_process_count_below_one_is_refused_before_any_work(argv, count, tmp_path, monkeypatch, capsys):
    """The power command ran serially on --jobs 0 or -2 without a word."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as raised:
        main([*argv, count])
    err = capsys.readouterr().err.strip()
    assert raised.value.code == USAGE_ERROR and len(err.splitlines()) == 1
    assert argv[-1] in err and "an integer >= 1" in err and list(tmp_path.iterdir()) == []
