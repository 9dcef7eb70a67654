"""Warm rounds that train only the top of the policy (``PolicyConfig.warm_trainable``): the fixed convolutions
stay bit-identical, their cached output is theirs, the rounds stay deterministic and still fit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.lfd import Policy, PolicyConfig, evaluate
from mindmeld_lfd.lfd.policy import adam_steps, frozen_convolutions

QUICK = PolicyConfig(epochs=1, min_updates=60, warm_updates=40)


def weights(policy: Policy) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in policy.network_.state_dict().items()}


def relabelled(d, shift: float):
    return replace(d, labels=np.clip(d.labels + shift, -540.0, 540.0))


@pytest.mark.parametrize(
    ("trainable", "fixed"), [("head", ("image.0", "image.2", "image.4")), ("last_conv", ("image.0", "image.2"))]
)
def test_a_warm_round_keeps_the_fixed_convolutions_and_trains_the_rest(bend_demonstration, trainable, fixed):
    d = bend_demonstration
    policy = Policy(replace(QUICK, warm_trainable=trainable)).fit(d)
    before = weights(policy)
    policy.fit(relabelled(d, 40.0))
    after = weights(policy)
    for name in before:
        if name.startswith(fixed):
            assert torch.equal(before[name], after[name]), name
        else:  # every other layer moved
            assert (after[name] - before[name]).abs().max() > 1e-4, name
    # the cold first round trains everything, and a warm round with "all" too
    every = Policy(replace(QUICK, warm_trainable="all"))
    untrained = weights(every)
    every.fit(d)
    trained = weights(every)
    every.fit(relabelled(d, 40.0))
    for name in untrained:
        assert (trained[name] - untrained[name]).abs().max() > 1e-4, name
        assert (weights(every)[name] - trained[name]).abs().max() > 1e-4, name


def test_the_cached_features_are_the_fixed_convolutions_output_computed_once_per_new_state(bend_demonstration):
    d = bend_demonstration
    policy = Policy(replace(QUICK, warm_trainable="last_conv")).fit(d)
    seen: list[int] = []
    policy.network_.image[0].register_forward_hook(lambda module, args, out: seen.append(len(args[0])))
    policy.fit(d)  # the first warm round: every state is new
    more = d.extend(relabelled(d.select(slice(20, 29)), 20.0))
    policy.fit(more)  # the next: only the 9 new states go through the convolutions
    assert seen == [len(d), 9]
    with torch.no_grad():
        images = torch.as_tensor(more.images).float().div(255.0).permute(0, 3, 1, 2)
        expected = policy.network_.frozen_part(2)(images)
    cached = policy.frozen_features_.features
    assert cached.shape == (len(more), 8, 16, 16)  # (N, H', W', C'): after two convolutions, channels-last
    torch.testing.assert_close(cached.permute(0, 3, 1, 2), expected, rtol=0, atol=1e-6)
    # "head": every convolution fixed, the cache is the flattened image branch
    head = Policy(replace(QUICK, warm_trainable="head")).fit(d).fit(more)
    with torch.no_grad():
        torch.testing.assert_close(head.frozen_features_.features, head.network_.image(images), rtol=0, atol=1e-6)
    assert head.frozen_features_.features.shape == (len(more), 512)
    # convolutions changed under the cache (here by hand): every state's features are computed again
    with torch.no_grad():
        policy.network_.image[0].bias.add_(0.1)
    seen.clear()
    policy.fit(more)
    assert seen == [len(more)]


def test_frozen_warm_rounds_are_deterministic_and_take_the_rule_s_adam_steps(bend_demonstration, adam_steps_taken):
    d = bend_demonstration
    config = replace(QUICK, warm_trainable="head", seed=5)
    more = d.extend(relabelled(d.select(slice(0, 20)), 30.0))
    one = Policy(config).fit(d).fit(d).fit(more)
    two = Policy(config).fit(d).fit(d).fit(more)
    for (name, a), b in zip(one.network_.state_dict().items(), two.network_.state_dict().values(), strict=True):
        assert torch.equal(a, b), name
    assert one.losses_ == two.losses_
    other = Policy(replace(config, seed=6)).fit(d).fit(d).fit(more)
    assert not torch.equal(one.network_.head[0].weight, other.network_.head[0].weight)
    counted = adam_steps_taken
    policy = Policy(config)
    for _ in range(2):
        counted.append(0)
        policy.fit(d)
    assert counted == [adam_steps(len(d), config, warm=False), adam_steps(len(d), config, warm=True)] == [60, 40]


def test_a_head_round_still_fits_new_labels_and_the_policy_drives(bend_demonstration, bend_scene):
    d = bend_demonstration
    policy = Policy(PolicyConfig(epochs=40, min_updates=0, warm_updates=300, warm_trainable="head")).fit(d)
    shifted = relabelled(d, 60.0)  # every label 60 degrees further left
    before = np.abs(policy.predict(d.images, d.kinematics) - shifted.labels).mean()
    policy.fit(shifted)
    after = np.abs(policy.predict(d.images, d.kinematics) - shifted.labels).mean()
    assert before > 55.0 and after < 6.0  # degrees
    assert policy.losses_[-1] < 2e-4  # (wheel / 540)^2: under 8 degrees rms
    assert frozen_convolutions(policy.config, warm=True) == 3 and frozen_convolutions(policy.config, warm=False) == 0
    # a normal policy: after a head round on its own demonstration it still drives to the ball
    again = Policy(policy.config).fit(d).fit(d)
    assert again.frozen_features_ is not None
    ((result, _),) = evaluate([again], bend_scene)
    assert result.goal_reached and not result.collided


def test_warm_trainable_is_checked(bend_demonstration):
    with pytest.raises(ConfigError, match="PolicyConfig.warm_trainable = 'convs'"):
        PolicyConfig(warm_trainable="convs")
    assert frozen_convolutions(PolicyConfig(warm_trainable="head", use_image=False), warm=True) == 0
    assert frozen_convolutions(PolicyConfig(warm_trainable="last_conv", channels=(4,)), warm=True) == 0


def test_a_head_trained_policy_saves_the_whole_network_and_loads_with_weights_only(tmp_path, bend_demonstration):
    d = bend_demonstration
    policy = Policy(replace(QUICK, warm_trainable="head")).fit(d).fit(d)
    policy.save(tmp_path / "p")
    state = torch.load(tmp_path / "p" / "weights.pt", weights_only=True)
    assert set(state) == set(Policy(QUICK).network_.state_dict())  # the same format as a default policy's
    loaded = Policy.load(tmp_path / "p")
    assert loaded.config.warm_trainable == "head" and loaded.frozen_features_ is None
    np.testing.assert_array_equal(loaded.predict(d.images, d.kinematics), policy.predict(d.images, d.kinematics))
    before = loaded.network_.image[4].weight.detach().clone()
    loaded.fit(d)  # a warm round after loading: the cache is rebuilt, the convolutions stay
    assert torch.equal(loaded.network_.image[4].weight, before) and len(loaded.frozen_features_.features) == len(d)
