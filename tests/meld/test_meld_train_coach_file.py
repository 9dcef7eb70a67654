"""`mindmeld-lfd train` into a folder that holds the coach of an earlier model: the stale coach.json goes."""

from meld_fixtures import gain_frame

from mindmeld_lfd.cli import main


def test_train_without_semantic_removes_a_stale_coach_file(tmp_path, capsys):
    data = tmp_path / "calibration.csv"
    gain_frame(tasks=4, steps=30).to_csv(data, index=False)
    model = tmp_path / "model"
    train = ["train", str(data), "--out", str(model), "--epochs", "2", "--quiet"]
    assert main(train) == 0
    stale = model / "coach.json"
    stale.write_text('{"kind": "mindmeld-lfd reciprocal coach"}\n')  # left by an earlier `train --semantic`
    (model / "notes.txt").write_text("mine\n")
    capsys.readouterr()
    assert main([*train, "--overwrite"]) == 0
    err = capsys.readouterr().err
    assert not stale.exists() and (model / "weights.pt").is_file()
    assert (model / "notes.txt").read_text() == "mine\n"  # only the coach of the replaced model goes
    assert f"mindmeld-lfd: note: removed {stale}" in err and "--semantic" in err
    capsys.readouterr()
    assert main([*train, "--overwrite"]) == 0
    assert "removed" not in capsys.readouterr().err  # nothing to remove: nothing said
