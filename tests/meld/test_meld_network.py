"""Shapes of the three subnetworks and masking at rollout edges."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mindmeld_lfd.meld.network import MeldNetwork, NetworkShape, meld_loss
from mindmeld_lfd.meld.windows import sequence_windows, window_rows


@pytest.mark.parametrize("k", [1, 3])
def test_shapes_for_k(k):
    shape = NetworkShape(k=k, half_width=4, embedding_dim=2, hidden_size=8, head_size=16)
    net = MeldNetwork(shape, n_participants=5, generator=torch.Generator().manual_seed(0))
    window, mask = sequence_windows(np.random.default_rng(0).normal(size=(30, k)), 4)
    assert window.shape == (30, 9, k) and mask.shape == (30, 9)
    w = net.embeddings[torch.zeros(30, dtype=torch.long)]
    d_hat, mean, log_variance = net(torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask), w)
    assert d_hat.shape == (30, k)
    assert mean.shape == (30, 2) and log_variance.shape == (30, 2)
    loss = meld_loss(d_hat, torch.zeros(30, k), w, mean, log_variance, 1.0)
    assert loss.total.ndim == 0 and float(loss.total.detach()) > 0


def test_edge_windows_are_kept_and_masked():
    rows, real = window_rows(np.array([3, 5]), half_width=2)
    assert rows.shape == (8, 5)  # every step has a window, edges included
    assert real[0].tolist() == [False, False, True, True, True]
    assert real[2].tolist() == [True, True, True, False, False]
    assert real[3].tolist() == [False, False, True, True, True]  # the second task starts fresh


def test_padding_values_do_not_change_the_encoding():
    shape = NetworkShape(k=2, half_width=3, embedding_dim=2, hidden_size=8, head_size=16)
    net = MeldNetwork(shape, n_participants=1, generator=torch.Generator().manual_seed(1))
    window, mask = sequence_windows(np.random.default_rng(2).normal(size=(10, 2)), 3)
    x = torch.as_tensor(window, dtype=torch.float32)
    m = torch.as_tensor(mask)
    garbage = x.clone()
    garbage[~m] = 1e3 * torch.randn(int((~m).sum()), 2)
    with torch.no_grad():
        clean, dirty = net.encoder(x, m), net.encoder(garbage, m)
    assert (~m).sum() == 2 * (1 + 2 + 3)
    assert torch.equal(clean, dirty)
    # and the mask matters: treating padded slots as real changes the edge encodings
    with torch.no_grad():
        unmasked = net.encoder(garbage, torch.ones_like(m))
    assert float((unmasked[0] - clean[0]).abs().max()) > 1e-3


def test_prior_and_amortization_terms():
    """The prior term pulls w towards 0; the amortization term trains q_phi on the true d and never moves w."""
    shape = NetworkShape(k=1, half_width=3, embedding_dim=2, hidden_size=4, head_size=8)
    net = MeldNetwork(shape, n_participants=3, generator=torch.Generator().manual_seed(0))
    window, mask = sequence_windows(np.random.default_rng(0).normal(size=(20, 1)), 3)
    x, m = torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask)
    person = torch.zeros(20, dtype=torch.long)
    d = torch.randn(20, 1, generator=torch.Generator().manual_seed(1))
    z = net.encoder(x, m)
    w = net.embeddings[person]
    d_hat = net.prediction(z, w)
    mean, log_variance = net.recreation(z, d_hat)
    base = meld_loss(d_hat, d, w, mean, log_variance, 1.0, torch.Generator().manual_seed(2))
    amortized = net.recreation(z.detach(), d)
    only = meld_loss(
        d_hat.detach(),
        d,
        w.detach(),
        mean.detach(),
        log_variance.detach(),
        1.0,
        torch.Generator().manual_seed(2),
        amortized=amortized,
        amortization_weight=1.0,
    )
    assert only.amortization is not None and only.prior is None
    net.zero_grad()
    (only.total - base.total.detach()).backward()
    assert net.embeddings.grad is None or float(net.embeddings.grad.abs().sum()) == 0.0
    assert float(net.recreation.net[0].weight.grad.abs().sum()) > 0
    assert all(q.grad is None or float(q.grad.abs().sum()) == 0 for q in net.encoder.parameters())
    with_prior = meld_loss(d_hat, d, w, mean, log_variance, 1.0, torch.Generator().manual_seed(2), prior_weight=0.5)
    expected = base.total + 0.5 * 0.5 * (w**2).sum(-1).mean()
    assert torch.allclose(with_prior.total, expected)


@pytest.mark.parametrize("k", [1, 3])
def test_affine_style_coupling_is_affine_in_w(k):
    """With style_coupling='affine', d_hat = b(z) + B(z) w exactly: midpoints map to midpoints."""
    shape = NetworkShape(k=k, half_width=3, embedding_dim=2, hidden_size=8, head_size=16, style_coupling="affine")
    net = MeldNetwork(shape, n_participants=2, generator=torch.Generator().manual_seed(0))
    window, mask = sequence_windows(np.random.default_rng(3).normal(size=(12, k)), 3)
    with torch.no_grad():
        z = net.encoder(torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask))
        u, v = torch.tensor([1.5, -2.0]), torch.tensor([-0.5, 3.0])
        d_u, d_v, d_mid = (net.prediction(z, w) for w in (u, v, 0.5 * (u + v)))
        b, loading = net.prediction.affine_terms(z)
    assert d_u.shape == (12, k) and loading.shape == (12, k, 2)
    assert torch.allclose(d_mid, 0.5 * (d_u + d_v), atol=1e-5)
    assert torch.allclose(d_u, b + loading @ u, atol=1e-5)
    with pytest.raises(ValueError, match="style_coupling"):
        MeldNetwork(
            NetworkShape(k=1, half_width=1, embedding_dim=2, hidden_size=2, head_size=2, style_coupling="cubic"),
            n_participants=1,
        )


@settings(max_examples=40, deadline=None)
@given(
    lengths=st.lists(st.integers(1, 12), min_size=1, max_size=4),
    half_width=st.integers(0, 5),
    k=st.integers(1, 3),
    seed=st.integers(0, 2**16),
)
def test_windows_equal_a_step_by_step_reference(lengths, half_width, k, seed):
    """The strided windows (sliding_window_view) are exactly the windows written out by hand."""
    from mindmeld_lfd.meld.windows import _windows

    values = np.random.default_rng(seed).normal(size=(sum(lengths), k))
    windows, mask = _windows(values, np.array(lengths), half_width)
    start = 0
    for n in lengths:
        for t in range(n):
            for j, offset in enumerate(range(-half_width, half_width + 1)):
                inside = 0 <= t + offset < n
                assert mask[start + t, j] == inside
                expected = values[start + t + offset] if inside else np.zeros(k)
                assert np.array_equal(windows[start + t, j], expected)
        start += n
    rows, real = window_rows(np.array(lengths), half_width)
    assert np.array_equal(real, mask) and rows.shape == mask.shape


def test_one_pass_of_q_phi_over_both_row_sets_equals_two_passes():
    """The training step runs q_phi once over [z, d_hat] and [z.detach(), d]: same values and gradients as two."""
    from mindmeld_lfd.meld.training import _recreations

    shape = NetworkShape(k=2, half_width=3, embedding_dim=2, hidden_size=4, head_size=8)
    net = MeldNetwork(shape, n_participants=3, generator=torch.Generator().manual_seed(0))
    window, mask = sequence_windows(np.random.default_rng(1).normal(size=(40, 2)), 3)
    d = torch.as_tensor(np.random.default_rng(2).normal(size=(40, 2)), dtype=torch.float32)
    grads = []
    for joint in (True, False):
        net.zero_grad()
        z = net.encoder(torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask))
        d_hat = net.prediction(z, net.embeddings[torch.zeros(40, dtype=torch.long)])
        if joint:
            mean, log_variance, (a_mean, a_log_variance) = _recreations(net, z, d_hat, d, True)
        else:
            mean, log_variance = net.recreation(z, d_hat)
            a_mean, a_log_variance = net.recreation(z.detach(), d)
        (mean.sum() + 2 * log_variance.sum() + 3 * a_mean.sum() + 4 * a_log_variance.sum()).backward()
        grads.append({n: p.grad.clone() for n, p in net.named_parameters() if p.grad is not None})
        grads[-1]["values"] = torch.cat([mean, log_variance, a_mean, a_log_variance], 1).detach()
    assert grads[0].keys() == grads[1].keys() and len(grads[0]) > 10
    for name in grads[0]:
        assert torch.allclose(grads[0][name], grads[1][name], atol=1e-5), name
    assert _recreations(net, z, d_hat, d, False)[2] is None


@pytest.mark.parametrize("coupling", ["mlp", "affine", "affine_residual", "quadratic"])
@pytest.mark.parametrize("rank", [0, 3])
def test_prediction_at_fixed_encodings_equals_the_network(coupling, rank):
    """``f_theta.at(z)(w)`` (what the embedding solvers call) is ``f_theta(z, w)``, value and gradient in w."""
    shape = NetworkShape(
        k=2, half_width=3, embedding_dim=2, hidden_size=4, head_size=8, interaction_rank=rank, style_coupling=coupling
    )
    net = MeldNetwork(shape, n_participants=3, generator=torch.Generator().manual_seed(3))
    window, mask = sequence_windows(np.random.default_rng(4).normal(size=(50, 2)), 3)
    with torch.no_grad():
        z = net.encoder(torch.as_tensor(window, dtype=torch.float32), torch.as_tensor(mask))
    predict = net.prediction.at(z)
    for w in (torch.tensor([0.3, -1.2]), torch.randn(50, 2, generator=torch.Generator().manual_seed(5))):
        a, b = w.clone().requires_grad_(True), w.clone().requires_grad_(True)
        full, partial = net.prediction(z, a), predict(b)
        assert partial.shape == full.shape == (50, 2)
        assert torch.allclose(full, partial, atol=1e-6)
        (full**2).sum().backward()
        (partial**2).sum().backward()
        assert torch.allclose(a.grad, b.grad, rtol=1e-4, atol=1e-6)
        assert float(a.grad.abs().sum()) > 0


@pytest.mark.parametrize("half_width", [0, 3])
def test_no_steps_give_no_windows_of_the_right_shape(half_width):
    """An empty dataset (subset(tasks=[])) or label sequence failed inside numpy's sliding_window_view."""
    width = 2 * half_width + 1
    labels, mask = sequence_windows(np.zeros((0, 2)), half_width)
    assert labels.shape == (0, width, 2) and mask.shape == (0, width)
    rows, real = window_rows(np.array([], dtype=int), half_width)
    assert rows.shape == (0, width) and real.shape == (0, width)
    labels, mask = sequence_windows(np.ones((1, 2)), half_width)  # one step: its own window, the rest padding
    assert labels.shape == (1, width, 2) and mask[0].sum() == 1 and mask[0, half_width]
