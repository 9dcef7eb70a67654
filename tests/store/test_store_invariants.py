"""Invariants over any values: every float64 a record may hold comes back from the store with the same bits."""

import itertools
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from store_fixtures import STUDY, participant, study_record

from mindmeld_lfd.errors import RecordError
from mindmeld_lfd.store import EmbeddingRecord, StudyStore, TickSeries
from mindmeld_lfd.store.ticks import decode_ticks, encode_ticks

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
degrees = st.floats(-540.0, 540.0, width=64)  # the wheel and the labels: wheel degrees (-0.0, subnormals included)
label = st.one_of(degrees, st.just(float("nan")))


_ROUNDS = itertools.count()


def _bits(values) -> list[int]:
    return [struct.unpack("<q", struct.pack("<d", float(v)))[0] for v in values]


@st.composite
def tick_series(draw):
    n = draw(st.integers(0, 30))
    columns = {name: draw(st.lists(finite, min_size=n, max_size=n)) for name in ("x", "y", "heading", "speed")}
    columns["wheel"] = draw(st.lists(degrees, min_size=n, max_size=n))
    time = np.sort(np.array(draw(st.lists(finite, min_size=n, max_size=n)), dtype=float))
    labels = {
        name: (draw(st.lists(label, min_size=n, max_size=n)) if draw(st.booleans()) else None)
        for name in ("label", "optimal", "corrected")
    }
    return TickSeries(time=time, **columns, **labels)


@settings(max_examples=60, deadline=None)
@given(tick_series())
def test_tick_blobs_keep_every_bit(ticks):
    back = decode_ticks(encode_ticks(ticks))
    for name, values in ticks.columns().items():
        assert _bits(getattr(back, name)) == _bits(values), name  # -0.0, subnormals and NaN included
    assert back.columns().keys() == ticks.columns().keys()


@pytest.fixture(scope="module")
def store():
    with StudyStore.create("sqlite://") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01")])
        store.begin_participant(STUDY, "p01")
        yield store


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(finite, min_size=1, max_size=8))
def test_embeddings_keep_every_bit(store, vector):
    source = f"round {next(_ROUNDS)}"  # each example its own source: an embedding is stored once per source
    store.record_embedding(STUDY, EmbeddingRecord("p01", source, vector))
    frame = store.embeddings(STUDY).set_index("source")
    assert _bits(frame.loc[source, "vector"]) == _bits(vector)


def test_labels_may_be_nan_but_not_infinite():
    zeros = [np.zeros(3)] * 6
    TickSeries(*zeros, label=np.array([np.nan, 1.0, 2.0]))
    with pytest.raises(RecordError, match="TickSeries.label must be a finite label, or NaN .* got 'inf at tick 2'"):
        TickSeries(*zeros, label=np.array([0.0, 1.0, np.inf]))
    with pytest.raises(RecordError, match=r"EmbeddingRecord.vector must be a 1-D sequence of numbers, got 'array of"):
        EmbeddingRecord("p01", "calibration", np.zeros((2, 2)))
