"""A population recorded over the real calibration tasks: reproducible, valid, and its styles measurable."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.style.participants import measure_dataset
from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
from mindmeld_lfd.tasks.dataset import from_frame, read_dataset
from mindmeld_lfd.tasks.io import write_task_set
from mindmeld_lfd.teachers import Population, record_calibration, simulate_population_calibration


@pytest.fixture(scope="module")
def task_set(tmp_path_factory):
    return build_task_set(CalibrationConfig(seed=0), cache_dir=tmp_path_factory.mktemp("oracle_cache"))


@pytest.fixture(scope="module")
def task_dir(task_set, tmp_path_factory):
    folder = tmp_path_factory.mktemp("tasks")
    write_task_set(task_set, folder)
    return folder


def test_population_is_reproducible_from_its_seed_and_prefix_stable():
    a, b = Population(10, seed=3).styles_frame(), Population(10, seed=3).styles_frame()
    pd.testing.assert_frame_equal(a, b)
    assert not np.allclose(a["gain"], Population(10, seed=4).styles_frame()["gain"])
    pd.testing.assert_frame_equal(Population(4, seed=3).styles_frame(), a.iloc[:4])
    assert {"participant", "gain", "delay", "log_gain", "tau", "motor_lag", "dead_band"} <= set(a.columns)
    assert np.allclose(a["log_gain"], np.log(a["gain"])) and np.array_equal(a["tau"], a["delay"])
    with pytest.raises(ConfigError, match="Population.n"):
        Population(0)


def test_recording_is_reproducible_and_valid(task_set):
    frame, styles = record_calibration(Population(3, seed=1), task_set, seed=2)
    again, _ = record_calibration(Population(3, seed=1), task_set, seed=2)
    pd.testing.assert_frame_equal(frame, again)
    other, _ = record_calibration(Population(3, seed=1), task_set, seed=3)
    assert not np.allclose(frame["label_0"], other["label_0"])
    dataset = from_frame(frame, "recorded")
    assert dataset.k == 1 and dataset.has_truth and dataset.participants == ["p001", "p002", "p003"]
    assert dataset.tasks() == sorted(t.name for t in task_set.tasks)  # practice tasks are recorded too
    assert len(frame) == 3 * sum(t.rollout.length for t in task_set.tasks)
    assert frame["label_0"].abs().max() <= 540.0
    assert styles["participant"].tolist() == dataset.participants


def test_default_population_styles_are_measured_with_rank_correlation_above_0_9(task_set):
    frame, styles = simulate_population_calibration(76, 0, task_set)
    practice = {t.name for t in task_set.practice_tasks}
    recorded = from_frame(frame)  # validated once (a 76-person frame takes seconds)
    dataset = recorded.subset(tasks=[t for t in recorded.tasks() if t not in practice])
    measured = measure_dataset(dataset).merge(styles, on="participant", suffixes=("", "_true"))
    assert len(measured) == 76
    assert spearmanr(measured["over_under"], measured["log_gain"])[0] >= 0.9
    assert spearmanr(measured["delay"], measured["tau"])[0] >= 0.9


def test_cli_simulate_then_measure_then_evaluate(task_dir, tmp_path, capsys):
    out = tmp_path / "sim"
    assert (
        main(
            [
                "simulate",
                "calibration",
                "--participants",
                "6",
                "--seed",
                "5",
                "--out",
                str(out),
                "--tasks",
                str(task_dir),
            ]
        )
        == 0
    )
    for name in ("calibration.parquet", "styles.parquet", "config.json", "teachers.png"):
        assert (out / name).stat().st_size > 0
    assert read_dataset(out / "calibration.parquet").participants == [f"p00{i}" for i in range(1, 7)]
    assert json.loads((out / "config.json").read_text())["participants"] == 6
    capsys.readouterr()

    assert main(["style", "measure", str(out / "calibration.parquet"), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["participant"] for r in rows] == [f"p00{i}" for i in range(1, 7)]
    assert set(rows[0]) == {"participant", "over_under", "delay", "note"} and rows[0]["note"] == ""
    styles = pd.read_parquet(out / "styles.parquet")
    assert spearmanr([r["over_under"] for r in rows], styles["log_gain"])[0] > 0.7

    assert main(["style", "measure", str(out / "calibration.parquet")]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split() == ["participant", "over_under", "delay"] and len(table) == 7

    assert main(["style", "evaluate", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Spearman" in printed and (out / "style_evaluation.png").stat().st_size > 0


def test_cli_measure_without_truth_exits_2_with_one_line(tmp_path, capsys):
    frame = pd.DataFrame(
        {
            "participant": "a",
            "task": "t",
            "step": np.arange(20),
            "time": np.arange(20) * 0.1,
            "label_0": np.sin(np.arange(20)),
        }
    )
    path = tmp_path / "no_truth.csv"
    frame.to_csv(path, index=False)
    assert main(["style", "measure", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truth" in err[0]
    assert main(["style", "evaluate", str(tmp_path)]) == 2
    assert (
        main(["simulate", "calibration", "--participants", "0", "--out", str(tmp_path / "x"), "--tasks", str(tmp_path)])
        == 2
    )


def test_population_seeds_are_32_bit_whole_numbers_and_small_seeds_keep_their_people():
    # the same people as ever for a small seed (every recorded result comes from such seeds)
    assert Population(3, 0).styles[0].gain == 1.0366959534133469
    assert Population(3, 0).teacher(1).seed == 2077960003
    assert Population(1, 2**32 - 1).styles  # the largest seed
    for seed in (2**32, 2**32 + 2, -1):  # 2**32 would be the people of seed 0, 2**32 + 2 those of seed 2
        with pytest.raises(ConfigError, match=r"Population.seed must be a whole number in 0\.\.4294967295"):
            Population(3, seed)
    with pytest.raises(ConfigError, match="Population.seed"):
        Population(3, True)


def _snapshot(folder):
    """Every file under ``folder`` (hidden ones included) with its bytes; folders as None."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


