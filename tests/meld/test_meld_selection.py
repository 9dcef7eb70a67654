"""style_coupling='auto': pilot fits on held-out tasks choose the coupling (mindmeld_lfd.meld.selection)."""

import json

import numpy as np
import pytest
import torch
from meld_fixtures import TINY, smooth_truth

from mindmeld_lfd.cli import main
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.meld.selection import CouplingSelection, preferred


def test_the_default_coupling_is_auto():
    assert MindMeldConfig().style_coupling == "auto"


@pytest.mark.parametrize(
    "scores, chosen",
    [
        ((1.0, 0.90), "mlp"),  # 10 % better than the first: chosen
        ((1.0, 0.96), "affine_residual"),  # 4 % better: within the 5 % margin, the first is kept
        ((1.0, 1.30), "affine_residual"),
        ((0.5, 0.2), "mlp"),
    ],
)
def test_a_later_candidate_must_beat_the_first_by_the_margin(scores, chosen):
    assert preferred(("affine_residual", "mlp"), scores, margin=0.05) == chosen


def test_preferred_takes_the_best_of_three():
    assert preferred(("a", "b", "c"), (1.0, 0.8, 0.6)) == "c"
    assert preferred(("a", "b", "c"), (1.0, 0.6, 0.8)) == "b"


@pytest.fixture(scope="module")
def auto_model(gain_dataset):
    return MindMeld(TINY.replace(style_coupling="auto")).fit(gain_dataset)


def test_auto_picks_the_coupling_that_fits_the_gain_data_better(auto_model, mlp_model, tiny_model):
    """On pure-gain people the MLP coupling ends at a held-out L2 several times below affine_residual's (the
    tiny_model fixture); the pilot sees it and picks mlp, and the result is the explicit mlp fit itself."""
    mlp_best, affine_best = (
        min(mlp_model.history_.validation_correction),
        min(tiny_model.history_.validation_correction),
    )
    assert mlp_best < 0.5 * affine_best  # the constructed data set: mlp clearly fits better
    selection = auto_model.selection_
    assert selection.candidates == ("affine_residual", "mlp")
    assert selection.pilot_epochs == 6 and selection.validation == "held-out tasks"
    assert selection.scores[1] < 0.95 * selection.scores[0]
    assert selection.chosen == "mlp" and auto_model.coupling_ == "mlp"
    # the winner's pilot run was continued, not restarted: the same model as style_coupling="mlp"
    assert auto_model.history_.validation_correction[selection.pilot_epochs :] == pytest.approx(
        mlp_model.history_.validation_correction[selection.pilot_epochs :], rel=1e-6
    )
    labels = 1.4 * smooth_truth(97, 30, 1)
    w = auto_model.embeddings_["p_high"]
    np.testing.assert_allclose(auto_model.correct(labels, w), mlp_model.correct(labels, w), atol=1e-6)


def test_an_explicit_coupling_skips_the_selection(tiny_model, mlp_model):
    assert tiny_model.selection_ is None and tiny_model.coupling_ == "affine_residual"
    assert mlp_model.selection_ is None and mlp_model.coupling_ == "mlp"


def test_the_choice_is_saved_with_the_model(auto_model, tmp_path):
    auto_model.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "config.json").read_text())
    assert meta["config"]["style_coupling"] == "auto"
    assert meta["style_coupling"] == "mlp"
    assert meta["selection"]["chosen"] == "mlp" and len(meta["selection"]["scores"]) == 2
    loaded = MindMeld.load(tmp_path / "m")
    assert loaded.coupling_ == "mlp" and loaded.selection_ == auto_model.selection_
    assert isinstance(loaded.selection_, CouplingSelection)
    labels = 0.8 * smooth_truth(4, 25, 1)
    w = auto_model.embeddings_["p_mid"]
    assert np.array_equal(loaded.correct(labels, w), auto_model.correct(labels, w))


