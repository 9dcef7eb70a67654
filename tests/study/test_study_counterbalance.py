"""Counterbalancing: all six orders of BC, DAgger and MIND MELD-DAgger equally often."""

from collections import Counter

import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.counterbalance import LFD_CONDITIONS, all_orders, condition_orders


def test_twelve_participants_get_each_of_the_six_orders_twice():
    orders = condition_orders(12, seed=3)
    counts = Counter(orders)
    assert len(all_orders()) == 6
    assert set(counts) == set(all_orders())
    assert sorted(counts.values()) == [2] * 6
    assert all(sorted(o) == sorted(LFD_CONDITIONS) for o in orders)


@pytest.mark.parametrize("n", [1, 5, 7, 11, 42])
def test_any_number_of_participants_is_balanced_within_one(n):
    counts = Counter(condition_orders(n, seed=0))
    assert sum(counts.values()) == n
    full = [counts.get(o, 0) for o in all_orders()]
    assert max(full) - min(full) <= 1


def test_orders_are_a_prefix_stable_function_of_the_seed():
    assert condition_orders(12, seed=5) == condition_orders(12, seed=5)
    assert condition_orders(13, seed=5)[:12] == condition_orders(12, seed=5)
    assert condition_orders(12, seed=5) != condition_orders(12, seed=6)
    with pytest.raises(ConfigError, match="integer >= 0"):
        condition_orders(-1)


def test_a_seed_of_2_32_or_more_is_refused_not_taken_modulo_2_32():
    from mindmeld_lfd.study.study_config import StudyConfig
    from mindmeld_lfd.study.teachers import participant_seed, population

    # small seeds give what they always gave
    assert condition_orders(6, 0)[:2] == [("bc", "mindmeld", "dagger"), ("dagger", "bc", "mindmeld")]
    assert participant_seed(0, "test", 0) == 2103381653 and participant_seed(3, "calibration", 1) == 853185159
    assert population("test", 3, 2**32 - 1).seed == 9999  # seed + 10_000, modulo 2**32 as it always was
    for call in (
        lambda: condition_orders(6, 2**32),
        lambda: participant_seed(2**32, "test", 0),
        lambda: population("calibration", 3, 2**32),
    ):
        with pytest.raises(ConfigError, match=r"0\.\.4294967295"):
            call()
    for field in ("seed", "task_seed"):
        with pytest.raises(ConfigError, match=rf"StudyConfig\.{field} must be a whole number in 0\.\.4294967295"):
            StudyConfig(**{field: 2**32})
    assert StudyConfig(seed=2**32 - 1).policy_config(41).seed == (2**32 - 1) * 100 + 41
