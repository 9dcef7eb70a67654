"""The task-set folder: its format, loading and refusing, the tasks CLI, and writes that lose nothing."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from task_fixtures import ROLLOUT_ARRAYS

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.tasks.io import FORMAT_VERSION, ROLLOUT_COLUMNS, load_task_set, write_task_set


# ------------------------------------------------------------ the folder
def test_write_then_load_round_trip(task_set, task_dir):
    back = load_task_set(task_dir)
    assert back.config == task_set.config
    assert back.oracle_config == task_set.oracle_config
    assert back.test_tasks == task_set.test_tasks
    for a, b in zip(task_set.tasks, back.tasks):
        assert (a.name, a.index, a.behaviour, a.outcome, a.practice) == (
            b.name,
            b.index,
            b.behaviour,
            b.outcome,
            b.practice,
        )
        assert a.scene == b.scene and a.parameters == b.parameters
        for name in ROLLOUT_ARRAYS:
            assert getattr(a.rollout, name).tobytes() == getattr(b.rollout, name).tobytes(), (a.name, name)


def test_folder_layout(task_dir):
    index = json.loads((task_dir / "tasks.json").read_text())
    assert index["format_version"] == FORMAT_VERSION
    assert index["config"]["seed"] == 0 and len(index["config"]["plan"]) == 16
    assert index["car"]["cruise_speed"] == 3.0
    assert {"cost_to_go", "horizon", "car", "switch_margin"} <= set(index["oracle_config"])
    assert len(index["tasks"]) == 16 and index["tasks"][0]["scene"]["name"] == "calibration_1"
    frame = pd.read_parquet(task_dir / "rollouts" / "task_01.parquet")
    assert list(frame.columns) == list(ROLLOUT_COLUMNS)
    assert len(frame) == index["tasks"][0]["steps"]


def _copy(task_dir, tmp_path):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(task_dir, target)
    return target


def test_load_refuses_missing_folder_and_index(tmp_path):
    with pytest.raises(DatasetError, match="no such folder"):
        load_task_set(tmp_path / "nothing")
    (tmp_path / "tasks.parquet").write_text("a file")
    with pytest.raises(DatasetError, match="tasks.parquet: a file, not a task-set folder"):
        load_task_set(tmp_path / "tasks.parquet")
    with pytest.raises(DatasetError, match=r"tasks\.json: missing"):
        load_task_set(tmp_path)


def test_load_refuses_another_format_version(task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    index = json.loads((folder / "tasks.json").read_text())
    index["format_version"] = 99
    (folder / "tasks.json").write_text(json.dumps(index))
    with pytest.raises(DatasetError, match=r"format version 99.*reads version 1"):
        load_task_set(folder)


def test_load_refuses_missing_rollout_table(task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    (folder / "rollouts" / "task_07.parquet").unlink()
    with pytest.raises(DatasetError, match=r"task_07\.parquet: missing rollout table of task 'task_07'"):
        load_task_set(folder)


def test_load_refuses_missing_column_and_wrong_length(task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    path = folder / "rollouts" / "task_03.parquet"
    frame = pd.read_parquet(path)
    frame.drop(columns=["optimal_label"]).to_parquet(path, index=False)
    with pytest.raises(DatasetError, match=r"task_03\.parquet: missing column 'optimal_label'"):
        load_task_set(folder)
    frame.iloc[:-1].to_parquet(path, index=False)
    with pytest.raises(DatasetError, match=r"task_03\.parquet: \d+ rows, but .* has \d+ steps"):
        load_task_set(folder)
    bad = frame.copy()
    bad.loc[5, "command"] = np.nan
    bad.to_parquet(path, index=False)
    with pytest.raises(DatasetError, match=r"row 6, column 'command'"):
        load_task_set(folder)


def test_interrupted_rebuild_is_refused(task_set, task_dir, tmp_path, monkeypatch):
    folder = _copy(task_dir, tmp_path)
    import mindmeld_lfd.tasks.io as io

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(io, "rollout_frame", fail)
    with pytest.raises(OSError):
        write_task_set(task_set, folder)
    with pytest.raises(DatasetError, match="not a .*complete.* task set"):
        load_task_set(folder)


# ------------------------------------------------------------ the command line
def test_cli_show_prints_every_task(task_dir, task_set, capsys):
    assert main(["tasks", "show", str(task_dir)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["task", "scene", "behaviour", "steps", "seconds", "outcome", "practice"]
    rows = [line.split() for line in out[1:17]]
    assert [r[0] for r in rows] == [t.name for t in task_set.tasks]
    assert [int(r[3]) for r in rows] == [t.rollout.length for t in task_set.tasks]
    assert [r[6] for r in rows] == ["yes"] * 4 + ["no"] * 12
    assert "test_1" in out[17]


def test_cli_errors_exit_2_with_one_line(tmp_path, capsys):
    assert main(["tasks", "show", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such folder" in err[0]


def test_cli_render_writes_a_contact_sheet(task_dir, tmp_path, capsys):
    import matplotlib.image

    out = tmp_path / "sheet.png"
    assert main(["tasks", "render", str(task_dir), "--out", str(out)]) == 0
    image = matplotlib.image.imread(out)
    assert image.shape[0] > 2000 and image.shape[1] > 1500
    # Not a blank page: the ball's orange appears.
    orange = (image[..., 0] > 0.9) & (image[..., 1] > 0.4) & (image[..., 1] < 0.6) & (image[..., 2] < 0.2)
    assert orange.sum() > 1000
    assert main(["tasks", "render", str(task_dir), "--out", str(tmp_path / "sheet.jpg")]) == 2


def test_cli_build_writes_a_loadable_folder(tmp_path, cache_dir, task_set, capsys):
    out = tmp_path / "built"
    assert main(["tasks", "build", "--out", str(out), "--seed", "0", "--cache-dir", str(cache_dir)]) == 0
    assert "wrote 16 calibration tasks" in capsys.readouterr().out
    back = load_task_set(out)
    assert [t.rollout.command.tobytes() for t in back.tasks] == [t.rollout.command.tobytes() for t in task_set.tasks]


# ------------------------------------------------------------ a refused or failed write loses nothing
def _snapshot(folder):
    """Every file under ``folder`` (hidden ones included) with its bytes; folders as None."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize(
    "obstacle, named",
    [
        ("rollouts-file", "rollouts: is a file"),
        ("index-folder", "tasks.json: is a folder"),
        ("table-folder", "task_05.parquet: is a folder"),
        ("index-tmp-folder", "tasks.json.tmp: is a folder"),
    ],
)
def test_write_task_set_refused_leaves_the_old_set_as_it_was(task_set, task_dir, tmp_path, obstacle, named):
    folder = _copy(task_dir, tmp_path)
    if obstacle == "rollouts-file":
        import shutil

        shutil.rmtree(folder / "rollouts")
        (folder / "rollouts").write_text("in the way")
    elif obstacle == "index-folder":
        (folder / "tasks.json").unlink()
        (folder / "tasks.json").mkdir()
    elif obstacle == "table-folder":
        (folder / "rollouts" / "task_05.parquet").unlink()
        (folder / "rollouts" / "task_05.parquet").mkdir()
    else:
        (folder / "tasks.json.tmp").mkdir()
    before = _snapshot(folder)
    with pytest.raises((DatasetError, OSError)) as refused:
        write_task_set(task_set, folder)
    assert _snapshot(folder) == before  # every old file still there, byte for byte
    assert isinstance(refused.value, DatasetError) and named in str(refused.value)
    if obstacle != "index-folder":
        assert before["tasks.json"] == (task_dir / "tasks.json").read_bytes()


