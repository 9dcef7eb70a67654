"""`scene render` and `style evaluate` write one picture each: over an existing file only with --overwrite (status
2, one line and the file unchanged without it; ``cli.outputs.check_output_file``)."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "meld"))
from meld_fixtures import gain_frame  # noqa: E402
from test_cli_outputs import refused  # noqa: E402

from mindmeld_lfd.cli import main  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def _replaced(argv, out: Path, capsys) -> None:
    """``argv`` over an existing ``out``: refused without --overwrite, the file replaced by a PNG with it."""
    out.write_bytes(b"an earlier picture")
    refused(argv, out.parent, capsys, f"--out {out} already exists", "pass --overwrite", "(nothing was written)")
    assert out.read_bytes() == b"an earlier picture"
    assert main([*map(str, argv), "--overwrite"]) == 0
    assert out.read_bytes()[:8] == PNG and out.stat().st_size > 10_000


def test_scene_render_replaces_a_picture_only_with_overwrite(tmp_path, capsys):
    out = tmp_path / "scene.png"
    _replaced(["scene", "render", "generated", "--seed", "2", "--out", out, "--pixels-per-meter", "4"], out, capsys)


def test_style_evaluate_replaces_its_figure_only_with_overwrite(tmp_path, capsys):
    gain_frame({"a": 0.5, "b": 0.9, "c": 1.3, "d": 1.8}, tasks=2, steps=60).to_parquet(tmp_path / "calibration.parquet")
    styles = {"participant": ["a", "b", "c", "d"], "log_gain": np.log([0.5, 0.9, 1.3, 1.8]), "tau": [0, 0.1, 0.2, 0.3]}
    pd.DataFrame(styles).to_parquet(tmp_path / "styles.parquet")
    _replaced(["style", "evaluate", tmp_path], tmp_path / "style_evaluation.png", capsys)  # its default --out
    other = tmp_path / "elsewhere.png"
    _replaced(["style", "evaluate", tmp_path, "--out", other], other, capsys)
    assert main(["style", "evaluate", str(tmp_path), "--out", str(tmp_path / "e.jpg")]) == 2
