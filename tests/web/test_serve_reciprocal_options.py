"""`serve --protocol reciprocal-study`'s --meld-model and --coach: a mistyped folder or a data folder is said to be
no model (not to lack a coach.json), a file that is no coach names the command that writes one, and --help lists
--meld-model for both studies. Every refusal comes before the task set is built or a store is made."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from web_helpers import serve_in_process

from mindmeld_lfd.cli import main
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.tasks.dataset import from_frame

STUDY = "reciprocal-study"
TINY = MindMeldConfig(hidden_size=8, head_size=32, half_width=3, max_epochs=2, min_epochs=2, patience=2,
                      batch_size=256, learning_rate=1e-2, label_scale=(540.0,), action_low=(-540.0,),
                      action_high=(540.0,), progress=False, seed=0)  # fmt: skip


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """A tiny saved MIND MELD model with no coach.json beside it (four people of gain 0.6 to 1.5, three tasks)."""
    rows = []
    for person, gain in (("a", 0.6), ("b", 0.9), ("c", 1.2), ("d", 1.5)):
        for task in range(3):
            time = np.arange(30) * 0.1
            optimal = np.sin(time * (1 + task))
            rows.append(pd.DataFrame({"participant": person, "task": f"task_{task}", "step": np.arange(30),
                                      "time": time, "label_0": gain * optimal, "truth_0": optimal}))  # fmt: skip
    folder = tmp_path_factory.mktemp("serve_options") / "model"
    MindMeld(TINY).fit(from_frame(pd.concat(rows, ignore_index=True), "tiny")).save(folder)
    return folder


def _refusal(monkeypatch, capsys, db, *args) -> str:
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--db", db, *args)
    err = capsys.readouterr().err
    assert status == 2 and served == [] and err.count("\n") == 1, err
    assert not db.exists() and not db.parent.exists()
    return err.strip()


def test_a_mistyped_or_data_folder_is_no_model_not_a_model_without_a_coach(tmp_path, monkeypatch, capsys):
    """Both said "--meld-model modle has no coach.json (mindmeld-lfd train --semantic writes it there)"."""
    db = tmp_path / "new" / "study.db"
    data = tmp_path / "cal"
    data.mkdir()
    (data / "calibration.parquet").write_bytes(b"")
    for folder in (tmp_path / "modle", data):
        err = _refusal(monkeypatch, capsys, db, "--meld-model", folder)
        assert err == (
            f"mindmeld-lfd: error: {folder}: not a MIND MELD model directory (needs config.json and weights.pt; "
            "write one with `mindmeld-lfd train`)"
        )
        # with --coach the same line (it was already right)
        assert _refusal(monkeypatch, capsys, db, "--meld-model", folder, "--coach", tmp_path / "c.json") == err


def test_a_model_without_coach_json_still_asks_for_coach(model_dir, tmp_path, monkeypatch, capsys):
    err = _refusal(monkeypatch, capsys, tmp_path / "new" / "study.db", "--meld-model", model_dir)
    assert err == (
        f"mindmeld-lfd: error: --protocol reciprocal-study needs --coach FILE: --meld-model {model_dir} has no "
        "coach.json (mindmeld-lfd train --semantic writes it there)"
    )


def test_a_file_that_is_no_coach_names_the_command_that_writes_one(model_dir, tmp_path, monkeypatch, capsys):
    """It ended "write one with Coach.save", a Python API."""
    config = model_dir / "config.json"
    err = _refusal(monkeypatch, capsys, tmp_path / "new" / "study.db", "--meld-model", model_dir, "--coach", config)
    assert err == (
        f"mindmeld-lfd: error: {config}: not a coach file (no kind 'mindmeld-lfd reciprocal coach'); `mindmeld-lfd train DATA "
        "--out MODEL --semantic` writes MODEL/coach.json (from Python: Coach.save)"
    )


def test_help_lists_meld_model_for_both_studies(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # no wrapping (argparse breaks lines at hyphens too)
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    meld = text.index("--meld-model DIR a saved MIND MELD model")
    assert meld < text.index("the MIND MELD study (--protocol mindmeld-study):")  # not in that study's group
    assert (
        "--meld-model DIR a saved MIND MELD model (mindmeld-lfd train), for both studies: --protocol mindmeld-study "
        "uses it instead of fitting the calibration group (the default); --protocol reciprocal-study needs it"
    ) in text
