"""The encoder option: the paper's bidirectional LSTM (default) or dilated convolutions over the same window."""

import numpy as np
import pytest
import torch

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.meld.evaluate import label_improvement
from mindmeld_lfd.meld.network import MeldNetwork, NetworkShape
from mindmeld_lfd.meld.windows import sequence_windows


def test_the_option_chooses_the_encoder_and_its_size():
    lstm = MeldNetwork(MindMeldConfig().network_shape(1, 0, "mlp", 8), 2)
    conv = MeldNetwork(MindMeldConfig(encoder="conv").network_shape(1, 0, "mlp", 8), 2)
    assert isinstance(lstm.encoder.lstm, torch.nn.LSTM) and not hasattr(lstm.encoder, "conv")
    assert [type(m).__name__ for m in conv.encoder.conv] == ["Conv1d", "GELU"] * 3 and not hasattr(conv.encoder, "lstm")
    assert [m.dilation[0] for m in conv.encoder.conv if isinstance(m, torch.nn.Conv1d)] == [1, 2, 4]
    assert lstm.encoder.size == 4 * 16 + 2 * 17 and conv.encoder.size == 2 * 16 + 2 * 17  # window skip: 2 x 17
    window, mask = sequence_windows(np.random.default_rng(0).normal(size=(12, 1)), 8)
    z = conv.encoder(torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask))
    assert z.shape == (12, conv.encoder.size)
    with pytest.raises(ConfigError, match="encoder"):
        MindMeldConfig(encoder="gru")


def test_padding_values_do_not_change_the_conv_encoding():
    shape = NetworkShape(k=2, half_width=3, embedding_dim=2, hidden_size=8, head_size=16, encoder="conv")
    net = MeldNetwork(shape, n_participants=1, generator=torch.Generator().manual_seed(1))
    window, mask = sequence_windows(np.random.default_rng(2).normal(size=(10, 2)), 3)
    x, m = torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask)
    garbage = x.clone()
    garbage[~m] = 1e3 * torch.randn(int((~m).sum()), 2)
    with torch.no_grad():
        clean, dirty, unmasked = net.encoder(x, m), net.encoder(garbage, m), net.encoder(garbage, torch.ones_like(m))
    assert torch.equal(clean, dirty)
    assert float((unmasked[0] - clean[0]).abs().max()) > 1e-3  # the mask matters


def test_a_conv_fit_corrects_a_pure_gain_person_and_round_trips(gain_dataset, tmp_path):
    from meld_fixtures import TINY, smooth_truth

    model = MindMeld(TINY.replace(encoder="conv", max_epochs=20, min_epochs=20, patience=20)).fit(gain_dataset)
    o = smooth_truth(1, 40, 1)
    corrected = model.correct(1.4 * o, model.embeddings_["p_high"])
    assert label_improvement(1.4 * o, corrected, o).improvement_mae > 0.9  # 0.960 measured
    loaded = MindMeld.load(model.save(tmp_path / "conv"))
    assert loaded.config.encoder == "conv"
    assert np.array_equal(loaded.correct(1.4 * o, model.embeddings_["p_high"]), corrected)
