"""MindMeld fit / embed / correct / save-load on tiny hand-made datasets."""

import numpy as np
import pandas as pd
import pytest
import torch
from meld_fixtures import TINY, gain_frame, smooth_truth

from mindmeld_lfd.errors import DatasetError, ModelError
from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.meld.evaluate import evaluate, label_improvement, split_tasks
from mindmeld_lfd.tasks.dataset import from_frame


def test_loss_decreases(tiny_model):
    history = tiny_model.history_
    assert history.train_loss[-1] < 0.3 * history.train_loss[0]
    assert min(history.validation_correction) < 0.3 * history.validation_correction[0]


def test_pure_gain_person_is_corrected_almost_perfectly(tiny_model):
    o = smooth_truth(99, 60, 1)  # a task none of them was trained on
    w = tiny_model.embeddings_["p_high"]
    corrected = tiny_model.correct(1.4 * o, w)
    result = label_improvement(1.4 * o, corrected, o)
    assert result.improvement_mae > 0.9, result


def test_embed_recovers_a_new_gain_person_and_leaves_the_network_unchanged(tiny_model):
    before = {k: v.clone() for k, v in tiny_model.network_.state_dict().items()}
    person = from_frame(gain_frame({"new": 1.2}, tasks=3, steps=40), "new.csv")
    embedding = tiny_model.embed(person)
    after = tiny_model.network_.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert embedding.w.shape == (2,) and np.all(embedding.uncertainty > 0)
    o = smooth_truth(77, 60, 1)
    improvement = label_improvement(1.2 * o, tiny_model.correct(1.2 * o, embedding), o).improvement_mae
    assert improvement > 0.8
    amortized = tiny_model.embed_amortized(person)  # q_phi alone, no gradient steps
    assert amortized.w.shape == (2,) and np.isfinite(amortized.loss)
    improvement = label_improvement(1.2 * o, tiny_model.correct(1.2 * o, amortized), o).improvement_mae
    assert improvement > 0.5


def test_save_load_gives_identical_outputs(tiny_model, tmp_path):
    tiny_model.save(tmp_path / "model")
    loaded = MindMeld.load(tmp_path / "model")
    labels = 0.7 * smooth_truth(5, 33, 1)
    w = tiny_model.embeddings_["p_low"]
    assert np.array_equal(tiny_model.correct(labels, w), loaded.correct(labels, w))
    assert loaded.embeddings_.keys() == tiny_model.embeddings_.keys()
    assert loaded.config == tiny_model.config
    # the versions it was trained with travel with it
    assert loaded.software_ == tiny_model.software_ and loaded.software_["torch"] == torch.__version__


def test_correct_clips_to_the_action_range(tiny_model):
    corrected = tiny_model.correct(np.full((12, 1), 50.0), tiny_model.embeddings_["p_low"])
    assert corrected.max() <= tiny_model.action_high_[0] + 1e-12


def test_three_dimensional_labels_are_each_corrected():
    dataset = from_frame(gain_frame({"a": 0.6, "b": 1.5}, tasks=6, steps=40, k=3))
    model = MindMeld(TINY.replace(max_epochs=80, min_epochs=80, patience=80)).fit(dataset)
    o = smooth_truth(1, 40, 3)  # a training task of "b", each dimension its own curve
    corrected = model.correct(1.5 * o, model.embeddings_["b"])
    assert corrected.shape == (40, 3)
    for dim in range(3):
        assert label_improvement(1.5 * o[:, dim], corrected[:, dim], o[:, dim]).improvement_mae > 0.7, dim
    result = evaluate(model, dataset)
    assert set(result.participants["participant"]) == {"a", "b"} and result.improvement_mae > 0.8


def test_training_without_truth_is_rejected():
    with pytest.raises(DatasetError, match="truth"):
        MindMeld(TINY).fit(from_frame(gain_frame(truth=False), "no_truth.csv"))


def test_k_mismatch_is_rejected(tiny_model):
    other = from_frame(gain_frame({"x": 1.0}, tasks=2, k=2), "k2.csv")
    with pytest.raises(ModelError, match="k = 2"):
        tiny_model.embed(other)
    with pytest.raises(ModelError, match="k = 2"):
        evaluate(tiny_model, other)
    with pytest.raises(ModelError, match=r"\(T, 1\)"):
        tiny_model.correct(np.zeros((5, 2)), tiny_model.embeddings_["p_low"])


