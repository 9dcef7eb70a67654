"""The uncertainty-gated correction: full correction on calibration-like windows, the raw label far from them,
on sequences shorter than the window and (partly) at the lock."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.meld.gating import CorrectionGate, GateConfig, distance_gate, length_gate
from mindmeld_lfd.tasks.dataset import from_frame

HALF_WIDTH = 3


def _smooth_tasks(gains) -> pd.DataFrame:
    rows = []
    for person, gain in gains.items():
        for task in range(4):
            rng = np.random.default_rng(task)
            t = np.arange(50) * 0.1
            o = 400.0 * np.sin(t * rng.uniform(0.4, 1.2) + rng.uniform(0, 6))
            rows.append(
                pd.DataFrame(
                    {
                        "participant": person,
                        "task": f"task_{task}",
                        "step": np.arange(50),
                        "time": t,
                        "label_0": np.clip(gain * o, -540, 540),
                        "truth_0": o,
                    }
                )
            )
    return pd.concat(rows, ignore_index=True)


@pytest.fixture(scope="module")
def fitted():
    data = from_frame(_smooth_tasks({"a": 0.6, "b": 1.0, "c": 1.5}), "smooth people")
    config = MindMeldConfig(
        hidden_size=8,
        head_size=16,
        half_width=HALF_WIDTH,
        max_epochs=5,
        min_epochs=5,
        batch_size=64,
        label_scale=(540.0,),
        action_low=(-540.0,),
        action_high=(540.0,),
        progress=False,
        seed=0,
    )
    model = MindMeld(config).fit(data)
    return model, data, CorrectionGate().fit(model, data)


def test_calibration_like_windows_keep_the_full_correction(fitted):
    model, data, gate = fitted
    labels = data.subset(participants=["a"]).table.query("task == 'task_1'")["label_0"].to_numpy()
    g = gate.gate(model, labels)
    assert g.mean() > 0.95 and g.min() > 0.5
    w = model.training_embedding("a").w
    np.testing.assert_allclose(
        gate.correct(model, labels, w)[:, 0], labels + g * model.predict_difference(labels[:, None], w)[:, 0]
    )


def test_far_from_calibration_the_gate_falls_back_to_the_raw_label(fitted):
    model, _, gate = fitted
    w = model.training_embedding("c").w
    chatter = np.where(np.arange(60) % 2 == 0, 450.0, -450.0)  # a sign flip every step: never seen
    assert gate.distances(model, chatter).min() > 2 * gate.threshold_
    assert np.all(gate.gate(model, chatter) == 0.0)
    np.testing.assert_array_equal(gate.correct(model, chatter, w)[:, 0], chatter)
    # the ungated correction does move these labels
    assert np.abs(model.correct(chatter, w)[:, 0] - chatter).mean() > 1.0


def test_short_sequences_and_saturated_labels_are_trusted_less(fitted):
    model, data, gate = fitted
    w = model.training_embedding("c").w
    short = np.linspace(100.0, 200.0, 2 * HALF_WIDTH + 1)
    np.testing.assert_array_equal(gate.correct(model, short, w)[:, 0], short)
    assert gate.shortest_ == 50
    assert length_gate(2 * HALF_WIDTH + 1, HALF_WIDTH, 50) == 0.0
    assert length_gate(50, HALF_WIDTH, 50) == 1.0
    assert length_gate(24, HALF_WIDTH, 50) == pytest.approx((24 - 7) / (50 - 7))
    labels = data.subset(participants=["c"]).table["label_0"].to_numpy()[:50]
    saturated = np.abs(labels) >= 539.0  # within 0.1 % of the range of the lock
    assert 3 <= saturated.sum() <= 40  # the gain-1.5 person is at the lock part of the time
    g = gate.gate(model, labels)
    plain = CorrectionGate(GateConfig(saturated_gate=1.0)).fit(model, data).gate(model, labels)
    assert plain[saturated].mean() > 0.9  # in calibration, saturation itself is not far from anything
    np.testing.assert_allclose(g[saturated], 0.5 * plain[saturated])
    np.testing.assert_allclose(g[~saturated], plain[~saturated])


def test_distance_gate_shape_and_bad_options():
    np.testing.assert_allclose(distance_gate(np.array([0.5, 1.0, 1.5, 2.0, 3.0]), 1.0, 2.0), [1, 1, 0.5, 0, 0])
    with pytest.raises(ConfigError, match="GateConfig.falloff"):
        GateConfig(falloff=1.0)
    with pytest.raises(ConfigError, match="GateConfig.quantile"):
        GateConfig(quantile=1.0)
    with pytest.raises(ModelError, match="fit the gate"):
        CorrectionGate().gate(None, np.zeros(10))