# ------------------------------------------------------------ simulate calibration writes all four files or none
SIMULATE_OUTPUTS = ("calibration.parquet", "styles.parquet", "config.json", "teachers.png")


def _simulate(task_dir, out, seed=0, overwrite=False):
    return main(
        ["simulate", "calibration", "--participants", "2", "--seed", str(seed), "--tasks", str(task_dir)]
        + ["--out", str(out)]
        + (["--overwrite"] if overwrite else [])
    )


@pytest.mark.parametrize("in_the_way", SIMULATE_OUTPUTS)
def test_cli_simulate_calibration_refuses_a_folder_in_the_way_and_writes_nothing(
    task_dir, tmp_path, capsys, in_the_way
):
    out = tmp_path / "OUT"
    out.mkdir()
    for name in SIMULATE_OUTPUTS:  # a previous run's files, and a folder where one of them goes
        if name == in_the_way:
            (out / name).mkdir()
        else:
            (out / name).write_bytes(b"previous run: " + name.encode())
    before = _snapshot(out)
    assert _simulate(task_dir, out, overwrite=True) == 2
    assert _snapshot(out) == before  # 3 old files byte for byte, no new or temporary file
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{out / in_the_way} is a folder" in err[0] and "nothing was written" in err[0]


def test_cli_simulate_calibration_failed_write_keeps_the_previous_run(task_dir, tmp_path, capsys, monkeypatch):
    import errno

    import mindmeld_lfd.teachers.figures as figures

    out = tmp_path / "OUT"
    assert _simulate(task_dir, out, seed=0) == 0
    first = _snapshot(out)
    assert sorted(first) == sorted(SIMULATE_OUTPUTS)
    plot = figures.plot_teachers

    def refused(frame, styles, path, **kwargs):  # the last of the four files fails, half written
        plot(frame, styles, path, **kwargs)
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(figures, "plot_teachers", refused)
    capsys.readouterr()
    assert _simulate(task_dir, out, seed=1, overwrite=True) == 2
    assert "Permission denied" in capsys.readouterr().err
    assert _snapshot(out) == first  # seed 0's labels and styles, together; no temporary file left
    fresh = tmp_path / "new" / "run"
    assert _simulate(task_dir, fresh, seed=1) == 2
    assert not (tmp_path / "new").exists()  # the folders it created are gone again
    monkeypatch.setattr(figures, "plot_teachers", plot)
    assert _simulate(task_dir, out, seed=1, overwrite=True) == 0
    second = _snapshot(out)
    assert sorted(second) == sorted(SIMULATE_OUTPUTS)
    assert all(second[name] != first[name] for name in ("calibration.parquet", "styles.parquet", "config.json"))
    assert json.loads(second["config.json"])["seed"] == 1
