"""Building a torch network from a seed while other threads build theirs.

A ``torch.nn`` layer draws its initial weights from torch's process-wide random generator, which every thread
shares. The study app runs each participant's session in a thread of its own: two test participants' policies
(``lfd.Policy``) and the MIND MELD fit can be built at the same moment, and a build whose draws another thread's
seed or draws interleave with starts from other weights than its seed gives -- a resumed participant's rebuilt
policy would no longer be the one their stored labels were given to. :func:`seeded_build` is the package's one
way to seed that generator: it holds one process-wide lock for the whole build, seeds the generator, and restores
its state afterwards (the caller's own stream is left as it was). The package's other random draws use their own
``torch.Generator`` objects.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import torch

_GLOBAL_GENERATOR = threading.Lock()
"""Held while a network is built from torch's process-wide generator (one build at a time, in any thread)."""


@contextlib.contextmanager
def seeded_build(seed: int) -> Iterator[None]:
    """Within the block torch's process-wide generator starts at ``seed`` and no other thread's build draws from it;
    its state before the block is restored after."""
    with _GLOBAL_GENERATOR, torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield
