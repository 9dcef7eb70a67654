"""Bad input at the command line: status 2, one line naming the file/row/column or option, nothing written."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "meld"))
from meld_fixtures import gain_frame  # noqa: E402

from mindmeld_lfd.cli import USAGE_ERROR, main  # noqa: E402


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_input_model")
    data = root / "calibration.csv"
    gain_frame(tasks=4, steps=30).to_csv(data, index=False)
    assert main(["train", str(data), "--out", str(root / "model"), "--epochs", "2", "--quiet"]) == 0
    return root / "model"


def _files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


def run_refused(argv: list[str], folder: Path, capsys, *needles: str) -> str:
    """Run the CLI; assert status 2, one stderr line holding every needle, and no new file under folder."""
    before = _files(folder)
    capsys.readouterr()
    status = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert status == USAGE_ERROR, err
    assert len(err.splitlines()) == 1 and err.startswith("mindmeld-lfd: error: "), err
    for needle in needles:
        assert needle in err, (needle, err)
    assert "Traceback" not in err and captured.out == ""
    assert _files(folder) == before, "a refused command wrote files"
    return err


def _csv(folder: Path, frame: pd.DataFrame, name: str = "data.csv") -> Path:
    path = folder / name
    frame.to_csv(path, index=False)
    return path


def test_interleaved_tasks_with_a_decreasing_time(tmp_path, capsys):
    frame = gain_frame({"p": 1.2}, tasks=2, steps=6)
    # the two tasks' rows alternate, and task_01's time goes back at its 4th step (given row 8)
    frame = pd.concat([frame.iloc[:6], frame.iloc[6:]]).iloc[[0, 6, 1, 7, 2, 8, 3, 9, 4, 10, 5, 11]]
    frame.loc[frame.index[7], "time"] = 0.05
    path = _csv(tmp_path, frame)
    for argv in (["style", "measure", str(path)], ["train", str(path), "--out", str(tmp_path / "m")]):
        run_refused(argv, tmp_path, capsys, str(path), "row 8, column 'time'", "task 'task_01'")


def test_infinite_truth(tmp_path, capsys):
    frame = gain_frame({"p": 1.2, "q": 0.8}, tasks=2, steps=10)
    frame.loc[13, "truth_0"] = math.inf
    path = _csv(tmp_path, frame)
    run_refused(["train", str(path), "--out", str(tmp_path / "m")], tmp_path, capsys, "row 14, column 'truth_0'")


def test_a_loss_that_overflows_stops_training(tmp_path, capsys):
    path = _csv(tmp_path, gain_frame(tasks=2, steps=20))
    run_refused(
        ["train", str(path), "--out", str(tmp_path / "m"), "--label-scale", "1e-30", "--quiet"],
        tmp_path,
        capsys,
        "training stopped at epoch 1",
        "not a finite number",
        "label_scale",
    )


@pytest.mark.parametrize("value", ["nan", "inf", "0", "-1"])
def test_label_scale_out_of_range(tmp_path, capsys, value):
    path = _csv(tmp_path, gain_frame(tasks=2, steps=20))
    run_refused(
        ["train", str(path), "--out", str(tmp_path / "m"), "--label-scale", value],
        tmp_path,
        capsys,
        f"--label-scale must be a finite number > 0 (540 for wheel degrees), got {float(value)}",
    )


def test_boolean_labels(tmp_path, capsys):
    frame = gain_frame({"p": 1.0}, tasks=2, steps=10)
    frame["label_0"] = frame["label_0"] > 0
    path = tmp_path / "bool.parquet"
    frame.to_parquet(path, index=False)
    run_refused(["style", "measure", str(path)], tmp_path, capsys, "row 1, column 'label_0'", "a boolean")


def test_non_numeric_corrected_labels(tmp_path, capsys, model_dir):
    frame = gain_frame({"p": 1.0}, tasks=2, steps=10)
    frame["corrected_0"] = frame["label_0"].astype(object)
    frame.loc[4, "corrected_0"] = "left"
    path = _csv(tmp_path, frame)
    run_refused(
        ["evaluate", str(model_dir), str(path)], tmp_path, capsys, "row 5, column 'corrected_0'", "not a number"
    )


def test_header_only_file(tmp_path, capsys, model_dir):
    path = _csv(tmp_path, gain_frame(tasks=1, steps=5).iloc[:0])
    for argv in (
        ["embed", str(model_dir), str(path)],
        ["evaluate", str(model_dir), str(path)],
        ["train", str(path), "--out", str(tmp_path / "m")],
        ["correct", str(model_dir), str(path), "--out", str(tmp_path / "c.csv")],
    ):
        run_refused(argv, tmp_path, capsys, str(path), "no data rows")


def test_exclude_edges_longer_than_a_task(tmp_path, capsys, model_dir):
    path = _csv(tmp_path, gain_frame({"newcomer": 1.1}, tasks=4, steps=30))
    run_refused(
        ["evaluate", str(model_dir), str(path), "--exclude-edges", "15"],
        tmp_path,
        capsys,
        "exclude_edges = (15, 15)",
        "(30 steps)",
        "at most 14",
    )
    capsys.readouterr()
    assert main(["evaluate", str(model_dir), str(path), "--exclude-edges", "14", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["participants"][0]["n_scored"] == 2 * 2  # 2 scored tasks x 2 steps


@pytest.mark.parametrize(
    "w, shown",
    [([0.5], "[0.5]"), ([0.1, 0.2, 0.3], "[0.1, 0.2, 0.3]"), (["a", "b"], "['a', 'b']"), ([float("nan"), 0.0], "NaN")],
)
def test_embeddings_json_of_the_wrong_shape_or_type(tmp_path, capsys, model_dir, w, shown):
    data = _csv(tmp_path, gain_frame({"newcomer": 1.1}, tasks=2, steps=20))
    embeddings = tmp_path / "w.json"
    embeddings.write_text(json.dumps({"newcomer": {"w": w}}))
    err = run_refused(
        ["correct", str(model_dir), str(data), "--out", str(tmp_path / "out.csv"), "--embeddings", str(embeddings)],
        tmp_path,
        capsys,
        str(embeddings),
        "'newcomer'",
        "2 numbers",
    )
    assert shown in err or shown == "NaN" and "nan" in err.lower()


def test_embeddings_file_that_is_not_an_object(tmp_path, capsys, model_dir):
    data = _csv(tmp_path, gain_frame({"newcomer": 1.1}, tasks=2, steps=20))
    for text, needle in (("[1, 2]", "a JSON list"), ("{not json", "not readable as JSON")):
        embeddings = tmp_path / "w.json"
        embeddings.write_text(text)
        run_refused(
            ["correct", str(model_dir), str(data), "--out", str(tmp_path / "o.csv"), "--embeddings", str(embeddings)],
            tmp_path,
            capsys,
            needle,
        )


def _copy_model(model_dir: Path, folder: Path) -> Path:
    copy = folder / "model_copy"
    copy.mkdir()
    for f in model_dir.iterdir():
        (copy / f.name).write_bytes(f.read_bytes())
    return copy


def test_model_with_a_missing_key(tmp_path, capsys, model_dir):
    copy = _copy_model(model_dir, tmp_path)
    meta = json.loads((copy / "config.json").read_text())
    del meta["label_scale"]
    (copy / "config.json").write_text(json.dumps(meta))
    data = _csv(tmp_path, gain_frame(tasks=2, steps=20))
    run_refused(["evaluate", str(copy), str(data)], tmp_path, capsys, "config.json", "missing key 'label_scale'")


@pytest.mark.parametrize("content", [b"not a torch file", b""])
def test_model_with_corrupt_weights(tmp_path, capsys, model_dir, content):
    copy = _copy_model(model_dir, tmp_path)
    (copy / "weights.pt").write_bytes(content)
    data = _csv(tmp_path, gain_frame(tasks=2, steps=20))
    run_refused(["embed", str(copy), str(data)], tmp_path, capsys, "weights.pt", "not a PyTorch weights file")


def test_model_weights_of_another_shape(tmp_path, capsys, model_dir):
    copy = _copy_model(model_dir, tmp_path)
    meta = json.loads((copy / "config.json").read_text())
    meta["config"]["hidden_size"] = 5
    (copy / "config.json").write_text(json.dumps(meta))
    data = _csv(tmp_path, gain_frame(tasks=2, steps=20))
    run_refused(["embed", str(copy), str(data)], tmp_path, capsys, "not the weights of this model", "size mismatch")


def test_one_task_per_participant_says_there_was_no_held_out_data(tmp_path, capsys):
    path = _csv(tmp_path, gain_frame(tasks=1, steps=30))
    assert main(["train", str(path), "--out", str(tmp_path / "m"), "--epochs", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "held-out L2" not in out and "training L2" in out and "no held-out tasks" in out
    assert json.loads((tmp_path / "m" / "config.json").read_text())["history"]["validation"] == "training rows"
    path = _csv(tmp_path, gain_frame(tasks=3, steps=30), "three.csv")
    assert main(["train", str(path), "--out", str(tmp_path / "m3"), "--epochs", "2", "--quiet"]) == 0
    assert "held-out L2" in capsys.readouterr().out


def test_style_measures_say_who_was_left_out(tmp_path, capsys):
    with_truth = gain_frame({"a": 0.5, "b": 0.9, "c": 1.3, "d": 1.8}, tasks=3, steps=60)
    without = gain_frame({"x_no_truth": 1.0}, tasks=3, steps=60).assign(truth_0=np.nan)
    frame = pd.concat([with_truth, without], ignore_index=True)
    frame.to_parquet(tmp_path / "calibration.parquet", index=False)
    styles = pd.DataFrame(
        {
            "participant": ["a", "b", "c", "d", "x_no_truth"],
            "log_gain": np.log([0.5, 0.9, 1.3, 1.8, 1.0]),
            "tau": [0.0, 0.1, 0.2, 0.3, 0.0],
        }
    )
    styles.to_parquet(tmp_path / "styles.parquet", index=False)
    capsys.readouterr()
    assert main(["style", "measure", str(tmp_path / "calibration.parquet")]) == 0
    captured = capsys.readouterr()
    assert "3 task(s) without truth left out" in captured.err and "x_no_truth" in captured.err
    assert "x_no_truth" not in captured.out and len(captured.out.strip().splitlines()) == 1 + 4
    assert main(["style", "evaluate", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines()[0] == "4 participants"
    assert "x_no_truth" in captured.err


NEGATIVE_SEEDS = [
    ["scene", "render", "generated", "--seed", "-1", "--out", "g.png"],
    ["expert", "check", "--scenes", "1", "--seed", "-1"],
    ["tasks", "build", "--seed", "-1", "--out", "tasks"],
    ["simulate", "calibration", "--seed", "-1", "--out", "sim"],
    ["simulate", "mindmeld-study", "--seed", "-1", "--out", "study"],
    ["simulate", "reciprocal-study", "--seed", "-1", "--out", "r", "--model", "m", "--tasks", "t"],
    ["simulate", "reciprocal-power", "--seed", "-1", "--out", "p", "--model", "m", "--tasks", "t"],
    ["train", "data.csv", "--seed", "-1", "--out", "model"],
    ["coach", "model", "data.csv", "--seed", "-1"],
    ["serve", "--task-seed", "-1"],
    ["serve", "--seed", "-1"],
    ["bot", "--url", "http://127.0.0.1:1", "--token", "t", "--seed", "-1"],
    ["demo", "--quick", "--seed", "-1", "--out", "demo"],
]


@pytest.mark.parametrize("argv", NEGATIVE_SEEDS, ids=lambda argv: " ".join(argv[:2]))
def test_a_negative_seed_is_a_usage_error_before_anything_runs(argv, tmp_path, monkeypatch, capsys):
    """numpy's generators refuse a negative seed; every command says so in one line (it was an internal error,
    status 1, after the demo had written its first figures)."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as raised:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert raised.value.code == USAGE_ERROR and len(err.splitlines()) == 1
    assert "seed" in err and "integer in 0..2**32-1 (4294967295), got -1" in err
    assert _files(tmp_path) == set()


