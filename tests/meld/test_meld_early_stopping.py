"""Early stopping on the smoothed validation curve (mindmeld_lfd.meld.training.EarlyStopping)."""

import numpy as np
import pytest
import torch

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.meld import MindMeldConfig
from mindmeld_lfd.meld.training import EarlyStopping


def epochs_run(scores, window, patience=10, min_epochs=10):
    """How many epochs a run with these validation scores lasts, and its best (kept) epoch."""
    stopping = EarlyStopping(patience, min_epochs, window=window)
    network = torch.nn.Linear(1, 1)
    for epoch, score in enumerate(scores):
        with torch.no_grad():
            network.weight.fill_(float(epoch))  # the kept state says which epoch it came from
        if stopping.update(epoch, score, network):
            break
    return epoch + 1, stopping.best_epoch, float(stopping.best_state["weight"])


def improving_curve(epochs=60, noise=0.03, seed=0):
    """A validation curve that keeps improving (1 / (1 + 0.1 e)) with 3 % multiplicative noise."""
    rng = np.random.default_rng(seed)
    return 1 / (1 + 0.1 * np.arange(epochs)) * (1 + noise * rng.uniform(-1, 1, epochs))


def test_one_lucky_epoch_does_not_stop_an_improving_run():
    scores = improving_curve()
    scores[12] *= 0.5  # one noisy epoch far below the curve, which it reaches again only at epoch ~34
    assert epochs_run(scores, window=1)[0] == 23  # the raw curve stops 10 epochs after the lucky one
    ran, best, kept = epochs_run(scores, window=3)
    assert ran == 60  # the median of three ignores it: the run goes on to its end
    assert best == int(np.argmin(scores)) == 59 and kept == 59.0  # the state kept is the best raw epoch's


def test_one_low_epoch_in_a_converged_stretch_does_not_prolong_the_run():
    scores = np.concatenate([improving_curve(20), np.full(40, 0.3)])
    scores[26] = 0.01  # a lone outlier while the run waits out its patience
    assert epochs_run(scores, window=1)[0] == 37  # the raw curve takes it as progress and waits 10 more epochs
    ran, best, _ = epochs_run(scores, window=3)
    assert ran == 32  # the median last improved at epoch 21 (when it reached 0.3): 21 + 10, then stop
    assert best == 26  # the state kept is still the best raw epoch's


def test_a_converged_noisy_run_stops_after_patience():
    rng = np.random.default_rng(1)
    scores = 0.2 * (1 + 0.03 * rng.uniform(-1, 1, 60))  # flat from the start: nothing to wait for
    ran, _, _ = epochs_run(scores, window=3, patience=10, min_epochs=10)
    smoothed = [np.median(scores[max(0, e - 2) : e + 1]) for e in range(60)]
    last_gain = max(e for e in range(ran) if smoothed[e] < min(smoothed[:e], default=np.inf) * (1 - 1e-4))
    assert ran == last_gain + 11 and ran <= 30


def test_min_epochs_holds_off_stopping():
    flat = np.full(40, 0.5)
    assert epochs_run(flat, window=3, patience=2, min_epochs=25)[0] == 25
    assert epochs_run(flat, window=3, patience=2, min_epochs=1)[0] == 3


def test_the_default_watches_three_epochs_and_the_window_is_checked():
    assert MindMeldConfig().stopping_window == 3
    with pytest.raises(ConfigError, match="stopping_window"):
        MindMeldConfig(stopping_window=0)
