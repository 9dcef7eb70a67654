"""The `scene` command group."""

import subprocess
import sys

import pytest

from mindmeld_lfd.cli import main


def test_scene_list_shows_every_named_scene(capsys):
    assert main(["scene", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("calibration_1", "calibration_4", "test_1", "generated"):
        assert name in out
    assert "time limit" in out


def test_scene_render_writes_a_png(tmp_path):
    out = tmp_path / "scene.png"
    assert main(["scene", "render", "generated", "--seed", "2", "--difficulty", "0.3", "--out", str(out)]) == 0
    import matplotlib.image

    image = matplotlib.image.imread(out)
    assert image.shape[1] > 1.8 * image.shape[0] * 0.9 and image.shape[0] > 300


def test_user_mistakes_are_one_line_and_exit_2(tmp_path):
    for argv, word in (
        (["scene", "render", "nowhere", "--out", str(tmp_path / "a.png")], "unknown scene"),
        (["scene", "render", "calibration_1", "--seed", "1", "--out", str(tmp_path / "a.png")], "--seed"),
        (["scene", "render", "calibration_1", "--out", str(tmp_path / "a.jpg")], ".png"),
    ):
        proc = subprocess.run([sys.executable, "-m", "mindmeld_lfd.cli", *argv], capture_output=True, text=True)
        assert proc.returncode == 2, argv
        assert word in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "value, says",
    [
        ("nan", "--pixels-per-meter must be a finite number > 0, got nan"),
        ("inf", "--pixels-per-meter must be a finite number > 0, got inf"),
        ("0", "--pixels-per-meter must be a finite number > 0, got 0"),
        ("-3", "--pixels-per-meter must be a finite number > 0, got -3"),
        ("1e9", "at most 5,000 px a side is drawn; give --pixels-per-meter <= 119.04 for this 42 m view"),
        ("120", "--pixels-per-meter 120 would make the top-down view 5,040 x 5,040 px"),
    ],
)
def test_scene_render_refuses_a_bad_pixels_per_meter_naming_the_option(tmp_path, capsys, value, says):
    out = tmp_path / "scene.png"
    assert main(["scene", "render", "calibration_1", "--out", str(out), f"--pixels-per-meter={value}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0] and "pixels_per_meter" not in err[0]
    assert not out.exists()
