"""half_width = "auto": each person's lag is measured from their labels and the window covers the longest."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from meld_fixtures import TINY, smooth_truth, style_type_frame, task_frame

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.meld.window_width import LARGEST, WindowChoice, choose_half_width, lag_correlations, person_lags
from mindmeld_lfd.tasks.dataset import from_frame


def shifted_frame(lags: dict[str, int], tasks=4, steps=80, k=1, noise=0.05, seed=0) -> pd.DataFrame:
    """People whose labels are a gain times the optimal label ``lag`` steps earlier (late when lag > 0), plus
    noise; the edges hold the first / last optimal label."""
    rng = np.random.default_rng(seed)
    rows = []
    for person, lag in lags.items():
        gain = rng.uniform(0.6, 1.6)
        for task in range(tasks):
            o = smooth_truth(task, steps, k)
            a = gain * o[np.clip(np.arange(steps) - lag, 0, steps - 1)] + noise * rng.standard_normal((steps, k))
            rows.append(task_frame(person, task, a, o))
    return pd.concat(rows, ignore_index=True)


LAGS = {"p_early5": -5, "p_early2": -2, "p_on": 0, "p_late3": 3, "p_late6": 6}


@pytest.mark.parametrize("k", [1, 2])
def test_each_persons_lag_is_recovered_to_the_step(k):
    lags = person_lags(from_frame(shifted_frame(LAGS, k=k), "shifted.csv"))
    assert lags == LAGS


def test_a_stretch_without_truth_leaves_the_other_pairs_to_correlate():
    frame = shifted_frame({"p_late4": 4}, tasks=1)
    truth = frame["truth_0"].to_numpy().copy()
    truth[20:35] = np.nan
    correlations, pairs = lag_correlations(
        frame[["label_0"]].to_numpy(), truth[:, None], np.zeros(len(frame), int), LARGEST
    )
    assert pairs[0, LARGEST + 4] == len(frame) - 4 - 15  # the 15 steps without truth pair with nothing
    assert np.isfinite(correlations).all() and int(np.argmax(correlations[0])) - LARGEST == 4
    assert correlations[0, LARGEST + 4] > 0.95


def test_pairs_never_straddle_two_tasks():
    # tasks of 4 steps: no pair 5 steps apart lies inside one task, whatever the neighbouring task holds
    rng = np.random.default_rng(0)
    values = rng.normal(size=(40, 1))
    correlations, pairs = lag_correlations(values, np.roll(values, 5), np.repeat(np.arange(10), 4), LARGEST)
    assert (pairs[:, LARGEST + 5] == 0).all() and (correlations[:, LARGEST + 5] == 0).all()
    assert (pairs[:, LARGEST + 3] == 0).all()  # 1 pair per task at lag 3: under 3, so none counted
    assert (pairs[:, LARGEST + 1] == 3).all()


def test_people_with_constant_or_opposite_labels_have_no_lag_and_do_not_widen_the_window():
    frame = shifted_frame({"p_late1": 1}, tasks=2)
    frame[["label_0", "truth_0"]] *= 300  # wheel degrees
    still = frame.assign(participant="p_still", label_0=3.7)  # never moves the wheel: rounding is all its spread
    opposite = frame.assign(participant="p_opposite", label_0=-frame["truth_0"])  # no shift correlates positively
    people = from_frame(pd.concat([frame, still, opposite], ignore_index=True), "still.csv")
    assert person_lags(people) == {"p_late1": 1, "p_opposite": 0, "p_still": 0}
    assert choose_half_width(people).half_width == 3


def test_a_data_set_shorter_than_the_lags_searched_still_gets_a_window():
    tiny = from_frame(shifted_frame({"p_late1": 1}, tasks=1, steps=5, noise=0.0), "tiny.csv")
    assert len(tiny.table) < LARGEST and choose_half_width(tiny).half_width <= LARGEST


def test_a_task_without_truth_is_left_out_of_the_lag():
    frame = shifted_frame({"p_late4": 4, "p_on": 0})
    frame.loc[frame["task"] == "task_00", "truth_0"] = np.nan
    assert person_lags(from_frame(frame, "gaps.csv")) == {"p_late4": 4, "p_on": 0}


def test_the_window_reaches_two_steps_past_the_longest_lag_and_at_most_eight():
    short = choose_half_width(from_frame(shifted_frame({"p_on": 0, "p_late3": 3, "p_early2": -2}), "a.csv"))
    assert (short.longest_lag, short.longest_lag_participant, short.half_width) == (3, "p_late3", 5)
    assert choose_half_width(from_frame(shifted_frame({"p_on": 0}), "b.csv")).half_width == 2
    long = choose_half_width(from_frame(shifted_frame(LAGS), "c.csv"))
    assert (long.longest_lag, long.half_width) == (6, LARGEST)
    longer = choose_half_width(from_frame(shifted_frame({"p_on": 0, "p_late7": 7}), "d.csv"))
    assert (longer.longest_lag, longer.half_width) == (7, LARGEST)  # 7 + 2 steps, capped at 8
    # the toy data's kind: shifts of 3 steps either way -> the authors' half-width 5
    assert choose_half_width(from_frame(style_type_frame(), "toy.csv")).half_width == 5


@pytest.fixture(scope="module")
def toy_kind():
    return from_frame(style_type_frame(tasks=4, steps=30), "toy.csv")


def fit(dataset, half_width):
    return MindMeld(TINY.replace(half_width=half_width, max_epochs=2, min_epochs=2)).fit(dataset)


def test_auto_fits_the_very_model_of_the_half_width_it_chose(toy_kind, tmp_path):
    auto, explicit = fit(toy_kind, "auto"), fit(toy_kind, 5)
    assert auto.half_width_ == 5 and auto.window_ == WindowChoice(3, "p_early_0.6", 5)
    assert explicit.half_width_ == 5 and explicit.window_ is None
    for (name, a), (_, b) in zip(auto.network_.state_dict().items(), explicit.network_.state_dict().items()):
        assert torch.equal(a, b), name
    auto.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "config.json").read_text())
    assert meta["config"]["half_width"] == "auto" and meta["half_width"] == 5 and meta["window"]["longest_lag"] == 3
    loaded = MindMeld.load(tmp_path / "m")
    assert loaded.half_width_ == 5 and loaded.window_ == auto.window_
    labels = 0.8 * smooth_truth(4, 25, 1)
    w = auto.embeddings_["p_on_1.0"]
    assert np.array_equal(loaded.correct(labels, w), auto.correct(labels, w))


def test_a_model_saved_before_auto_reads_its_half_width_from_its_config(toy_kind, tmp_path):
    fit(toy_kind, 3).save(tmp_path / "old")
    path = tmp_path / "old" / "config.json"
    meta = json.loads(path.read_text())
    del meta["half_width"], meta["window"]
    path.write_text(json.dumps(meta))
    old = MindMeld.load(tmp_path / "old")
    assert old.half_width_ == 3 and old.window_ is None


def test_half_width_takes_auto_or_a_number_of_steps(tmp_path, capsys):
    assert (
        MindMeldConfig(half_width=np.int64(5)).half_width == 5
        and type(MindMeldConfig(half_width=np.int64(5)).half_width) is int
    )
    for bad in ("eight", -1, 2.5, True):
        with pytest.raises(ConfigError, match="half_width"):
            MindMeldConfig(half_width=bad)
    with pytest.raises(ConfigError, match="half_width 'auto' has no network"):
        MindMeldConfig().network_shape(1, 0, "mlp")
    with pytest.raises(SystemExit) as stop:
        main(["train", str(tmp_path / "x.csv"), "--out", str(tmp_path / "m"), "--half-width", "-2"])
    assert (
        stop.value.code == 2
        and "--half-width: give 'auto' or a number of steps >= 0, got '-2'" in capsys.readouterr().err
    )


def test_train_prints_the_window_it_chose(tmp_path, capsys):
    data = tmp_path / "shifted.csv"
    shifted_frame({"p_on": 0, "p_late3": 3}, tasks=2).to_csv(data, index=False)
    args = ["train", str(data), "--out", str(tmp_path / "m"), "--epochs", "1", "--quiet", "--style-coupling", "mlp"]
    assert main(args) == 0
    assert "window half-width 5 chosen from the lags of the training people (longest 3 steps, p_late3" in (
        capsys.readouterr().out
    )
    assert main([*args[:3], str(tmp_path / "e"), *args[4:], "--half-width", "4"]) == 0
    out = capsys.readouterr().out
    assert "chosen from the lags" not in out and "window half-width 4 steps" in out
    assert MindMeld.load(tmp_path / "e").half_width_ == 4


def test_virtual_people_count_among_the_training_people_whose_lags_the_window_covers():
    # copies shifted by up to 3 steps (0.3 s at 0.1 s a step) of people at most 2 steps late
    people = from_frame(shifted_frame({"p_on": 0, "p_late2": 2, "p_early1": -1}, tasks=2, steps=60), "v.csv")
    plain = MindMeld(TINY.replace(half_width="auto", max_epochs=1, min_epochs=1)).fit(people)
    virtual = MindMeld(TINY.replace(half_width="auto", max_epochs=1, min_epochs=1, virtual_people=2)).fit(people)
    assert plain.window_.half_width == 4
    assert "~virtual" in virtual.window_.longest_lag_participant and virtual.window_.longest_lag > 2
    assert virtual.half_width_ == min(8, virtual.window_.longest_lag + 2) > 4
