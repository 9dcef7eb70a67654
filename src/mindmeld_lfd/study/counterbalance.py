"""Counterbalancing of a within-subjects study (MIND MELD Sec. V-E): every order of the conditions equally often.

The three LfD conditions have ``3! = 6`` orders. Participants are taken in blocks of six; each block
gets all six orders, shuffled by the study seed. Over any multiple of six participants every order
occurs equally often, and over any other number no order occurs more than once more than another.
"""

from __future__ import annotations

import itertools

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.teachers.population import check_seed

LFD_CONDITIONS = ("bc", "dagger", "mindmeld")
"""The study's conditions (oracle-DAgger is an upper bound run for everyone, not a condition)."""


def all_orders(conditions: tuple[str, ...] = LFD_CONDITIONS) -> list[tuple[str, ...]]:
    """Every order of ``conditions``, in lexicographic order of their positions."""
    return list(itertools.permutations(conditions))


def condition_orders(n: int, seed: int = 0, conditions: tuple[str, ...] = LFD_CONDITIONS) -> list[tuple[str, ...]]:
    """The condition order of each of ``n`` participants: blocks of all orders, each block shuffled by ``seed``."""
    if not (isinstance(n, int | np.integer) and n >= 0):
        raise ConfigError(f"the number of participants to counterbalance must be an integer >= 0, got {n!r}")
    orders = all_orders(tuple(conditions))
    rng = np.random.default_rng([check_seed(seed, "the counterbalancing seed"), 6])
    out: list[tuple[str, ...]] = []
    while len(out) < n:
        out.extend(orders[i] for i in rng.permutation(len(orders)))
    return out[:n]
