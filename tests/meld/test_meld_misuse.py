"""Misuse of the MindMeld API and MindMeldConfig raises a MindMeldError that says what is wrong and what is right."""

import numpy as np
import pytest
from meld_fixtures import TINY

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.meld.windows import make_windows


@pytest.mark.parametrize(
    "call",
    [
        lambda m: m.correct(np.zeros((5, 1)), np.zeros(2)),
        lambda m: m.predict_difference(np.zeros((5, 1)), np.zeros(2)),
        lambda m: m.correct_windows(None, np.zeros((0, 2))),
        lambda m: m.embed(None),
        lambda m: m.embed_amortized(None),
        lambda m: m.training_embedding("p_low"),
        lambda m: m.embeddings_,
        lambda m: m.mean_embedding_,
        lambda m: m.save("unused"),
    ],
    ids=[
        "correct",
        "predict_difference",
        "correct_windows",
        "embed",
        "embed_amortized",
        "training_embedding",
        "embeddings_",
        "mean_embedding_",
        "save",
    ],
)
def test_every_public_method_of_an_unfitted_model_says_it_is_not_fitted(call):
    with pytest.raises(ModelError, match=r"not fitted yet; call fit\(dataset\) or MindMeld.load\(dir\)"):
        call(MindMeld(TINY))


@pytest.mark.parametrize("labels", [np.zeros((0, 1)), np.zeros(0), []], ids=["(0, 1)", "(0,)", "list"])
def test_a_task_of_no_steps_is_corrected_to_no_steps(tiny_model, gain_dataset, labels):
    w = tiny_model.mean_embedding_
    for result in (tiny_model.correct(labels, w), tiny_model.predict_difference(labels, w)):
        assert result.shape == (0, 1) and result.dtype == float
    # the same as correct_windows of no windows
    empty = make_windows(gain_dataset, tiny_model.half_width_).select(np.zeros(0, dtype=int))
    assert tiny_model.correct_windows(empty, np.zeros((0, 2))).shape == (0, 1)
    # a bad embedding is still refused when there are no steps
    with pytest.raises(ModelError, match="embedding has 3 values; the model's embeddings have 2"):
        tiny_model.correct(np.zeros((0, 1)), np.zeros(3))


def test_an_embedding_that_is_not_numbers_names_what_is_expected_and_what_was_given(tiny_model):
    labels = np.zeros((20, 1))
    expected = r"the embedding w must be an Embedding \(embed, embed_amortized, training_embedding\) or 2 floats"
    with pytest.raises(ModelError, match=expected + r", got list \['a', 'b'\]"):
        tiny_model.correct(labels, ["a", "b"])
    with pytest.raises(ModelError, match=expected + r", got a dict of 5 entries \(embeddings_ maps participant -> w; "):
        tiny_model.correct(labels, tiny_model.embeddings_)
    with pytest.raises(ModelError, match=expected + ", got None"):
        tiny_model.predict_difference(labels, None)
    with pytest.raises(ModelError, match=expected + ", got str 'ab'"):
        tiny_model.correct(labels, "ab")
    # what the dict hint says to pass works
    assert tiny_model.correct(labels, tiny_model.embeddings_["p_low"]).shape == (20, 1)


def test_labels_that_are_not_numbers_name_the_expected_shape(tiny_model):
    w = tiny_model.mean_embedding_
    with pytest.raises(ModelError, match=r"labels must be a float array of shape \(T, 1\), got list \[\['a'\]"):
        tiny_model.correct([["a"]] * 20, w)
    with pytest.raises(ModelError, match=r"labels must be a float array of shape \(T, 1\), got dict \{'a': 1\}"):
        tiny_model.correct({"a": 1}, w)


