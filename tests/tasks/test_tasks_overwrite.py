"""`tasks build --overwrite` replaces a task set whole (a rollout of a task the new set lacks goes; a file of no
task set stays), and `tasks render` writes over an existing contact sheet only with --overwrite."""

import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cli"))
from test_cli_outputs import refused  # noqa: E402

from mindmeld_lfd.cli import main  # noqa: E402
from mindmeld_lfd.tasks.io import load_task_set  # noqa: E402


def test_build_overwrite_removes_a_rollout_the_new_set_lacks(task_dir, cache_dir, tmp_path, task_set):
    folder = tmp_path / "tasks"
    shutil.copytree(task_dir, folder)
    stale = folder / "rollouts" / "task_99.parquet"
    shutil.copy(folder / "rollouts" / "task_01.parquet", stale)
    (folder / "notes.txt").write_text("the lab's notes")
    (folder / "contact_sheet.png").write_bytes(b"the old set's contact sheet")  # tasks render's default, beside it
    build = ["tasks", "build", "--out", str(folder), "--seed", "0", "--cache-dir", str(cache_dir), "--overwrite"]
    assert main(build) == 0
    assert not stale.exists() and len(list((folder / "rollouts").iterdir())) == len(task_set.tasks) == 16
    assert (folder / "notes.txt").read_text() == "the lab's notes" and not (folder / "contact_sheet.png").exists()
    assert [t.name for t in load_task_set(folder).tasks] == [t.name for t in task_set.tasks]


def test_render_replaces_a_contact_sheet_only_with_overwrite(task_dir, tmp_path, capsys):
    out = tmp_path / "sheet.png"
    out.write_bytes(b"an earlier sheet")
    render = ["tasks", "render", task_dir, "--out", out]
    refused(render, tmp_path, capsys, f"--out {out} already exists", "pass --overwrite", "(nothing was written)")
    assert out.read_bytes() == b"an earlier sheet"
    assert main([*map(str, render), "--overwrite"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 100_000
