"""MindMeld: meta-train on calibration participants, embed new ones, correct their labels.

Algorithm 1 of MIND MELD, scikit-learn style:

* :meth:`MindMeld.fit` (lines 1-3): gradient descent with Adam on the networks
  ``theta, phi, phi'`` and every training person's embedding ``w`` with Eq. 2,
  mini-batches over all windows of all participants, early stopping on held-out
  calibration tasks of the same participants (:mod:`~mindmeld_lfd.meld.training`);
* :meth:`MindMeld.embed` (lines 5-7): networks frozen, ``w`` initialised at the
  mean of the training embeddings, gradient descent on ``w`` alone with Eq. 4
  over the new person's calibration tasks; the uncertainty is a Laplace
  approximation (:mod:`~mindmeld_lfd.meld.inference`);
* :meth:`MindMeld.embed_amortized`: ``w`` from ``q_phi`` alone, its posteriors over
  the person's windows combined, no gradient steps;
* :meth:`MindMeld.correct`: ``a + d_hat`` clipped to the action range.

This module holds the estimator and its fitted state; the config, the training loop,
the embedding solvers, the virtual people, the training-data fingerprints and the
files live in their own modules of :mod:`mindmeld_lfd.meld`.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
import torch

from mindmeld_lfd.errors import ConfigError, DatasetError, ModelError
from mindmeld_lfd.meld.config import MindMeldConfig
from mindmeld_lfd.meld.identity import dataset_fingerprints
from mindmeld_lfd.meld.inference import (
    Embedding,
    amortized_embedding,
    best_fitting_row,
    gradient_embedding,
    laplace_covariance,
    refine_embeddings,
)
from mindmeld_lfd.meld.network import MeldNetwork
from mindmeld_lfd.meld.selection import AUTO, select_coupling
from mindmeld_lfd.meld.training import (
    HELD_OUT_TASKS,
    TRAINING_ROWS,
    Training,
    TrainingHistory,
    TrainingInputs,
    validation_rows,
)
from mindmeld_lfd.meld.window_width import AUTO as WINDOW_AUTO
from mindmeld_lfd.meld.window_width import choose_half_width
from mindmeld_lfd.meld.windows import Windows, make_windows, sequence_windows
from mindmeld_lfd.provenance import software_versions
from mindmeld_lfd.seeding import seeded_build
from mindmeld_lfd.tasks.dataset import CalibrationDataset, column_span

__all__ = ["Embedding", "MindMeld", "MindMeldConfig", "TrainingHistory"]


def _tensor(x, dtype=torch.float32) -> torch.Tensor:
    return torch.as_tensor(np.ascontiguousarray(x), dtype=dtype)


def _float_array(value) -> np.ndarray | None:
    """``value`` as a float array; None where it holds no numbers (None, text, a dict, ragged or non-numeric)."""
    if value is None or isinstance(value, str | bytes | dict):
        return None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def _describe(value, limit: int = 60) -> str:
    """``value`` for an error message: its type and a shortened repr."""
    if value is None:
        return "None"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= limit else text[: limit - 3] + '...'}"


class MindMeld:
    """MIND MELD (Alg. 1): ``MindMeld(config).fit(dataset)``, ``.embed(person)``, ``.correct(labels, w)``.

    ``identity_``: the identity of the files the model was last saved to or loaded from
    (:func:`~mindmeld_lfd.meld.model_files.model_identity`, what a coach fitted on it records); None from
    :meth:`fit` until it is saved.
    """

    def __init__(self, config: MindMeldConfig | None = None):
        self.config = config or MindMeldConfig()

    # ------------------------------------------------------------ fitted state helpers
    def _check_fitted(self):
        if not hasattr(self, "network_"):
            raise ModelError("this MindMeld model is not fitted yet; call fit(dataset) or MindMeld.load(dir)")

    def _check_dataset(self, dataset: CalibrationDataset, need_truth: bool, what: str):
        if not isinstance(dataset, CalibrationDataset):
            raise DatasetError(
                f"{what}: expected a CalibrationDataset (tasks.dataset.read_dataset), got {type(dataset).__name__}"
            )
        if hasattr(self, "k_") and dataset.k != self.k_:
            raise ModelError(
                f"{dataset.source}: the data has k = {dataset.k} label columns but the model was "
                f"trained on k = {self.k_}; give data with {column_span('label', self.k_)}"
            )
        if need_truth:
            missing = [p for p in dataset.participants if not dataset.participant_has_truth(p)]
            if missing:
                raise DatasetError(
                    f"{dataset.source}: {what} needs optimal labels ({column_span('truth', dataset.k)}) at every "
                    f"step, but participant {missing[0]!r} has none"
                    f"{f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''}"
                )
        if hasattr(self, "state_columns_"):
            absent = [c for c in self.state_columns_ if c not in dataset.state_columns]
            if absent:
                raise ModelError(
                    f"{dataset.source}: the model uses state feature {absent[0]!r} "
                    f"(use_states=True) but the data has no such column"
                )

    def _windows(self, dataset: CalibrationDataset) -> Windows:
        return make_windows(dataset, self.half_width_, self.state_columns_)

    def _inputs(self, windows: Windows):
        x = _tensor(windows.labels / self.label_scale_)
        m = torch.as_tensor(windows.mask)
        s = _tensor(windows.states / self.state_scale_) if self.state_columns_ else None
        return x, m, s

    def _encode(self, windows: Windows, chunk: int = 65536) -> torch.Tensor:
        x, m, s = self._inputs(windows)
        with torch.no_grad():
            parts = [
                self.network_.encoder(x[i : i + chunk], m[i : i + chunk], None if s is None else s[i : i + chunk])
                for i in range(0, len(x), chunk)
            ]
        return torch.cat(parts) if parts else torch.zeros(0, self.network_.encoder.size)

    # ------------------------------------------------------------ Alg. 1 lines 1-3
    def fit(self, dataset: CalibrationDataset) -> MindMeld:
        """Meta-train the networks and one embedding per participant of ``dataset`` (Alg. 1 lines 1-3)."""
        cfg = self.config
        for attr in (
            "k_",
            "state_columns_",
            "network_",
            "selection_",
            "coupling_",
            "schedule_",
            "half_width_",
            "window_",
        ):
            if hasattr(self, attr):
                delattr(self, attr)
        # the files of a loaded or saved model (model_files.model_identity) are not this fit's: None until saved
        self.identity_ = None
        self._check_dataset(dataset, need_truth=True, what="training")
        if len(dataset.table) == 0:
            raise DatasetError(f"{dataset.source}: no rows to train on")
        torch.set_num_threads(cfg.num_threads)
        started = time.perf_counter()
        rng = np.random.default_rng(cfg.seed)

        self.k_ = dataset.k
        self.state_columns_ = list(dataset.state_columns) if cfg.use_states else []
        if cfg.use_states and not self.state_columns_:
            raise DatasetError(f"{dataset.source}: use_states=True but the data has no state_* columns")
        values = np.concatenate(
            [dataset.table[dataset.label_columns].to_numpy(float), dataset.table[dataset.truth_columns].to_numpy(float)]
        )
        self.label_scale_ = self._per_dim(cfg.label_scale, np.maximum(values.std(0), 1e-8), "label_scale")
        self.action_low_ = self._per_dim(cfg.action_low, values.min(0), "action_low")
        self.action_high_ = self._per_dim(cfg.action_high, values.max(0), "action_high")
        if np.any(self.action_low_ > self.action_high_):
            raise ConfigError(f"action_low {self.action_low_} is above action_high {self.action_high_}")
        states = dataset.table[self.state_columns_].to_numpy(float) if self.state_columns_ else np.zeros((1, 0))
        self.state_scale_ = np.maximum(states.std(0), 1e-8) if self.state_columns_ else np.ones(0)

        real = list(dataset.participants)
        training = dataset
        if cfg.virtual_people:
            from mindmeld_lfd.meld.virtual import with_virtual_people

            training = with_virtual_people(dataset, cfg, self.action_low_, self.action_high_)
        names = list(training.participants)  # real and virtual, sorted: the rows of the embedding table
        self.window_ = choose_half_width(training) if cfg.half_width == WINDOW_AUTO else None  # virtual people too
        self.half_width_ = cfg.half_width if self.window_ is None else self.window_.half_width
        windows = self._windows(training)
        person = np.searchsorted(np.array(names), windows.participant)
        validation = validation_rows(windows, names, cfg.validation_fraction, rng)
        train_rows = np.flatnonzero(~validation)
        x, m, s = self._inputs(windows)
        semantic = None
        if cfg.semantic_weight > 0:
            from mindmeld_lfd.meld.semantics import semantic_targets

            semantic = _tensor(semantic_targets(training, names))
        inputs = TrainingInputs(
            x,
            m,
            s,
            _tensor(windows.difference / self.label_scale_),
            torch.as_tensor(person, dtype=torch.long),
            semantic,
        )
        held_out = np.flatnonzero(validation)
        state_dim = len(self.state_columns_)
        batch, epochs = cfg.schedule(len(train_rows))
        self.schedule_ = {"batch_size": batch, "max_epochs": epochs, "training_windows": int(len(train_rows))}
        scheduled = cfg.replace(batch_size=batch, max_epochs=epochs)

        def start(coupling: str) -> Training:
            """A fresh run with ``coupling``, seeded as a fit with that explicit option would be."""
            run_generator = torch.Generator().manual_seed(cfg.seed)
            option = scheduled.replace(style_coupling=coupling)
            shape = option.network_shape(self.k_, state_dim, half_width=self.half_width_)
            with seeded_build(cfg.seed):
                network = MeldNetwork(shape, len(names), generator=run_generator)
            return Training(network, inputs, train_rows, held_out, option, copy.deepcopy(rng), run_generator)

        self.selection_ = None
        if cfg.style_coupling == AUTO:
            scored_on = HELD_OUT_TASKS if len(held_out) else TRAINING_ROWS
            self.selection_, run = select_coupling(start, scored_on, parallel=cfg.parallel_pilot)
        else:
            run = start(cfg.style_coupling)
        self.coupling_ = run.cfg.style_coupling
        train_losses, val_losses, best_epoch = run.run().finish()
        network = run.network
        network.eval()
        for q in network.parameters():
            q.requires_grad_(False)
        self.network_ = network
        if cfg.refine_embeddings:
            fitted = windows.select(train_rows)
            refined = refine_embeddings(
                network.prediction,
                network.embeddings,
                self._encode(fitted),
                _tensor(fitted.difference / self.label_scale_),
                inputs.p[torch.as_tensor(train_rows)],
                cfg.embed_steps,
            )
            with torch.no_grad():
                network.embeddings.copy_(refined)
        table = network.embeddings.detach()
        # the virtual people's embeddings, to inspect the augmentation; the model keeps (and saves) real ones only
        self.virtual_embeddings_ = {q: table[i].numpy().astype(float) for i, q in enumerate(names) if q not in real}
        if names != real:
            keep = torch.as_tensor([names.index(q) for q in real])
            network.embeddings = torch.nn.Parameter(table[keep], requires_grad=False)
        self.participants_ = real
        self.fingerprints_ = dataset_fingerprints(dataset)
        self.software_ = software_versions()
        self.history_ = TrainingHistory(
            epochs=len(train_losses),
            best_epoch=best_epoch + 1,
            seconds=time.perf_counter() - started,
            train_loss=tuple(train_losses),
            validation_correction=tuple(val_losses),
            validation=HELD_OUT_TASKS if validation.any() else TRAINING_ROWS,
        )
        return self

    def _per_dim(self, given, default, name) -> np.ndarray:
        if given is None:
            return np.asarray(default, dtype=float)
        value = np.asarray(given, dtype=float)
        if value.size == 1:
            value = np.full(self.k_, float(value[0]))
        if value.shape != (self.k_,):
            raise ConfigError(f"MindMeldConfig.{name} has {value.size} values but the data has k = {self.k_}")
        return value

    # ------------------------------------------------------------ learned attributes
    @property
    def embeddings_(self) -> dict[str, np.ndarray]:
        """Training participant -> learned embedding ``w`` (``(d,)``)."""
        self._check_fitted()
        table = self.network_.embeddings.detach().numpy().astype(float)
        return {p: table[i].copy() for i, p in enumerate(self.participants_)}

    @property
    def mean_embedding_(self) -> np.ndarray:
        """Mean of the training embeddings, the initialisation of Alg. 1 line 5."""
        self._check_fitted()
        return self.network_.embeddings.detach().numpy().astype(float).mean(0)

    # ------------------------------------------------------------ Alg. 1 lines 5-7
    def _person(self, person: CalibrationDataset, what: str) -> tuple[str, Windows]:
        self._check_fitted()
        self._check_dataset(person, need_truth=True, what=what)
        if len(person.participants) != 1:
            raise DatasetError(
                f"{person.source}: {what} takes one participant's calibration data, got "
                f"{len(person.participants)} ({', '.join(person.participants[:5])}); use "
                f"dataset.subset(participants=[name])"
            )
        return person.participants[0], self._windows(person)

    def embed(self, person: CalibrationDataset) -> Embedding:
        """Test-time inference of a new person's ``w`` (Alg. 1 lines 5-7).

        Networks frozen; ``w`` starts at the mean of the training embeddings (and, with
        ``embed_multistart``, also at the best-fitting training embedding) and L-BFGS
        minimises Eq. 4 (MSE of ``d_hat`` against ``d = o - a``) over all windows of the
        person's calibration tasks. ``uncertainty`` is the Laplace approximation.
        """
        torch.set_num_threads(self.config.num_threads)
        name, windows = self._person(person, "embed")
        z = self._encode(windows)
        d = _tensor(windows.difference / self.label_scale_)
        prediction = self.network_.prediction
        starts = [torch.as_tensor(self.mean_embedding_, dtype=torch.float32)]
        if self.config.embed_multistart:
            starts.append(best_fitting_row(prediction, z, d, self.network_.embeddings.detach()))
        best_w, best_loss = gradient_embedding(prediction, z, d, starts, self.config.embed_steps)
        covariance = laplace_covariance(prediction, z, d, best_w, best_loss)
        return Embedding(
            name,
            best_w.numpy().astype(float),
            np.sqrt(np.diag(covariance)),
            best_loss,
            len(windows),
            "gradient",
            covariance,
        )

    def embed_amortized(self, person: CalibrationDataset) -> Embedding:
        """``w`` from q_phi alone: its posteriors ``q_phi(w | z_t, d_t)`` over the person's windows
        (with the true ``d_t = o_t - a_t`` of the calibration tasks) combined by precision weighting.

        No gradient steps. ``uncertainty`` is the spread (std) of the per-window posterior means.
        """
        torch.set_num_threads(self.config.num_threads)
        name, windows = self._person(person, "embed_amortized")
        z = self._encode(windows)
        d = _tensor(windows.difference / self.label_scale_)
        w, spread, loss = amortized_embedding(self.network_, z, d)
        return Embedding(name, w, spread, loss, len(windows), "amortized")

    def training_embedding(self, participant: str) -> Embedding:
        """The embedding learned for a training participant in :meth:`fit`."""
        self._check_fitted()
        if participant not in self.participants_:
            raise ModelError(
                f"participant {participant!r} was not in the training data; known: "
                f"{', '.join(self.participants_[:10])}{' ...' if len(self.participants_) > 10 else ''}"
            )
        w = self.embeddings_[participant]
        return Embedding(participant, w, np.zeros_like(w), float("nan"), 0, "training")

    # ------------------------------------------------------------ correction
    def predict_difference(self, labels: np.ndarray, w, states: np.ndarray | None = None) -> np.ndarray:
        """``d_hat_t = f_theta(E_phi'(a_{t-Δ..t+Δ}), w)`` for one task's labels ``(T, k)``, in label units."""
        self._check_fitted()
        labels = self._labels_array(labels)
        w = self._w(w)
        window, mask = sequence_windows(labels, self.half_width_)  # no steps: no windows, a (0, k) result
        return self._difference(window, mask, w, states)

    def correct(self, labels: np.ndarray, w, states: np.ndarray | None = None) -> np.ndarray:
        """Corrected labels ``a_t + d_hat_t`` of one task ``(T, k)``, clipped to the action range."""
        self._check_fitted()
        labels = self._labels_array(labels)
        corrected = labels + self.predict_difference(labels, w, states)
        return np.clip(corrected, self.action_low_, self.action_high_)

    def correct_windows(self, windows: Windows, w_per_row: np.ndarray) -> np.ndarray:
        """Corrected labels for precomputed windows, one embedding per row ``(N, d)`` (vectorized)."""
        self._check_fitted()
        if not isinstance(windows, Windows):
            raise ModelError(
                f"windows must be a Windows (meld.windows.make_windows(dataset, model.half_width_)), "
                f"got {type(windows).__name__}"
            )
        given, w_per_row = w_per_row, _float_array(w_per_row)
        if w_per_row is None:
            raise ModelError(
                f"embeddings per row must be a float array of shape ({len(windows)}, {self.config.embedding_dim}), "
                f"got {_describe(given)}"
            )
        if w_per_row.shape != (len(windows), self.config.embedding_dim) or not np.all(np.isfinite(w_per_row)):
            raise ModelError(
                f"embeddings per row have shape {w_per_row.shape} (finite: {bool(np.all(np.isfinite(w_per_row)))});"
                f" expected finite values of shape ({len(windows)}, {self.config.embedding_dim})"
            )
        d_hat = self._difference(
            windows.labels, windows.mask, _tensor(w_per_row), windows.states if self.state_columns_ else None
        )
        return np.clip(windows.centre + d_hat, self.action_low_, self.action_high_)

    def _difference(self, window, mask, w: torch.Tensor, states, chunk: int = 65536) -> np.ndarray:
        torch.set_num_threads(self.config.num_threads)
        x = _tensor(window / self.label_scale_)
        m = torch.as_tensor(mask)
        if self.state_columns_:
            if states is None:
                raise ModelError(
                    f"the model uses state features {self.state_columns_}; pass states (T, {len(self.state_columns_)})"
                )
            given, states = states, _float_array(states)
            if states is None or states.shape != (len(window), len(self.state_columns_)):
                raise ModelError(
                    f"states must be a float array of shape ({len(window)}, {len(self.state_columns_)}), one row "
                    f"per label, columns {', '.join(self.state_columns_)}; got "
                    f"{_describe(given) if states is None else f'shape {states.shape}'}"
                )
            s = _tensor(states / self.state_scale_)
        else:
            s = None
        out = []
        with torch.no_grad():
            for i in range(0, len(x), chunk):
                z = self.network_.encoder(x[i : i + chunk], m[i : i + chunk], None if s is None else s[i : i + chunk])
                wi = w if w.dim() == 1 else w[i : i + chunk]
                out.append(self.network_.prediction(z, wi))
        d_hat = torch.cat(out).double().numpy() if out else np.zeros((0, self.k_))
        return d_hat * self.label_scale_

    def _labels_array(self, labels) -> np.ndarray:
        given, labels = labels, _float_array(labels)
        if labels is None:
            raise ModelError(f"labels must be a float array of shape (T, {self.k_}), got {_describe(given)}")
        if labels.ndim == 1 and self.k_ == 1:
            labels = labels[:, None]
        if labels.ndim != 2 or labels.shape[1] != self.k_:
            raise ModelError(f"labels have shape {labels.shape}; the model expects (T, {self.k_})")
        if not np.all(np.isfinite(labels)):
            raise ModelError("labels contain NaN or infinite values")
        return labels

    def _w(self, w) -> torch.Tensor:
        if isinstance(w, Embedding):
            w = w.w
        right = f"an Embedding (embed, embed_amortized, training_embedding) or {self.config.embedding_dim} floats"
        if isinstance(w, dict):
            hint = ""
            if w and all(isinstance(key, str) for key in w):
                hint = f" (embeddings_ maps participant -> w; pass one of them, e.g. embeddings_[{next(iter(w))!r}])"
            raise ModelError(f"the embedding w must be {right}, got a dict of {len(w)} entries{hint}")
        given, w = w, _float_array(w)
        if w is None:
            raise ModelError(f"the embedding w must be {right}, got {_describe(given)}")
        w = w.reshape(-1)
        if w.shape != (self.config.embedding_dim,):
            raise ModelError(f"embedding has {w.size} values; the model's embeddings have {self.config.embedding_dim}")
        if not np.all(np.isfinite(w)):
            raise ModelError(f"embedding {w.tolist()} is not finite; give finite numbers")
        return _tensor(w)

    # ------------------------------------------------------------ persistence
    def save(self, directory) -> Path:
        """Write ``config.json`` (config and fitted metadata) and ``weights.pt`` (state dict) into ``directory``."""
        from mindmeld_lfd.meld.persistence import save_model

        self._check_fitted()
        return save_model(self, directory)

    @classmethod
    def load(cls, directory) -> MindMeld:
        """Load a model written by :meth:`save` (weights read with ``weights_only=True``)."""
        from mindmeld_lfd.meld.persistence import load_model

        return load_model(cls, directory)
