"""One label oracle shared by several threads (the study app's sessions): the labels one thread alone gets, no
exception, and a cache that reloads to the same labels; a damaged cache file is skipped, not fatal."""

from __future__ import annotations

import logging
import sys
import threading
import time

import numpy as np
import pytest

from mindmeld_lfd.expert import label_cache
from mindmeld_lfd.expert import oracle as oracle_module
from mindmeld_lfd.expert.label_cache import LabelStore
from mindmeld_lfd.expert.oracle import LabelOracle
from mindmeld_lfd.sim.scene import get_scene

THREADS, STATES = 3, 30


@pytest.fixture
def fast_switching():
    """Threads switch every microsecond (not every 5 ms), so their critical sections interleave within a test."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        yield
    finally:
        sys.setswitchinterval(before)


def _states(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(5, 35, n), rng.uniform(5, 35, n), rng.uniform(-3, 3, n)])


def _run_threads(target, count: int) -> list[str]:
    errors: list[str] = []

    def guarded(k):
        try:
            target(k)
        except Exception as error:  # a session thread's failure, reported by the test instead of lost
            errors.append(f"{type(error).__name__}: {error}")

    threads = [threading.Thread(target=guarded, args=(k,)) for k in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert not any(thread.is_alive() for thread in threads)
    return errors


def test_threads_sharing_one_oracle_get_one_threads_labels_and_a_cache_that_reloads(
    tmp_path, monkeypatch, fast_switching
):
    """End to end: threads sharing one oracle get one thread's labels and leave a cache that reloads them. It does
    not catch the race by itself (it passed with the locks removed, three runs of three); the tests below pin each
    locked step with a forced pause inside it."""
    scene = get_scene("calibration_1")
    poses = _states(7, STATES)
    alone = LabelOracle(scene, persist=False).labels(poses, 4.0)
    warm = LabelOracle(scene, cache_dir=tmp_path)  # the field computed and saved first: the race is over labels
    assert warm.field_ is not None and not warm.field_loaded_from_cache_
    monkeypatch.setattr(oracle_module, "FLUSH_EVERY", 3)  # a flush every few labels, from every thread
    shared = LabelOracle(scene, cache_dir=tmp_path)
    got = np.full((THREADS, STATES), np.nan)

    def session(k):  # every thread asks every state, one at a time as a live teacher does, in its own order
        for i in np.random.default_rng(k).permutation(STATES):
            got[k, i] = shared.label(poses[i], 4.0)

    assert _run_threads(session, THREADS) == []
    for k in range(THREADS):
        np.testing.assert_array_equal(got[k], alone)
    shared.flush()
    files = sorted(shared.cache_path.glob("labels-*.npz"))
    for path in files:
        with np.load(path) as data:
            assert data["keys"].shape == (len(data["options"]), 5)
    reloaded = LabelOracle(scene, cache_dir=tmp_path)
    monkeypatch.setattr(reloaded, "_solve", lambda *state: pytest.fail("a label was not in the cache"))
    assert reloaded.cached_labels == STATES  # no flush lost or overwrote another's labels
    np.testing.assert_array_equal(reloaded.labels(poses, 4.0), alone)


# Without the locks the race above needs luck to show (it did not in three runs of that test with the locks
# removed), so each guarded step is also tested alone, with a pause inside it where another thread could cut in.


class _SlowNumber(int):
    """A flush counter whose increment pauses between reading the count and writing it back."""

    def __add__(self, other):
        time.sleep(0.05)
        return _SlowNumber(int(self) + other)


def test_flushes_from_two_threads_never_share_a_file_name(tmp_path, monkeypatch):
    store = LabelStore(tmp_path)
    store._flushes = _SlowNumber(0)
    names = []
    monkeypatch.setattr(label_cache, "atomic_savez", lambda path, **arrays: names.append(path.name))
    label = {(k, 0, 0, 0, 0): np.zeros((3, 2)) for k in range(2)}
    assert _run_threads(lambda k: store.save(label), 4) == []
    assert len(set(names)) == 4, names


class _PausingDict(dict):
    """Unsaved labels whose clear() pauses first: a label inserted meanwhile would be cleared unsaved."""

    def __init__(self, clearing: threading.Event):
        super().__init__()
        self.clearing = clearing

    def clear(self):
        self.clearing.set()
        time.sleep(0.3)
        super().clear()


def test_a_label_computed_during_a_flush_is_kept_for_the_next(tmp_path):
    scene = get_scene("calibration_1")
    oracle = LabelOracle(scene, cache_dir=tmp_path)
    first, second = _states(1, 2)
    oracle.label(first, 4.0)  # the field and the first label ready
    oracle.flush()
    clearing = threading.Event()
    oracle._unsaved = _PausingDict(clearing)
    oracle._unsaved[(1, 1, 1, 1, 1)] = np.zeros((3, 2))  # something to flush

    def step(k):
        if k == 0:
            oracle.flush()
        else:  # the second state is solved and inserted while the flush clears
            assert clearing.wait(10)
            oracle.label(second, 4.0)

    assert _run_threads(step, 2) == []
    assert len(oracle._unsaved) == 1  # the second label, for the next flush
    oracle.flush()
    assert LabelOracle(scene, cache_dir=tmp_path).cached_labels == 3  # the first, the one flushed, the second


def test_two_threads_at_first_use_load_the_cache_and_compute_the_field_once(tmp_path, monkeypatch):
    scene = get_scene("calibration_1")
    oracle = LabelOracle(scene, cache_dir=tmp_path)
    calls = {"load": 0, "field": 0}
    load, compute = oracle._store.load, oracle_module.compute_field

    def slow_load():
        calls["load"] += 1
        time.sleep(0.2)
        return load()

    def slow_field(*args):
        calls["field"] += 1
        time.sleep(0.2)
        return compute(*args)

    monkeypatch.setattr(oracle._store, "load", slow_load)
    monkeypatch.setattr(oracle_module, "compute_field", slow_field)
    poses = _states(2, 2)
    labels = np.full(2, np.nan)

    def first_use(k):
        labels[k] = oracle.label(poses[k], 4.0)

    assert _run_threads(first_use, 2) == []
    assert calls == {"load": 1, "field": 1}
    np.testing.assert_array_equal(labels, LabelOracle(scene, persist=False).labels(poses, 4.0))


def test_a_cache_file_whose_arrays_disagree_is_skipped_with_one_warning(tmp_path, caplog):
    scene = get_scene("calibration_1")
    writer = LabelOracle(scene, cache_dir=tmp_path)
    poses = _states(3, 4)
    labels = writer.labels(poses, 4.0)
    writer.flush()
    bad = writer.cache_path / "labels-damaged-000001.npz"
    np.savez(bad, keys=np.zeros((3, 5), dtype=np.int64), options=np.zeros((2, 3, 2)))
    with caplog.at_level(logging.WARNING, logger=label_cache.__name__):
        reader = LabelOracle(scene, cache_dir=tmp_path)
        assert reader.cached_labels == 4  # the good file's labels; the damaged one's are not trusted
    warnings = [record.getMessage() for record in caplog.records]
    assert len(warnings) == 1 and str(bad) in warnings[0] and "(3, 5)" in warnings[0] and "(2, 3, 2)" in warnings[0]
    np.testing.assert_array_equal(reader.labels(poses, 4.0), labels)


def test_labels_whose_save_fails_are_written_by_the_next_flush(tmp_path, monkeypatch):
    scene = get_scene("calibration_1")
    oracle = LabelOracle(scene, cache_dir=tmp_path)
    poses = _states(4, 3)
    labels = oracle.labels(poses, 4.0)
    save, calls = LabelStore.save, []

    def full_disk_once(store, new):
        calls.append(len(new))
        if len(calls) == 1:
            raise OSError(28, "No space left on device")
        return save(store, new)

    monkeypatch.setattr(LabelStore, "save", full_disk_once)
    with pytest.raises(OSError, match="No space left"):
        oracle.flush()
    assert len(oracle._unsaved) == 3  # put back, not lost
    oracle.flush()
    assert calls == [3, 3] and oracle._unsaved == {}
    reloaded = LabelOracle(scene, cache_dir=tmp_path)
    monkeypatch.setattr(reloaded, "_solve", lambda *state: pytest.fail("a label was not in the cache"))
    assert reloaded.cached_labels == 3
    np.testing.assert_array_equal(reloaded.labels(poses, 4.0), labels)