def test_train_prints_which_coupling_it_chose_and_why(gain_dataset, tmp_path, capsys):
    data = tmp_path / "gain.csv"
    gain_dataset.table.to_csv(data, index=False)
    code = main(["train", str(data), "--out", str(tmp_path / "m"), "--epochs", "8", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    assert "style coupling" in out and "chosen by held-out tasks L2 after 6 pilot epochs" in out
    chosen = MindMeld.load(tmp_path / "m").coupling_
    assert f"{chosen} coupling" in out
    code = main(
        ["train", str(data), "--out", str(tmp_path / "e"), "--epochs", "2", "--quiet", "--style-coupling", "mlp"]
    )
    out = capsys.readouterr().out
    assert code == 0 and "chosen by" not in out and "mlp coupling" in out


def test_a_training_run_paused_and_continued_is_the_uninterrupted_run(gain_dataset):
    """What lets the selection continue the winner's pilot: run(3) then run() gives the same epochs as run()."""
    import copy

    import torch

    from mindmeld_lfd.meld.network import MeldNetwork
    from mindmeld_lfd.meld.training import Training, TrainingInputs, validation_rows
    from mindmeld_lfd.meld.windows import make_windows

    cfg = TINY.replace(max_epochs=8, min_epochs=8)
    windows = make_windows(gain_dataset, cfg.half_width)
    names = list(gain_dataset.participants)
    rng = np.random.default_rng(0)
    held = validation_rows(windows, names, cfg.validation_fraction, rng)
    inputs = TrainingInputs(
        torch.as_tensor(windows.labels, dtype=torch.float32),
        torch.as_tensor(windows.mask),
        None,
        torch.as_tensor(windows.difference, dtype=torch.float32),
        torch.as_tensor(np.searchsorted(np.array(names), windows.participant)),
    )

    def fresh():
        torch.manual_seed(0)
        generator = torch.Generator().manual_seed(0)
        network = MeldNetwork(cfg.network_shape(1, 0), len(names), generator=generator)
        rows = np.flatnonzero(~held), np.flatnonzero(held)
        return Training(network, inputs, *rows, cfg, copy.deepcopy(rng), generator)

    whole = fresh().run()
    paused = fresh().run(3)
    assert len(paused.val_losses) == 3 and not paused.done
    paused.run()
    assert paused.done and len(paused.val_losses) == 8
    assert paused.val_losses == whole.val_losses
    assert paused.val_losses[-1] < 0.5 * paused.val_losses[0]


def _same_fit(a: MindMeld, b: MindMeld) -> None:
    assert a.selection_ == b.selection_ and a.coupling_ == b.coupling_
    assert a.history_.validation_correction == b.history_.validation_correction
    assert a.history_.train_loss == b.history_.train_loss
    for (name, x), (_, y) in zip(a.network_.state_dict().items(), b.network_.state_dict().items(), strict=True):
        assert torch.equal(x, y), name


def test_the_pilot_in_forked_processes_gives_the_sequential_fit_bit_for_bit(auto_model, gain_dataset):
    """auto_model ran its second candidate's pilot in a forked process (the winner, mlp, continued from the
    state it sent back); the sequential pilot gives the very same fit."""
    from mindmeld_lfd.meld.selection import can_fork

    assert can_fork() and TINY.parallel_pilot
    sequential = MindMeld(TINY.replace(style_coupling="auto", parallel_pilot=False)).fit(gain_dataset)
    _same_fit(auto_model, sequential)


def test_a_pilot_process_that_dies_is_rerun_here(auto_model, gain_dataset, monkeypatch):
    import os

    import mindmeld_lfd.meld.selection as selection

    def dies(*args):
        os._exit(3)

    assert selection.can_fork()  # else the fit would not fork, and the fallback would go untested
    monkeypatch.setattr(selection, "_pilot", dies)
    _same_fit(MindMeld(TINY.replace(style_coupling="auto")).fit(gain_dataset), auto_model)


def test_a_pilot_process_that_hangs_is_killed_and_rerun_here(auto_model, gain_dataset, monkeypatch):
    import time

    import mindmeld_lfd.meld.selection as selection

    def hangs(*args):
        time.sleep(3600)

    assert selection.can_fork()  # else the fit would not fork, and the fallback would go untested
    monkeypatch.setattr(selection, "_pilot", hangs)
    monkeypatch.setattr(selection, "PILOT_WAIT_MIN_S", 0.5)
    monkeypatch.setattr(selection, "PILOT_WAIT_FACTOR", 0.0)
    started = time.perf_counter()
    _same_fit(MindMeld(TINY.replace(style_coupling="auto")).fit(gain_dataset), auto_model)
    assert time.perf_counter() - started < 120


def test_a_pilot_interrupted_by_ctrl_c_ends_quietly_and_sends_nothing():
    """Ctrl-C reaches the forked pilot too: it returns (no traceback of its own beside the parent's one line)."""
    from mindmeld_lfd.meld import selection

    class Interrupted:
        def run(self, epochs, progress=True):
            raise KeyboardInterrupt

    class Pipe:
        sent = []

        def send_bytes(self, data):
            self.sent.append(data)

        def close(self):
            self.sent.append("closed")

    pipe = Pipe()
    assert selection._pilot(lambda coupling: Interrupted(), "mlp", 6, pipe) is None
    assert pipe.sent == []