def test_unknown_participant_and_bad_embed_tasks_are_rejected(tiny_model, gain_dataset):
    with pytest.raises(DatasetError, match="unknown participant"):
        evaluate(tiny_model, gain_dataset, participants=["nobody"])
    with pytest.raises(ModelError, match="unknown task"):
        split_tasks(["a", "b"], ["c"])
    with pytest.raises(ModelError, match="at least 2 tasks"):
        split_tasks(["a"], None)
    with pytest.raises(DatasetError, match="one participant"):
        tiny_model.embed(gain_dataset)


def test_held_out_participant_is_scored_only_on_tasks_not_used_to_embed(tiny_model):
    data = from_frame(gain_frame({"stranger": 1.3}, tasks=4, steps=40))
    result = evaluate(tiny_model, data)
    row = result.participants.iloc[0]
    assert not row.in_sample
    assert row.embed_tasks == "task_00,task_01" and row.scored_tasks == "task_02,task_03"
    assert row.n_scored == 80
    assert result.improvement_mae > 0.7


def test_same_seed_same_model(gain_dataset):
    config = TINY.replace(max_epochs=2, min_epochs=2)
    a = MindMeld(config).fit(gain_dataset).embeddings_
    b = MindMeld(config).fit(gain_dataset).embeddings_
    assert all(np.array_equal(a[p], b[p]) for p in a)


def test_cross_validated_projection_recovers_a_linear_style():
    from mindmeld_lfd.meld.evaluate import cross_validated_projection, style_correlation

    rng = np.random.default_rng(0)
    w = rng.normal(size=(30, 2))
    target = 2.0 * w[:, 0] - 0.5 * w[:, 1] + 1.0
    assert np.allclose(cross_validated_projection(w, target), target)
    styles = pd.DataFrame(
        {"participant": [f"p{i}" for i in range(30)], "gain": np.exp(target), "noise": rng.normal(size=30)}
    )
    table = style_correlation({f"p{i}": w[i] for i in range(30)}, styles).set_index("style")
    assert table.loc["log_gain", "spearman"] == pytest.approx(1.0)
    assert abs(table.loc["noise", "spearman"]) < 0.6


def test_cross_validated_projection_equals_the_fold_by_fold_least_squares():
    """The swap to scikit-learn keeps the numbers: the same folds, each an ordinary least-squares fit."""
    from mindmeld_lfd.meld.evaluate import cross_validated_projection

    rng = np.random.default_rng(4)
    w, target = rng.normal(size=(23, 2)), rng.normal(size=23)
    order = np.random.default_rng(7).permutation(23)
    expected = np.empty(23)
    design = np.column_stack([w, np.ones(23)])
    for fold in range(5):
        test = order[fold::5]
        train = np.setdiff1d(order, test)
        expected[test] = design[test] @ np.linalg.lstsq(design[train], target[train], rcond=None)[0]
    np.testing.assert_allclose(cross_validated_projection(w, target, 5, seed=7), expected, rtol=1e-10, atol=1e-12)


def test_population_report_writes_figure_and_tables(tiny_model, gain_dataset, tmp_path):
    from mindmeld_lfd.meld.report import evaluate_population, write_meld_report

    test = from_frame(gain_frame({"n1": 0.7, "n2": 1.6}, tasks=4, steps=40))
    styles = pd.DataFrame(
        {
            "participant": ["p_low", "p_mid", "p_one", "p_high", "p_top", "n1", "n2"],
            "gain": [0.5, 0.8, 1.0, 1.4, 1.8, 0.7, 1.6],
            "tau": 0.0,
        }
    )
    report = evaluate_population(tiny_model, gain_dataset, test, styles, dtw=False)
    assert report.held_out.improvement_mae > 0.7 and report.in_sample.improvement_mae > 0.9
    assert np.isfinite(report.amortized_gap)
    paths = write_meld_report(report, tmp_path, styles)
    assert paths["figure"].stat().st_size > 5000
    assert paths["by_style"].stat().st_size > 5000
    assert "held-out" in paths["markdown"].read_text()
    assert "improvement_by_style.png" in paths["markdown"].read_text()
    assert len(pd.read_csv(paths["table"])) == 7


