"""Embedding inference with frozen networks: test-time ``w`` (Alg. 1 lines 5-7), its Laplace uncertainty,
the amortized ``w`` of q_phi, and the refinement of the training embeddings after meta-training.

Pure functions over tensors: ``z`` are encodings ``E_phi'(a_{t-Δ..t+Δ})`` ``(N, h)``, ``d`` the true
differences ``(o - a) / scale`` ``(N, k)``, ``prediction`` the network ``f_theta(z, w)`` (its
:meth:`~mindmeld_lfd.meld.network.PredictionNetwork.at` evaluates it for fixed ``z``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class Embedding:
    """A person's embedding ``w`` (``(d,)``) with its uncertainty (standard deviation per dimension)."""

    participant: str
    w: np.ndarray
    uncertainty: np.ndarray
    loss: float
    """Mean L2 (Eq. 4, normalized units) of the person's calibration windows at ``w``."""
    n_windows: int
    method: str
    """'gradient' (Alg. 1 lines 5-7), 'amortized' (q_phi alone) or 'training' (learned in fit)."""
    covariance: np.ndarray | None = None


def lbfgs(parameters: list[torch.Tensor], steps: int) -> torch.optim.LBFGS:
    """The L-BFGS of every embedding solve (strong Wolfe line search, tight tolerances)."""
    return torch.optim.LBFGS(
        parameters, lr=1.0, max_iter=steps, line_search_fn="strong_wolfe", tolerance_grad=1e-9, tolerance_change=1e-12
    )


def gradient_embedding(prediction, z: torch.Tensor, d: torch.Tensor, starts: list[torch.Tensor], steps: int):
    """Minimise Eq. 4, ``mean (f_theta(z, w) - d)^2``, over ``w`` from each start; the best ``(w, loss)``."""

    predict = prediction.at(z)

    def objective(w):
        return ((predict(w) - d) ** 2).mean()

    best_w, best_loss = None, math.inf
    for start in starts:
        w = start.clone().requires_grad_(True)
        optimizer = lbfgs([w], steps)

        def closure(optimizer=optimizer, w=w):
            optimizer.zero_grad()
            loss = objective(w)
            loss.backward()
            return loss

        optimizer.step(closure)
        with torch.no_grad():
            loss = float(objective(w))
        if loss < best_loss:
            best_w, best_loss = w.detach().clone(), loss
    return best_w, best_loss


def best_fitting_row(prediction, z: torch.Tensor, d: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """The row of an embedding table with the lowest Eq. 4 loss on ``(z, d)`` (a multistart point)."""
    with torch.no_grad():
        predict = prediction.at(z)
        losses = torch.stack([((predict(w) - d) ** 2).mean() for w in table])
    return table[int(torch.argmin(losses))].clone()


def laplace_covariance(prediction, z: torch.Tensor, d: torch.Tensor, w: torch.Tensor, loss: float) -> np.ndarray:
    """Laplace approximation of the posterior of ``w``: the inverse curvature of the Gaussian negative
    log-likelihood of the residuals (noise variance = ``loss``) plus the N(0, 1) prior, at ``w``; eigenvalues
    floored at 1 so it is never less certain than the prior."""
    noise_variance = max(loss, 1e-8)
    predict = prediction.at(z)

    def negative_log_posterior(v):
        return ((predict(v) - d) ** 2).sum() / (2 * noise_variance) + 0.5 * (v**2).sum()

    hessian = torch.autograd.functional.hessian(negative_log_posterior, w.double().float()).double().numpy()
    hessian = 0.5 * (hessian + hessian.T)
    eigenvalues, vectors = np.linalg.eigh(hessian)
    eigenvalues = np.maximum(eigenvalues, 1.0)
    return (vectors / eigenvalues) @ vectors.T


def amortized_embedding(network, z: torch.Tensor, d: torch.Tensor):
    """``w`` from q_phi alone: the per-window posteriors ``q_phi(w | z_t, d_t)`` combined by precision weighting.

    Returns ``(w, spread, loss)``: the spread is the std of the per-window posterior means.
    """
    with torch.no_grad():
        mean, log_variance = network.recreation(z, d)
        precision = torch.exp(-log_variance.double())
        w = (precision * mean.double()).sum(0) / precision.sum(0)
        spread = mean.double().std(0) if len(mean) > 1 else torch.zeros_like(w)
        loss = float(((network.prediction(z, w.float()) - d) ** 2).mean())
    return w.numpy(), spread.numpy(), loss


def refine_embeddings(prediction, table: torch.Tensor, z: torch.Tensor, d: torch.Tensor, person: torch.Tensor, steps):
    """Every training embedding polished at once with frozen networks: L-BFGS on the sum over people of their
    mean Eq. 4 loss. The per-person means are separable, so one joint solve equals one solve per person.

    Returns the refined table (``table`` itself is not changed).
    """
    counts = torch.bincount(person, minlength=len(table)).clamp_min(1).float()
    refined = table.detach().clone().requires_grad_(True)
    optimizer = lbfgs([refined], steps)
    predict = prediction.at(z)

    def closure():
        optimizer.zero_grad()
        per_row = ((predict(refined[person]) - d) ** 2).mean(1)
        loss = (torch.zeros(len(counts)).index_add(0, person, per_row) / counts).sum()
        loss.backward()
        return loss

    optimizer.step(closure)
    return refined.detach()
