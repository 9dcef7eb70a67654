"""Meta-training (Alg. 1 lines 1-3): the Adam loop over mini-batches of windows, with early stopping.

:func:`train_network` minimises Eq. 2 over the networks ``theta, phi, phi'`` and the
embedding table, scores the held-out calibration tasks after each epoch and keeps
the best state (:class:`EarlyStopping`). A loss that stops being finite ends
training with a :class:`~mindmeld_lfd.errors.TrainingError` that says what to change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mindmeld_lfd.errors import TrainingError
from mindmeld_lfd.meld.config import MindMeldConfig
from mindmeld_lfd.meld.network import MeldNetwork, meld_loss
from mindmeld_lfd.meld.windows import Windows

HELD_OUT_TASKS = "held-out tasks"
TRAINING_ROWS = "training rows"


@dataclass(frozen=True)
class TrainingHistory:
    epochs: int
    best_epoch: int
    seconds: float
    train_loss: tuple[float, ...]
    validation_correction: tuple[float, ...]
    """L2 (Eq. 4, normalized units) of the validation rows after each epoch."""
    validation: str = HELD_OUT_TASKS
    """What ``validation_correction`` was scored on: 'held-out tasks', or 'training rows' when no participant
    had two tasks to hold one out (then early stopping watches the training fit)."""


@dataclass(frozen=True)
class TrainingInputs:
    """The windows as tensors in network units: labels ``x``, mask ``m``, states ``s`` (or None), differences
    ``d = (o - a) / scale`` and each row's embedding index ``p``."""

    x: torch.Tensor
    m: torch.Tensor
    s: torch.Tensor | None
    d: torch.Tensor
    p: torch.Tensor
    semantic: torch.Tensor | None = None
    """Per embedding row: standardized DTW (over/under, delay) targets of the semantic loss, NaN = unknown."""


def validation_rows(windows: Windows, participants: list[str], fraction: float, rng) -> np.ndarray:
    """Hold out a share of each participant's tasks (whole tasks, so no window overlaps training)."""
    held = np.zeros(len(windows), dtype=bool)
    if fraction <= 0:
        return held
    for person in participants:
        rows = windows.participant == person
        tasks = np.unique(windows.task[rows])
        if len(tasks) < 2:
            continue
        n = min(len(tasks) - 1, max(1, int(round(fraction * len(tasks)))))
        chosen = rng.choice(tasks, size=n, replace=False)
        held |= rows & np.isin(windows.task, chosen)
    return held


def validation_score(network: MeldNetwork, inputs: TrainingInputs, rows: torch.Tensor) -> float:
    """Mean squared error of ``d_hat`` on ``rows`` (Eq. 4 with each row's own training embedding)."""
    x, m, s, d, p = inputs.x, inputs.m, inputs.s, inputs.d, inputs.p
    network.eval()
    with torch.no_grad():
        total = 0.0
        for i in range(0, len(rows), 16384):
            r = rows[i : i + 16384]
            z = network.encoder(x[r], m[r], None if s is None else s[r])
            d_hat = network.prediction(z, network.embeddings[p[r]])
            total += float(((d_hat - d[r]) ** 2).sum())
    return total / max(len(rows) * d.shape[1], 1)


class EpochParts:
    """The training windows of each epoch: ``n`` windows split at random into ``parts`` disjoint parts, one part
    per epoch, a fresh split every ``parts`` epochs, so every window is trained on exactly once in each run of
    ``parts`` epochs. ``parts = 1`` is a fresh permutation of all windows every epoch."""

    def __init__(self, n: int, parts: int, rng: np.random.Generator):
        self.n, self.parts, self.rng = n, parts, rng
        self.pending: list[np.ndarray] = []

    def next(self) -> np.ndarray:
        """Indices (into ``0..n-1``, in training order) of the next epoch's windows."""
        if not self.pending:
            self.pending = np.array_split(self.rng.permutation(self.n), self.parts)[::-1]
        return self.pending.pop()

    def size(self) -> int:
        """The most windows an epoch trains on."""
        return math.ceil(self.n / self.parts)