@pytest.mark.parametrize("coupling", ["mlp", "affine", "affine_residual", "quadratic"])
def test_every_style_coupling_learns_and_round_trips(coupling, gain_dataset, tmp_path, request):
    # the mlp fit and TINY's own (affine_residual) are the session's tiny models, fitted once for their other tests
    shared = {"mlp": "mlp_model", TINY.style_coupling: "tiny_model"}
    if coupling in shared:
        model = request.getfixturevalue(shared[coupling])
    else:
        model = MindMeld(TINY.replace(style_coupling=coupling)).fit(gain_dataset)
    assert model.coupling_ == coupling
    assert (
        model.history_.validation_correction[model.history_.best_epoch - 1]
        < 0.1 * (model.history_.validation_correction[0])
    )
    o = smooth_truth(98, 60, 1)  # a task none of them was trained on
    for person, gain in (("p_low", 0.5), ("p_top", 1.8)):
        corrected = model.correct(gain * o, model.embeddings_[person])
        assert label_improvement(gain * o, corrected, o).improvement_mae > 0.8, person
    # the embedding carries the style: the wrong person's embedding corrects much worse
    swapped = label_improvement(0.5 * o, model.correct(0.5 * o, model.embeddings_["p_top"]), o).improvement_mae
    assert swapped < 0.5
    model.save(tmp_path / "m")
    loaded = MindMeld.load(tmp_path / "m")
    assert loaded.config.style_coupling == coupling
    labels = 0.8 * smooth_truth(3, 25, 1)
    w = model.embeddings_["p_low"]
    assert np.array_equal(model.correct(labels, w), loaded.correct(labels, w))


def test_a_model_saved_before_style_coupling_loads_as_mlp(gain_dataset, tmp_path):
    import json

    model = MindMeld(TINY.replace(style_coupling="mlp", max_epochs=2, min_epochs=2)).fit(gain_dataset)
    path = model.save(tmp_path / "old") / "config.json"
    meta = json.loads(path.read_text())
    del meta["config"]["style_coupling"]
    del meta["software"]
    path.write_text(json.dumps(meta))
    old = MindMeld.load(tmp_path / "old")
    assert old.config.style_coupling == "mlp" and old.software_ is None


def test_embedding_noise_acts_in_training_only(gain_dataset):
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.meld import MindMeldConfig

    short = TINY.replace(max_epochs=3, min_epochs=3)
    plain = MindMeld(short.replace(embedding_noise=0.0)).fit(gain_dataset)
    noisy = MindMeld(short.replace(embedding_noise=0.5)).fit(gain_dataset)
    labels = 1.4 * smooth_truth(8, 30, 1)
    w = noisy.embeddings_["p_high"]
    assert not np.allclose(plain.correct(labels, plain.embeddings_["p_high"]), noisy.correct(labels, w))
    # no noise at inference: the correction is a smooth function of w (noise of std 0.5 would move it a lot)
    nudged = noisy.correct(labels, w + 1e-4)
    assert np.abs(nudged - noisy.correct(labels, w)).max() < 1e-2 * np.abs(labels).max()
    with pytest.raises(ConfigError, match="embedding_noise"):
        MindMeldConfig(embedding_noise=-0.1)


@pytest.mark.parametrize(
    "field, value", [("label_scale", float("nan")), ("label_scale", float("inf")), ("action_low", float("nan"))]
)
def test_config_vectors_must_be_finite(field, value):
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.meld import MindMeldConfig

    with pytest.raises(ConfigError, match=f"MindMeldConfig.{field} = .* must be finite"):
        MindMeldConfig(**{field: (value,)})


def test_a_diverging_fit_stops_with_a_training_error_and_leaves_no_fitted_model(gain_dataset):
    from mindmeld_lfd.errors import TrainingError

    model = MindMeld(TINY.replace(label_scale=(1e-30,), max_epochs=2, min_epochs=2))
    with pytest.raises(TrainingError, match="epoch 1: the training loss .* is not a finite number"):
        model.fit(gain_dataset)
    with pytest.raises(ModelError, match="not fitted"):
        model.correct(np.zeros((5, 1)), np.zeros(2))