def test_correct_windows_names_a_wrong_argument(tiny_model, gain_dataset):
    with pytest.raises(ModelError, match="windows must be a Windows .*, got ndarray"):
        tiny_model.correct_windows(np.zeros((4, 7, 1)), np.zeros((4, 2)))
    windows = make_windows(gain_dataset.subset(participants="p_low", tasks="task_00"), tiny_model.half_width_)
    with pytest.raises(ModelError, match=r"embeddings per row must be a float array of shape \(40, 2\), got list"):
        tiny_model.correct_windows(windows, [["x", "y"]] * 40)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("embedding_dim", 2.5, r"MindMeldConfig.embedding_dim = 2.5 \(float\) must be an integer >= 1"),
        ("embedding_dim", "2", r"MindMeldConfig.embedding_dim = '2' \(str\) must be an integer >= 1"),
        ("embedding_dim", True, r"MindMeldConfig.embedding_dim = True \(bool\) must be an integer >= 1"),
        ("embedding_dim", 0, r"MindMeldConfig.embedding_dim = 0 is out of range; give an integer >= 1"),
        ("hidden_size", 8.0, r"MindMeldConfig.hidden_size = 8.0 \(float\) must be an integer >= 1"),
        ("head_size", np.float64(32), r"MindMeldConfig.head_size = .*32.* \(float64\) must be an integer >= 1"),
        ("batch_size", "128", r"MindMeldConfig.batch_size = '128' \(str\) must be an integer >= 1"),
        ("max_epochs", 1.5, r"MindMeldConfig.max_epochs = 1.5 \(float\) must be an integer >= 1"),
        ("patience", None, r"MindMeldConfig.patience = None \(NoneType\) must be an integer >= 1"),
        ("interaction_rank", -1, r"MindMeldConfig.interaction_rank = -1 is out of range; give an integer >= 0"),
        ("min_epochs", -1, r"MindMeldConfig.min_epochs = -1 is out of range; give an integer >= 0"),
        ("min_epochs", 2.5, r"MindMeldConfig.min_epochs = 2.5 \(float\) must be an integer >= 0"),
        ("seed", -1, r"MindMeldConfig.seed = -1 is out of range; give an integer in 0\.\.18446744073709551615"),
        ("seed", 1.5, r"MindMeldConfig.seed = 1.5 \(float\) must be an integer in 0\.\."),
        ("epoch_parts", False, r"MindMeldConfig.epoch_parts = False \(bool\) must be an integer >= 1"),
        ("half_width", 2.0, r"MindMeldConfig.half_width = 2.0 \(float\) must be 'auto' or an integer >= 0"),
        ("half_width", "3", r"MindMeldConfig.half_width = '3' \(str\) must be 'auto' or an integer >= 0"),
        ("learning_rate", "0.01", r"MindMeldConfig.learning_rate = '0.01' \(str\) must be a number"),
        ("correction_weight", True, r"MindMeldConfig.correction_weight = True \(bool\) must be a number"),
        ("label_scale", ("wide",), r"MindMeldConfig.label_scale = \('wide',\) must be a number or one number per"),
    ],
)
def test_config_fields_of_the_wrong_type_or_out_of_range_name_the_field(field, value, message):
    with pytest.raises(ConfigError, match=message):
        MindMeldConfig(**{field: value})


def test_every_integer_field_is_checked_to_be_an_integer():
    from mindmeld_lfd.meld.config import _INT_FIELDS

    ints = {name for name, value in MindMeldConfig().to_dict().items() if type(value) is int}
    assert ints | {"half_width"} == set(_INT_FIELDS)
    for name in _INT_FIELDS:
        with pytest.raises(ConfigError, match=f"MindMeldConfig.{name} = 3.0 \\(float\\) must be"):
            MindMeldConfig(**{name: 3.0})


def test_numpy_integers_are_accepted_and_stored_as_int():
    config = MindMeldConfig(embedding_dim=np.int64(3), half_width=np.int32(4), seed=np.uint64(7), correction_weight=10)
    assert (config.embedding_dim, config.half_width, config.seed) == (3, 4, 7)
    assert all(type(v) is int for v in (config.embedding_dim, config.half_width, config.seed))
    assert config.correction_weight == 10  # an int is a number
    assert MindMeldConfig.from_dict(config.to_dict()) == config


def test_states_of_the_wrong_shape_name_the_expected_shape():
    from meld_fixtures import gain_frame

    from mindmeld_lfd.tasks.dataset import from_frame

    frame = gain_frame(tasks=2, steps=20)
    frame["state_speed"] = np.linspace(0.0, 1.0, len(frame))
    config = TINY.replace(use_states=True, max_epochs=1, min_epochs=1, refine_embeddings=False)
    model = MindMeld(config).fit(from_frame(frame, "states.csv"))
    labels, w = np.zeros((20, 1)), model.mean_embedding_
    assert model.correct(labels, w, np.zeros((20, 1))).shape == (20, 1)
    with pytest.raises(ModelError, match="uses state features"):
        model.correct(labels, w)
    with pytest.raises(ModelError, match=r"states must be a float array of shape \(20, 1\), .*; got shape \(19, 1\)"):
        model.correct(labels, w, np.zeros((19, 1)))
    with pytest.raises(ModelError, match=r"states must be a float array of shape \(20, 1\), .*state_speed; got list"):
        model.predict_difference(labels, w, [["fast"]] * 20)
