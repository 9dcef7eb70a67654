"""Networks built from a seed in several threads at once get the weights their seed gives (the study app builds
each participant's policy in that participant's session thread)."""

import sys
import threading

import torch

from mindmeld_lfd.lfd import Policy, PolicyConfig
from mindmeld_lfd.seeding import seeded_build


def _weights(policy: Policy) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in policy.network_.parameters()])


def test_policies_built_in_two_threads_at_once_have_the_weights_of_their_seed_alone():
    configs = {"p003": PolicyConfig(seed=3), "p004": PolicyConfig(seed=4)}
    alone = {name: _weights(Policy(config)) for name, config in configs.items()}  # what a resume rebuilds
    assert not torch.equal(alone["p003"], alone["p004"])
    differing = {name: 0 for name in configs}
    start = threading.Barrier(len(configs))

    def build(name: str) -> None:
        for _ in range(10):
            start.wait(timeout=30)
            differing[name] += not torch.equal(_weights(Policy(configs[name])), alone[name])

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads often, so that unlocked builds would interleave their draws
    try:
        threads = [threading.Thread(target=build, args=(name,)) for name in configs]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=120)
    finally:
        sys.setswitchinterval(interval)
    assert differing == {"p003": 0, "p004": 0}


def test_a_seeded_build_leaves_the_callers_random_stream_as_it_was():
    torch.manual_seed(11)
    expected = torch.rand(3)
    torch.manual_seed(11)
    with seeded_build(0):
        inside = torch.rand(3)
    assert torch.equal(torch.rand(3), expected)  # the caller's stream goes on as if no build had run
    torch.manual_seed(0)
    assert torch.equal(inside, torch.rand(3))  # inside, the generator started at the seed