@pytest.mark.parametrize("argv", NEGATIVE_SEEDS, ids=lambda argv: " ".join(argv[:2]))
def test_a_seed_of_2_32_or_more_is_a_usage_error_before_anything_runs(argv, tmp_path, monkeypatch, capsys):
    """Seeds are drawn from 32-bit words: 2**32 would be seed 0 again (and 10**12 overflowed the policy's torch
    seed after the calibration group had run); every command refuses it in one line."""
    monkeypatch.chdir(tmp_path)
    from mindmeld_lfd.cli.parser import seed_argument

    assert seed_argument(str(2**32 - 1)) == 2**32 - 1
    for seed in (2**32, 10**12):
        with pytest.raises(SystemExit) as raised:
            main([str(seed) if a == "-1" else a for a in argv])
        err = capsys.readouterr().err.strip()
        assert raised.value.code == USAGE_ERROR and len(err.splitlines()) == 1
        assert f"integer in 0..2**32-1 (4294967295), got {seed}" in err
    assert _files(tmp_path) == set()


def test_train_semantic_with_too_few_participants_writes_nothing_and_trains_nothing(tmp_path, capsys, monkeypatch):
    """The coach's quartiles need 4 calibration participants: `train --semantic` on 3 says so before training (it
    wrote config.json and weights.pt, then failed on the coach with "need 3+")."""
    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.reciprocal.coach import MIN_CALIBRATION_PARTICIPANTS

    assert MIN_CALIBRATION_PARTICIPANTS == 4
    path = _csv(tmp_path, gain_frame({"a": 0.8, "b": 1.2, "c": 1.6}, tasks=2, steps=20))

    def no_training(*args, **kwargs):
        raise AssertionError("trained before finding that the coach cannot be fitted")

    monkeypatch.setattr(MindMeld, "fit", no_training)
    run_refused(
        ["train", str(path), "--out", str(tmp_path / "ms"), "--epochs", "1", "--semantic", "--quiet"],
        tmp_path,
        capsys,
        str(path),
        "only 3 participant(s)",
        "at least 4 participants",
        "--semantic",
    )