class EarlyStopping:
    """Keeps the state of the best validation score; says when the smoothed validation curve has stopped
    improving.

    The curve is smoothed by the median of the last ``window`` epochs, so one unusually good (or bad) epoch
    neither sets a mark the next ``patience`` epochs must beat nor resets the count: training stops once the
    smoothed score has not improved by ``tolerance`` (relative) for ``patience`` epochs, and not before
    ``min_epochs``. ``window = 1`` is the raw curve. The state kept is that of the best raw epoch.
    """

    def __init__(self, patience: int, min_epochs: int, tolerance: float = 1e-4, window: int = 3):
        self.patience, self.min_epochs, self.tolerance, self.window = patience, min_epochs, tolerance, window
        self.best, self.best_epoch, self.best_state = math.inf, 0, None
        self.scores: list[float] = []
        self.best_smoothed, self.best_smoothed_epoch = math.inf, 0

    def smoothed(self) -> float:
        """The median of the last ``window`` scores."""
        return float(np.median(self.scores[-self.window :]))

    def update(self, epoch: int, score: float, network: torch.nn.Module) -> bool:
        """Record an epoch's score; True when training should stop."""
        self.scores.append(score)
        if score < self.best:
            self.best, self.best_epoch = score, epoch
            self.best_state = {k: v.detach().clone() for k, v in network.state_dict().items()}
        smoothed = self.smoothed()
        if smoothed < self.best_smoothed * (1 - self.tolerance):
            self.best_smoothed, self.best_smoothed_epoch = smoothed, epoch
        return epoch + 1 >= self.min_epochs and epoch - self.best_smoothed_epoch >= self.patience


def semantic_loss(network: MeldNetwork, targets: torch.Tensor, people: torch.Tensor) -> torch.Tensor:
    """MSE of the semantic head's prediction of the (known) style targets of the batch's people (Reciprocal
    Sec. III-A), averaged over batch rows, so people weigh by their number of windows like Eq. 4."""
    wanted = targets[people]
    known = torch.isfinite(wanted)
    error = torch.where(known, network.semantic(network.embeddings[people]) - torch.nan_to_num(wanted), 0.0)
    return (error**2).sum() / known.sum().clamp(min=1)


def _recreations(network: MeldNetwork, z, d_hat, d, amortize: bool):
    """``q_phi(z, d_hat)`` (Eq. 3) and, with ``amortize``, ``q_phi(z.detach(), d)`` (the amortization term)
    from one pass of q_phi over both sets of rows."""
    if not amortize:
        return (*network.recreation(z, d_hat), None)
    mean, log_variance = network.recreation(torch.cat([z, z.detach()]), torch.cat([d_hat, d]))
    n = len(z)
    return mean[:n], log_variance[:n], (mean[n:], log_variance[n:])


def step_size_factor(step: int, total_steps: int, warmup_steps: int = 0, floor: float = 0.01) -> float:
    """The multiplier of both step sizes at optimizer step ``step`` (0-based) of a cosine schedule over
    ``total_steps``: a linear rise from ``1 / (warmup_steps + 1)`` to 1 over the first ``warmup_steps`` steps,
    then a half cosine from 1 down to ``floor`` at ``total_steps`` (``floor`` after it)."""
    if step < warmup_steps:
        return (step + 1) / (warmup_steps + 1)
    span = max(1, total_steps - warmup_steps)
    progress = min(step - warmup_steps, span) / span
    return floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * progress))


def _schedules(optimizer, cfg: MindMeldConfig, per_epoch: int):
    if cfg.lr_schedule in ("cosine", "warmup_cosine"):
        steps_per_epoch = math.ceil(per_epoch / cfg.batch_size)
        total_steps = max(1, cfg.max_epochs * steps_per_epoch)
        warmup = round(cfg.warmup_epochs * steps_per_epoch) if cfg.lr_schedule == "warmup_cosine" else 0
        anneal = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda step: step_size_factor(step, total_steps, min(warmup, total_steps - 1))
        )
        return anneal, None
    # patience counts passes over all training windows: epoch_parts epochs make one
    patience = max(2, cfg.patience // 3) * cfg.epoch_parts
    plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5, patience=patience)
    return None, plateau


ANNEALED = 0.75
"""Under a cosine schedule early stopping may end a run only after this share of ``max_epochs`` (the step size is
then below 16 % of its peak)."""