def test_cli_build_refused_keeps_the_old_index(tmp_path, task_dir, cache_dir, capsys):
    folder = tmp_path / "T1"
    folder.mkdir()
    index = (task_dir / "tasks.json").read_bytes()
    (folder / "tasks.json").write_bytes(index)
    (folder / "rollouts").touch()
    build = ["tasks", "build", "--out", str(folder), "--seed", "0", "--cache-dir", str(cache_dir), "--overwrite"]
    assert main(build) == 2
    assert sorted(p.name for p in folder.iterdir()) == ["rollouts", "tasks.json"]
    assert (folder / "tasks.json").read_bytes() == index
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("mindmeld-lfd: error: ") and f"{folder / 'rollouts'}: is a file" in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_rebuild_over_an_old_set_replaces_every_file(task_set, task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    index = json.loads((folder / "tasks.json").read_text())
    index["test_tasks"] = []
    (folder / "tasks.json").write_text(json.dumps(index))
    stale = folder / "rollouts" / "task_09.parquet"
    pd.read_parquet(stale).iloc[:3].to_parquet(stale, index=False)
    write_task_set(task_set, folder)
    assert _snapshot(folder) == _snapshot(task_dir)  # no .tmp left, every table and the index as a fresh write
    assert len(load_task_set(folder).test_tasks) == len(task_set.test_tasks) == 1
