"""Virtual training participants: shifted, rescaled copies of real ones (MindMeldConfig.virtual_people)."""

import numpy as np
from meld_fixtures import TINY, gain_frame
from scipy.stats import spearmanr

from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.meld.virtual import VIRTUAL_MARK, virtual_participants
from mindmeld_lfd.tasks.dataset import from_frame


def test_a_virtual_person_is_a_shifted_rescaled_clipped_copy():
    frame = gain_frame({"p": 1.0}, tasks=2, steps=30)
    dataset = from_frame(frame)
    rng = np.random.default_rng(3)
    extra = virtual_participants(dataset, 2, 3, 0.3, np.array([-0.6]), np.array([0.6]), rng)
    assert sorted(extra["participant"].unique()) == [f"p{VIRTUAL_MARK}0", f"p{VIRTUAL_MARK}1"]
    check = np.random.default_rng(3)
    for copy in range(2):
        shift = int(check.integers(-3, 4))
        gain = float(np.exp(check.uniform(-0.3, 0.3)))
        for task, rows in frame.groupby("task"):
            a = rows["label_0"].to_numpy()
            expected = np.clip(gain * a[np.clip(np.arange(len(a)) + shift, 0, len(a) - 1)], -0.6, 0.6)
            got = extra[(extra["participant"] == f"p{VIRTUAL_MARK}{copy}") & (extra["task"] == task)]
            np.testing.assert_allclose(got.sort_values("step")["label_0"].to_numpy(), expected)
            np.testing.assert_array_equal(got.sort_values("step")["truth_0"].to_numpy(), rows["truth_0"].to_numpy())


def test_virtual_people_train_but_are_not_part_of_the_model(tmp_path):
    dataset = from_frame(gain_frame(), "gain.csv")
    short = TINY.replace(max_epochs=3, min_epochs=3)
    model = MindMeld(short.replace(virtual_people=1)).fit(dataset)
    plain = MindMeld(short).fit(dataset)
    assert list(model.embeddings_) == dataset.participants
    assert model.network_.embeddings.shape == (len(dataset.participants), 2)
    labels = np.linspace(-0.5, 0.5, 20)[:, None]
    w = model.embeddings_["p_mid"]
    assert not np.allclose(model.correct(labels, w), plain.correct(labels, plain.embeddings_["p_mid"]))
    loaded = MindMeld.load(model.save(tmp_path / "m"))
    assert np.array_equal(loaded.correct(labels, w), model.correct(labels, w))


def test_a_virtual_copy_is_embedded_where_a_person_of_its_gain_would_be():
    """The augmentation's expected effect: a copy of a gain-g person with gain factor c is a gain-c*g person,
    so its learned embedding lines up with the real people's along log gain. Exact duplicates (c = 1) would sit
    on their source and miss the line (R^2 about 0.1-0.4 when that was tried)."""
    gains = {"a": 0.8, "b": 1.0, "c": 1.25}
    # 20 of TINY's 60 epochs: the line is there from about 15 epochs on (R^2 > 0.98, Spearman >= 0.979 at 15-60
    # epochs), and the exact duplicates still miss it (R^2 about 0.3 at 20 epochs as at 60)
    config = TINY.replace(
        virtual_people=3, virtual_shift=0.0, virtual_log_gain=0.5, max_epochs=20, min_epochs=20, patience=20
    )
    model = MindMeld(config).fit(from_frame(gain_frame(gains), "gain.csv"))
    draws = np.random.default_rng([config.seed, 1])  # the stream virtual_participants draws from, in its order
    expected = dict(gains)
    for person in sorted(gains):
        for copy in range(3):
            draws.integers(0, 1)  # the shift (0 here)
            expected[f"{person}{VIRTUAL_MARK}{copy}"] = gains[person] * np.exp(draws.uniform(-0.5, 0.5))
    assert sorted(model.virtual_embeddings_) == sorted(set(expected) - set(gains))
    table = {**model.embeddings_, **model.virtual_embeddings_}
    w = np.stack([table[p] for p in expected])
    log_gain = np.log(list(expected.values()))
    design = np.column_stack([w, np.ones(len(w))])
    fitted = design @ np.linalg.lstsq(design, log_gain, rcond=None)[0]
    assert 1 - np.var(log_gain - fitted) / np.var(log_gain) > 0.9
    assert spearmanr(fitted, log_gain)[0] > 0.95
