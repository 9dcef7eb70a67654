"""The semantic loss (Reciprocal Sec. III-A): a linear head reads each person's DTW style off their w."""

import numpy as np
import pytest
from reciprocal_fixtures import TINY
from scipy.stats import spearmanr

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.meld.semantics import semantic_targets
from mindmeld_lfd.style.participants import measure_dataset


@pytest.fixture(scope="module")
def semantic_model(styled_dataset):
    return MindMeld(TINY.replace(semantic_weight=10.0, refine_embeddings=False)).fit(styled_dataset)


def test_semantic_head_predicts_the_dtw_style_from_w(semantic_model, styled_dataset, tmp_path):
    measured = measure_dataset(styled_dataset).set_index("participant")
    names = semantic_model.participants_
    w = np.stack([semantic_model.embeddings_[p] for p in names])
    import torch

    with torch.no_grad():
        predicted = semantic_model.network_.semantic(torch.as_tensor(w, dtype=torch.float32)).numpy()
    for column, target in enumerate(("over_under", "delay")):
        rho = spearmanr(predicted[:, column], measured.loc[names, target])[0]
        assert rho > 0.95, (target, rho)
    # in standardized units the head is close to the targets (an untrained head is off by ~1)
    targets = semantic_targets(styled_dataset, names)
    assert np.mean((predicted - targets) ** 2) < 0.2  # measured 0.064; 1.17 with the loss term dropped
    loaded = MindMeld.load(semantic_model.save(tmp_path / "model"))
    assert loaded.config.semantic_weight == 10.0 and loaded.network_.semantic is not None
    assert torch.equal(loaded.network_.semantic.weight, semantic_model.network_.semantic.weight)


def test_no_head_without_the_loss(styled_model):
    assert styled_model.network_.semantic is None
    with pytest.raises(ConfigError, match="semantic_weight"):
        MindMeldConfig(semantic_weight=-1.0)


def test_paper_preset_is_exactly_eq_2():
    paper = MindMeldConfig.preset("paper")
    assert (paper.style_coupling, paper.interaction_rank, paper.window_skip) == ("mlp", 0, False)
    assert paper.prior_weight == paper.amortization_weight == paper.semantic_weight == 0.0
    assert not paper.refine_embeddings and paper.virtual_people == 0
    with pytest.raises(ConfigError, match="unknown MindMeldConfig preset 'fancy'"):
        MindMeldConfig.preset("fancy")


@pytest.mark.slow
def test_train_semantic_writes_the_coach_and_coach_reads_it(tmp_path, capsys):
    import json

    from reciprocal_fixtures import styled_frame

    from mindmeld_lfd.cli import main

    data = tmp_path / "calibration.csv"
    styled_frame(tasks=4, steps=30).to_csv(data, index=False)
    from mindmeld_lfd.meld.model_files import model_identity

    model = tmp_path / "model"
    (model).mkdir()
    (model / "coach.json").write_text('{"kind": "a coach of an earlier model"}\n')
    capsys.readouterr()
    assert main(["train", str(data), "--out", str(model), "--epochs", "3", "--semantic", "--overwrite"]) == 0
    notice = [line for line in capsys.readouterr().err.splitlines() if line.startswith("fitting the coach")]
    assert notice == ["fitting the coach (w*, the boundaries, the quartiles) on 8 participants..."]
    coach = json.loads((model / "coach.json").read_text())  # replaced: this model's coach
    assert coach["model"] == model_identity(model) and len(coach["perfect_embedding"]) == 2
    assert json.loads((model / "config.json").read_text())["config"]["semantic_weight"] == 10.0
    capsys.readouterr()
    assert main(["coach", str(model), str(data), "--json", "--participants", "p_over"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["participant"] == "p_over" and row["quartile"] in (1, 2, 3, 4)
    # the paper preset (no semantic loss) trained into the same folder: the coach of the semantic model goes
    paper = ["train", str(data), "--out", str(model), "--epochs", "2", "--preset", "paper", "--quiet", "--overwrite"]
    assert main(paper) == 0
    assert "removed" in capsys.readouterr().err and not (model / "coach.json").exists()
    assert json.loads((model / "config.json").read_text())["config"]["style_coupling"] == "mlp"
    assert main(["coach", str(model), str(data)]) == 2
    assert "no coach.json" in capsys.readouterr().err