def test_train_semantic_whose_coach_fails_after_training_writes_nothing(tmp_path, capsys):
    """4 people who all over-correct: the model trains, the over/under boundary cannot be fitted; no model folder."""
    path = _csv(tmp_path, gain_frame({"a": 1.2, "b": 1.4, "c": 1.6, "d": 1.8}, tasks=2, steps=20))
    argv = ["train", str(path), "--out", str(tmp_path / "ms"), "--epochs", "1", "--semantic", "--quiet"]
    argv += ["--style-coupling", "affine_residual", "--half-width", "2"]
    run_refused(argv, tmp_path, capsys, "fall in one category")
    assert not (tmp_path / "ms").exists()


def test_coach_states_the_same_participant_minimum_as_train(tmp_path, capsys, model_dir):
    path = _csv(tmp_path, gain_frame({"a": 0.8, "b": 1.2, "c": 1.6}, tasks=2, steps=30))
    run_refused(
        ["coach", str(model_dir), str(path), "--calibration", str(path)],
        tmp_path,
        capsys,
        "only 3 participant(s)",
        "at least 4 participants",
    )


def test_exclude_edges_names_the_limit_of_the_shortest_scored_task(tmp_path, capsys, model_dir):
    """The suggested --exclude-edges works at once (it named the first too-short task: at most 19, then 14, ...)."""
    from meld_fixtures import smooth_truth, task_frame

    lengths = {"newcomer": [40, 40, 40, 30], "other": [40, 40, 25, 21]}  # the last two of each are scored
    frames = []
    for person, steps in lengths.items():
        for task, n in enumerate(steps):
            o = smooth_truth(task, n, 1)
            frames.append(task_frame(person, task, 1.1 * o, o))
    path = _csv(tmp_path, pd.concat(frames, ignore_index=True))
    for too_many in ("5000", "15", "11"):
        err = run_refused(
            ["evaluate", str(model_dir), str(path), "--exclude-edges", too_many],
            tmp_path,
            capsys,
            "task 'task_03' of participant 'other' (21 steps)",
            "shortest scored task",
            "at most 10)",
        )
        assert f"exclude_edges = ({too_many}, {too_many})" in err
    capsys.readouterr()
    assert main(["evaluate", str(model_dir), str(path), "--exclude-edges", "10", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["participants"]
    assert [r["n_scored"] for r in rows] == [(40 - 20) + (30 - 20), (25 - 20) + (21 - 20)]


@pytest.mark.parametrize(("tasks", "says"), [("5", "need at least 1 task to embed and 1 to score"), ("x,y", "unknown")])
def test_embed_tasks_that_cannot_be_split_names_the_option(tasks, says, tmp_path, capsys, model_dir):
    data = _csv(tmp_path, gain_frame(tasks=2, steps=20))
    run_refused(
        ["evaluate", str(model_dir), str(data), "--new", "--embed-tasks", tasks],
        tmp_path,
        capsys,
        "--embed-tasks",
        says,
    )