def earliest_stop(cfg: MindMeldConfig) -> int:
    """The fewest epochs a run lasts before early stopping may end it: ``min_epochs`` (in passes over all
    training windows), and with a cosine schedule at least :data:`ANNEALED` of ``max_epochs``: while the step
    size is high the held-out L2 jumps from epoch to epoch and the gains come as it falls, so a lucky early epoch
    must not end the run (docs/meld_defaults.md)."""
    earliest = cfg.min_epochs * cfg.epoch_parts
    if cfg.lr_schedule in ("cosine", "warmup_cosine"):
        earliest = max(earliest, math.ceil(ANNEALED * cfg.max_epochs))
    return earliest


def _not_finite(what: str, epoch: int, cfg: MindMeldConfig) -> TrainingError:
    return TrainingError(
        f"training stopped at epoch {epoch + 1}: the {what} is not a finite number; lower learning_rate "
        f"(now {cfg.learning_rate:g}) or embedding_learning_rate ({cfg.embedding_learning_rate:g}), or check "
        f"label_scale and the labels for extreme values"
    )


class Training:
    """One run of Adam on Eq. 2 (plus the options' terms) with early stopping, advanced epoch by epoch.

    Advancing it a few epochs and continuing later gives the same run as uninterrupted training, so pilot
    fits of candidate options can be compared and the chosen one continued (:mod:`~mindmeld_lfd.meld.selection`).
    With no ``held_out_rows`` the validation score is taken on the training rows.
    """

    def __init__(
        self,
        network: MeldNetwork,
        inputs: TrainingInputs,
        train_rows: np.ndarray,
        held_out_rows: np.ndarray,
        cfg: MindMeldConfig,
        rng: np.random.Generator,
        generator: torch.Generator,
    ):
        self.network, self.inputs, self.train_rows, self.cfg = network, inputs, train_rows, cfg
        self.rng, self.generator = rng, generator
        self.optimizer = torch.optim.Adam(
            [
                {"params": [q for n, q in network.named_parameters() if n != "embeddings"], "lr": cfg.learning_rate},
                {"params": [network.embeddings], "lr": cfg.embedding_learning_rate},
            ],
            fused=True,  # one kernel for all parameters: the unfused step cost ~5 % of an epoch
        )
        self.parts = EpochParts(len(train_rows), cfg.epoch_parts, rng)
        self.anneal, self.plateau = _schedules(self.optimizer, cfg, self.parts.size())
        self.scored = torch.as_tensor(held_out_rows if len(held_out_rows) else train_rows)
        parts = cfg.epoch_parts  # patience and min_epochs count passes over all training windows
        self.stopping = EarlyStopping(cfg.patience * parts, earliest_stop(cfg), window=cfg.stopping_window)
        self.train_losses: list[float] = []
        self.val_losses: list[float] = []
        self.done = False

    @property
    def best_score(self) -> float:
        """The best validation L2 so far (inf before the first epoch)."""
        return self.stopping.best

    def run(self, epochs: int | None = None, progress: bool | None = None) -> Training:
        """Train until early stopping or ``max_epochs`` (or until ``epochs`` epochs in all have run); a progress
        bar when ``progress`` (default ``cfg.progress``); without one, no tqdm object is made at all."""
        cfg = self.cfg
        last = cfg.max_epochs if epochs is None else min(epochs, cfg.max_epochs)
        first = len(self.train_losses)
        bar = None
        if cfg.progress if progress is None else progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=last - first, desc="MIND MELD fit", unit="epoch", leave=False)
        for epoch in range(first, last):
            score = self._epoch(epoch)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(train=f"{self.train_losses[-1]:.4g}", held_out_L2=f"{score:.4g}")
            if self.stopping.update(epoch, score, self.network):
                self.done = True
                break
        if bar is not None:
            bar.close()
        if len(self.train_losses) >= cfg.max_epochs:
            self.done = True
        return self

    def _epoch(self, epoch: int) -> float:
        cfg, network, generator = self.cfg, self.network, self.generator
        x, m, s, d, p = self.inputs.x, self.inputs.m, self.inputs.s, self.inputs.d, self.inputs.p
        network.train()
        order = torch.as_tensor(self.train_rows[self.parts.next()])
        total, batches = 0.0, 0
        for i in range(0, len(order), cfg.batch_size):
            rows = order[i : i + cfg.batch_size]
            w = network.embeddings[p[rows]]
            z = network.encoder(x[rows], m[rows], None if s is None else s[rows])
            seen = (
                w if cfg.embedding_noise == 0 else w + cfg.embedding_noise * torch.randn(w.shape, generator=generator)
            )
            d_hat, residual = network.prediction.parts(z, seen)
            mean, log_variance, amortized = _recreations(network, z, d_hat, d[rows], cfg.amortization_weight > 0)
            loss = meld_loss(
                d_hat,
                d[rows],
                w,
                mean,
                log_variance,
                cfg.correction_weight,
                generator,
                cfg.prior_weight,
                amortized,
                cfg.amortization_weight,
            )
            objective = loss.total
            if residual is not None and cfg.residual_penalty > 0:
                objective = objective + cfg.correction_weight * cfg.residual_penalty * (residual**2).mean()
            if cfg.semantic_weight > 0 and self.inputs.semantic is not None:
                objective = objective + cfg.semantic_weight * semantic_loss(network, self.inputs.semantic, p[rows])
            if not torch.isfinite(objective):  # before the step, so the weights stay finite
                raise _not_finite("training loss (Eq. 2)", epoch, cfg)
            self.optimizer.zero_grad(set_to_none=True)
            objective.backward()
            self.optimizer.step()
            if self.anneal is not None:
                self.anneal.step()
            total += float(loss.total.detach())
            batches += 1
        self.train_losses.append(total / max(batches, 1))
        score = validation_score(network, self.inputs, self.scored)
        if not math.isfinite(score):
            raise _not_finite("validation L2", epoch, cfg)
        self.val_losses.append(score)
        if self.plateau is not None:
            self.plateau.step(score)
        return score

    def state(self) -> dict:
        """Everything the run has changed since it was constructed (weights, Adam's moments, the schedules, the
        random streams, the epoch split, early stopping, the losses): what :meth:`load_state` needs to make a
        fresh run of the same construction continue exactly where this one stands."""
        return {
            "network": self.network.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "anneal": None if self.anneal is None else self.anneal.state_dict(),
            "plateau": None if self.plateau is None else self.plateau.state_dict(),
            "rng": self.rng,
            "generator": self.generator.get_state(),
            "pending": self.parts.pending,
            "stopping": vars(self.stopping),
            "train_losses": self.train_losses,
            "val_losses": self.val_losses,
            "done": self.done,
        }

    def load_state(self, state: dict) -> Training:
        """Continue from :meth:`state` of a run built the same way (in this process or another)."""
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
        if self.anneal is not None:
            self.anneal.load_state_dict(state["anneal"])
        if self.plateau is not None:
            self.plateau.load_state_dict(state["plateau"])
        self.rng = self.parts.rng = state["rng"]
        self.generator.set_state(state["generator"])
        self.parts.pending = list(state["pending"])
        vars(self.stopping).update(state["stopping"])
        self.train_losses, self.val_losses = list(state["train_losses"]), list(state["val_losses"])
        self.done = bool(state["done"])
        return self

    def finish(self) -> tuple[list[float], list[float], int]:
        """Put the network in its best state; the losses of each epoch and the best epoch (0-based)."""
        self.network.load_state_dict(self.stopping.best_state)
        return self.train_losses, self.val_losses, self.stopping.best_epoch


def train_network(
    network: MeldNetwork,
    inputs: TrainingInputs,
    train_rows: np.ndarray,
    held_out_rows: np.ndarray,
    cfg: MindMeldConfig,
    rng: np.random.Generator,
    generator: torch.Generator,
) -> tuple[list[float], list[float], int]:
    """Adam on Eq. 2 (plus the options' terms) until early stopping; the network ends in its best state.

    Returns the mean training loss and the validation score of each epoch, and the best epoch (0-based).
    With no ``held_out_rows`` the validation score is taken on the training rows.
    """
    return Training(network, inputs, train_rows, held_out_rows, cfg, rng, generator).run().finish()
