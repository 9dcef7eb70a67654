"""Bad input to the learner's data, policy and configs: a ConfigError that names the field, the value and what is
right (never a raw numpy / torch error, never a silent fit on labels outside the wheel's range)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.lfd import LearnerConfig, Policy, PolicyConfig, Transitions

TINY = PolicyConfig(channels=(4,), epochs=1, min_updates=2, warm_updates=1)


def _transitions(n: int = 8, seed: int = 0, **changes) -> Transitions:
    rng = np.random.default_rng(seed)
    fields = {
        "images": rng.integers(0, 256, (n, 32, 64, 3), dtype=np.uint8),
        "kinematics": rng.normal(size=(n, 6)).astype(np.float32),
        "labels": rng.uniform(-540.0, 540.0, n),
        "raw_labels": rng.uniform(-540.0, 540.0, n),
        "optimal_labels": np.full(n, np.nan),
        "rounds": np.zeros(n, np.int64),
    }
    return Transitions(**{**fields, **changes})


# ---------------------------------------------------------------- 1. seeds
@pytest.mark.parametrize("seed", [2**62, 2**64 - 1])
def test_a_seed_high_in_its_range_trains_two_rounds(seed):
    policy = Policy(replace_seed(TINY, seed)).fit(_transitions()).fit(_transitions())
    assert policy.rounds_ == 2 and len(policy.losses_) >= 2 and all(math.isfinite(v) for v in policy.losses_)
    wheel = policy.predict(_transitions().images[:3], _transitions().kinematics[:3])
    assert wheel.shape == (3,) and np.all(np.abs(wheel) <= 540.0)


def replace_seed(config: PolicyConfig, seed) -> PolicyConfig:
    return PolicyConfig.from_dict({**config.to_dict(), "seed": seed})


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"seed": -1}, r"PolicyConfig.seed = -1 is out of range; give an integer in 0\.\.18446744073709551615"),
        ({"seed": 2**64}, r"PolicyConfig.seed = 18446744073709551616 is out of range; give an integer in 0\.\."),
        ({"seed": 1.5}, r"PolicyConfig.seed = 1.5 is out of range"),
        ({"seed": True}, r"PolicyConfig.seed = True is out of range"),
        ({"epochs": 2.5}, r"PolicyConfig.epochs = 2.5 is out of range; give an integer >= 1"),
        ({"epochs": True}, r"PolicyConfig.epochs = True is out of range; give an integer >= 1"),
        ({"min_updates": 10.0}, r"PolicyConfig.min_updates = 10.0 is out of range; give an integer >= 0"),
        ({"batch_size": 0}, r"PolicyConfig.batch_size = 0 is out of range; give an integer >= 1"),
        ({"channels": (8, 2.5)}, r"PolicyConfig.channels = \(8, 2.5\) is out of range; give a tuple of integers"),
    ],
)
def test_policy_config_refuses_counts_and_seeds_that_are_not_whole_numbers_in_range(changes, message):
    with pytest.raises(ConfigError, match=message):
        PolicyConfig(**changes)


def test_policy_config_keeps_whole_numbers_of_numpy_type():
    config = PolicyConfig(seed=np.int64(41), epochs=np.int32(3))
    assert (config.seed, config.epochs) == (41, 3)


# ---------------------------------------------------------------- 2. labels
def test_transitions_refuse_labels_outside_the_wheel_range_naming_the_first_bad_row():
    good = _transitions()
    with pytest.raises(
        ConfigError, match=r"Transitions.labels row 2 is 5400.0; labels must be finite wheel degrees in \[-540, 540\]"
    ):
        _transitions(labels=np.r_[10.0, -540.0, 5400.0, 0.0, 0.0, -9000.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match=r"Transitions.raw_labels row 5 is nan; raw_labels must be finite wheel"):
        _transitions(raw_labels=np.r_[good.raw_labels[:5], np.nan, good.raw_labels[6:]])
    with pytest.raises(ConfigError, match=r"Transitions.optimal_labels row 1 is -541.0; optimal_labels must be"):
        _transitions(optimal_labels=np.r_[np.nan, -541.0, np.zeros(6)])
    with pytest.raises(ConfigError, match=r"Transitions.labels row 0 is inf"):
        _transitions(labels=np.r_[np.inf, np.zeros(7)])
    # at the lock, small values (radians look alike: in range) and unknown optimal labels are all accepted
    edge = _transitions(labels=np.r_[540.0, -540.0, np.deg2rad(good.labels[2:])], optimal_labels=np.full(8, np.nan))
    assert edge.labels[:2].tolist() == [540.0, -540.0] and np.isnan(edge.optimal_labels).all()


def test_a_dataset_with_bad_labels_cannot_reach_fit():
    good = _transitions()
    with pytest.raises(ConfigError, match="Transitions.labels row 0 is"):
        Policy(TINY).fit(Transitions(good.images, good.kinematics, good.labels * 10, good.raw_labels,
                                     good.optimal_labels, good.rounds))  # fmt: skip


# ---------------------------------------------------------------- 3. images at predict
def test_an_image_policy_needs_uint8_images_to_predict():
    data = _transitions()
    policy = Policy(TINY).fit(data)
    wheel = policy.predict(data.images[:2], data.kinematics[:2])
    assert wheel.shape == (2,) and np.all(np.abs(wheel) <= 540.0)
    with pytest.raises(
        ConfigError, match=r"the policy looks at the camera: give \(n, 32, 64, 3\) uint8 images, got None"
    ):
        policy.predict(None, data.kinematics[:2])
    with pytest.raises(ConfigError, match=r"images of dtype float64; the policy takes uint8 images \(0\.\.255\)"):
        policy.predict(data.images[:2] / 255.0, data.kinematics[:2])
    # the conversion the message gives is the camera's own image, so the same prediction, bit for bit
    converted = (data.images[:2] / 255.0 * 255).round().astype(np.uint8)
    assert np.array_equal(policy.predict(converted, data.kinematics[:2]), wheel)


def test_a_policy_without_the_image_predicts_without_images():
    data = _transitions()
    policy = Policy(PolicyConfig(use_image=False, epochs=1, min_updates=2)).fit(data)
    without = policy.predict(None, data.kinematics[:3])
    assert without.shape == (3,) and np.array_equal(without, policy.predict(data.images[:3], data.kinematics[:3]))


# ---------------------------------------------------------------- 4. shapes and lists
def test_predict_names_the_kinematics_shape_it_takes():
    data = _transitions()
    policy = Policy(TINY).fit(data)
    with pytest.raises(ConfigError, match=r"kinematics of shape \(6, 5\); the policy takes \(n, 6\) rows of \[x, y"):
        policy.predict(data.images[:6], np.zeros((6, 5)))
    with pytest.raises(ConfigError, match=r"3 images for 2 rows of kinematics; give one each"):
        policy.predict(data.images[:3], data.kinematics[:2])
    one = policy.predict(data.images[:1], data.kinematics[0])  # (6,): one state
    assert one.shape == (1,) and one[0] == policy.predict(data.images[:1], data.kinematics[:1])[0]


def test_transitions_take_lists_as_arrays_and_refuse_bad_shapes_by_name():
    data = _transitions(n=3)
    listed = Transitions(data.images, data.kinematics.tolist(), data.labels.tolist(), list(data.raw_labels),
                         [math.nan] * 3, [0, 0, 0])  # fmt: skip
    assert listed.labels.tolist() == data.labels.tolist() and listed.rounds.tolist() == [0, 0, 0]
    assert len(listed) == 3 and listed[1].label == data.labels[1] and listed.kinematics.shape == (3, 6)
    with pytest.raises(
        ConfigError, match=r"Transitions.images must be \(N, H, W, 3\) uint8, got \(3, 32, 64, 3\) int64"
    ):
        _transitions(n=3, images=data.images.tolist())
    with pytest.raises(ConfigError, match=r"Transitions.kinematics must be \(N, 6\) rows of \[x, y, heading, speed"):
        _transitions(n=3, kinematics=np.zeros((3, 5)).tolist())
    with pytest.raises(
        ConfigError, match=r"Transitions.labels must be \(N,\), one value per state, got shape \(3, 1\)"
    ):
        _transitions(n=3, labels=data.labels[:, None])


# ---------------------------------------------------------------- 5. learner config
@pytest.mark.parametrize(
    "changes, message",
    [
        ({"rounds": True}, r"LearnerConfig.rounds must be an integer >= 0, got True"),
        ({"rounds": 1.5}, r"LearnerConfig.rounds must be an integer >= 0, got 1.5"),
        (
            {"time_limit": -1.0},
            r"LearnerConfig.time_limit must be a finite number of seconds > 0 \(None: the scene's\), got -1.0",
        ),
        ({"time_limit": math.nan}, r"LearnerConfig.time_limit must be a finite number of seconds > 0 .*, got nan"),
        ({"time_limit": math.inf}, r"LearnerConfig.time_limit must be a finite number of seconds > 0 .*, got inf"),
        ({"time_limit": 0}, r"LearnerConfig.time_limit must be a finite number of seconds > 0 .*, got 0"),
        ({"time_limit": "3"}, r"LearnerConfig.time_limit must be a finite number of seconds > 0 .*, got '3'"),
    ],
)
def test_learner_config_refuses_rounds_and_time_limits_out_of_range(changes, message):
    with pytest.raises(ConfigError, match=message):
        LearnerConfig(**changes)


def test_learner_config_keeps_valid_time_limits():
    assert [LearnerConfig(time_limit=v).time_limit for v in (None, 3.0, 2, np.float64(0.5))] == [None, 3.0, 2, 0.5]
    assert LearnerConfig(rounds=np.int64(2)).rounds == 2
