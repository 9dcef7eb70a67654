"""The perfect demonstrator's embedding ``w*`` (Reciprocal MIND MELD, Sec. III-A, Eq. 1).

MIND MELD's ``f_theta`` predicts the correction ``d_hat = o - a`` a person needs. The
perfect demonstrator is the embedding for which it predicts no correction at all:

    w* = argmin_w  sum_{t,p} | f_theta(E_phi'(a^(p)_{t-Δ..t+Δ}), w) |          (Eq. 1)

over every window of every calibration participant, with the networks frozen.
The objective is not smooth (an absolute value), so it is minimised with Adam from
several seeded starts (the mean training embedding, then draws around it with the
spread of the training embeddings), the step size annealed to 1 % over ``steps``;
the best start wins. On a large dataset a seeded sample of ``max_windows`` windows
stands for the sum (the mean of ``|d_hat|`` is what is minimised; a 5,000-window
sample estimates it to about 1 %).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.teachers.population import check_seed


def predicted_correction(prediction, z: torch.Tensor, w: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """Mean ``|f_theta(z, w)|`` over windows and label dimensions, in label units (``scale`` per dimension):
    Eq. 1 divided by its number of terms."""
    return (prediction(z, w).abs() * scale).mean()


class PerfectDemonstrator:
    """``w*`` of a fitted :class:`~mindmeld_lfd.meld.MindMeld` model (Eq. 1), scikit-learn style.

    ``PerfectDemonstrator(starts, steps, seed).fit(model, dataset)`` learns
    ``perfect_embedding_`` (``w*``, ``(d,)``), ``predicted_correction_`` (mean ``|d_hat|`` at ``w*``, in
    label units) and ``start_losses_`` (the objective reached from each start, label units).
    """

    def __init__(
        self, starts: int = 4, steps: int = 200, learning_rate: float = 0.05, max_windows: int = 5_000, seed: int = 0
    ):
        if starts < 1 or steps < 1 or not learning_rate > 0 or max_windows < 1:
            raise ConfigError(
                f"PerfectDemonstrator needs starts >= 1, steps >= 1, learning_rate > 0 and max_windows >= 1, got "
                f"{starts!r}, {steps!r}, {learning_rate!r}, {max_windows!r}"
            )
        # torch would take a larger seed, but the project's seeds are 0..2**32-1 everywhere (check_seed)
        self.starts, self.steps, self.learning_rate = starts, steps, learning_rate
        self.seed = check_seed(seed, "PerfectDemonstrator seed")
        self.max_windows = max_windows

    def fit(self, model, dataset) -> PerfectDemonstrator:
        """Minimise Eq. 1 over ``w`` on the windows of ``dataset`` (labels only; no truth needed)."""
        if not hasattr(model, "network_"):
            raise ModelError("PerfectDemonstrator.fit needs a fitted MindMeld model; call fit or MindMeld.load")
        z = encode_dataset(model, dataset)
        if len(z) == 0:
            raise ModelError(f"{dataset.source}: no windows to minimise Eq. 1 over")
        prediction = model.network_.prediction
        table = model.network_.embeddings.detach()
        generator = torch.Generator().manual_seed(int(self.seed))
        if len(z) > self.max_windows:
            z = z[torch.randperm(len(z), generator=generator)[: self.max_windows]]
        spread = table.std(0) if len(table) > 1 else torch.ones(table.shape[1])
        starts = [table.mean(0)] + [
            table.mean(0) + spread * torch.randn(table.shape[1], generator=generator) for _ in range(self.starts - 1)
        ]
        scale = torch.as_tensor(np.asarray(model.label_scale_, np.float32))
        best_w, losses = None, []
        for start in starts:
            w = start.clone().requires_grad_(True)
            optimizer = torch.optim.Adam([w], lr=self.learning_rate)
            anneal = torch.optim.lr_scheduler.LambdaLR(
                optimizer, lambda step: 0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * step / self.steps))
            )
            for _ in range(self.steps):
                optimizer.zero_grad()
                loss = predicted_correction(prediction, z, w, scale)
                loss.backward()
                optimizer.step()
                anneal.step()
            with torch.no_grad():
                final = float(predicted_correction(prediction, z, w, scale))
            losses.append(final)
            if final <= min(losses):
                best_w = w.detach().clone()
        self.perfect_embedding_ = best_w.numpy().astype(float)
        self.predicted_correction_ = min(losses)
        self.start_losses_ = tuple(losses)
        return self

    def correction_at(self, model, dataset, w) -> float:
        """Mean ``|d_hat|`` (label units) that ``f_theta`` predicts on ``dataset``'s windows with embedding ``w``."""
        z = encode_dataset(model, dataset)
        with torch.no_grad():
            loss = predicted_correction(
                model.network_.prediction,
                z,
                torch.as_tensor(np.asarray(w, np.float32)),
                torch.as_tensor(np.asarray(model.label_scale_, np.float32)),
            )
        return float(loss)


def encode_dataset(model, dataset) -> torch.Tensor:
    """``z = E_phi'(a_{t-Δ..t+Δ})`` for every window of ``dataset`` (networks frozen)."""
    return model._encode(model._windows(dataset))
