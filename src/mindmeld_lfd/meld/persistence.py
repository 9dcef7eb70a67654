"""A fitted MindMeld as plain files: ``config.json`` (config and fitted metadata) and ``weights.pt``.

The weights are a ``state_dict`` read back with ``torch.load(weights_only=True)``; every way a model folder
can be wrong (a missing file or key, a corrupt or mismatched ``weights.pt``) is a
:class:`~mindmeld_lfd.errors.ModelError` naming the file.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from mindmeld_lfd.errors import MindMeldError, ModelError
from mindmeld_lfd.meld.config import MindMeldConfig
from mindmeld_lfd.meld.model_files import CONFIG_FILE, WEIGHTS_FILE, check_model_directory, model_identity
from mindmeld_lfd.meld.network import MeldNetwork
from mindmeld_lfd.meld.selection import CouplingSelection
from mindmeld_lfd.meld.training import TrainingHistory
from mindmeld_lfd.meld.window_width import WindowChoice
from mindmeld_lfd.seeding import seeded_build

FORMAT_VERSION = 1


def save_model(model, directory) -> Path:
    """Write ``config.json`` and ``weights.pt`` of a fitted model into ``directory`` (created if needed).

    Both are written to ``.partial`` names first and moved into place only when both are written, so a failure
    while writing (a full disk, a kill, a value JSON cannot hold) leaves a model already in ``directory`` (``train
    --overwrite``) as it was, and no half-written one."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    meta = {
        "format_version": FORMAT_VERSION,
        "config": model.config.to_dict(),
        "k": model.k_,
        "participants": model.participants_,
        "state_columns": model.state_columns_,
        "label_scale": model.label_scale_.tolist(),
        "state_scale": model.state_scale_.tolist(),
        "action_low": model.action_low_.tolist(),
        "action_high": model.action_high_.tolist(),
        "history": asdict(model.history_),
        "fingerprints": model.fingerprints_,
        "style_coupling": model.coupling_,
        "schedule": model.schedule_,
        "selection": None if model.selection_ is None else model.selection_.to_dict(),
        "half_width": model.half_width_,
        "window": None if model.window_ is None else model.window_.to_dict(),
        # the versions it was trained with (mindmeld_lfd.provenance); None for a model fitted before they were kept
        "software": model.software_,
    }
    partial = {name: directory / f"{name}.partial" for name in (CONFIG_FILE, WEIGHTS_FILE)}
    try:
        partial[CONFIG_FILE].write_text(json.dumps(meta, indent=2) + "\n")
        torch.save(model.network_.state_dict(), partial[WEIGHTS_FILE])
    except BaseException:
        for path in partial.values():
            path.unlink(missing_ok=True)
        raise
    for name, path in partial.items():  # two renames: the only moment the folder holds one new file and one old
        path.replace(directory / name)
    # what a coach fitted on this model records, so that it is never used beside another model
    model.identity_ = model_identity(directory)
    return directory


def load_model(cls, directory):
    """A ``cls`` (MindMeld) with the fitted state read from ``directory``."""
    directory = check_model_directory(directory)
    config_path, weights_path = directory / CONFIG_FILE, directory / WEIGHTS_FILE
    try:
        meta = json.loads(config_path.read_text())
        if meta.get("format_version", FORMAT_VERSION) != FORMAT_VERSION:
            raise ModelError(f"format_version {meta['format_version']!r}, this version reads {FORMAT_VERSION}")
        # models saved before style_coupling existed used the MLP coupling
        config = MindMeldConfig.from_dict({"style_coupling": "mlp", **meta["config"]})
        model = cls(config)
        model.k_ = int(meta["k"])
        model.participants_ = [str(p) for p in meta["participants"]]
        model.state_columns_ = [str(c) for c in meta["state_columns"]]
        model.label_scale_ = np.asarray(meta["label_scale"], float).reshape(model.k_)
        model.state_scale_ = np.asarray(meta["state_scale"], float).reshape(len(model.state_columns_))
        model.action_low_ = np.asarray(meta["action_low"], float).reshape(model.k_)
        model.action_high_ = np.asarray(meta["action_high"], float).reshape(model.k_)
        model.fingerprints_ = meta.get("fingerprints")  # None: saved before fingerprints were kept
        model.software_ = meta.get("software")  # None: saved before the software versions were kept
        # the coupling the network has: the config's, or what "auto" chose (kept beside it since "auto" existed)
        model.coupling_ = str(meta.get("style_coupling", config.style_coupling))
        model.schedule_ = meta.get("schedule")  # None: saved before the schedule was derived from the data
        selection = meta.get("selection")
        model.selection_ = None if selection is None else CouplingSelection.from_dict(selection)
        # the window the network has: the config's, or what "auto" chose (kept beside it since "auto" existed)
        model.half_width_ = int(meta.get("half_width", config.half_width))
        window = meta.get("window")
        model.window_ = None if window is None else WindowChoice.from_dict(window)
        h = meta["history"]
        model.history_ = TrainingHistory(
            h["epochs"],
            h["best_epoch"],
            h["seconds"],
            tuple(h["train_loss"]),
            tuple(h["validation_correction"]),
            h.get("validation", "held-out tasks"),
        )
    except (MindMeldError, ValueError, KeyError, TypeError, AttributeError) as exc:
        what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise ModelError(f"{config_path}: unreadable model config ({what}); write the model again with train") from None
    try:
        shape = config.network_shape(model.k_, len(model.state_columns_), model.coupling_, model.half_width_)
    except MindMeldError as exc:
        raise ModelError(f"{config_path}: unreadable model config ({exc}); write the model again with train") from None
    with seeded_build(0):  # its initial weights are replaced below, but their draws must not be another build's
        network = MeldNetwork(shape, len(model.participants_))
    try:
        state = torch.load(weights_path, weights_only=True)
    except Exception as exc:  # torch raises many kinds for a corrupt, truncated or foreign file
        raise _weights_error(weights_path, "not a PyTorch weights file (corrupt or truncated?)", exc) from None
    try:
        network.load_state_dict(state)
    except Exception as exc:
        raise _weights_error(weights_path, "not the weights of this model", exc) from None
    network.eval()
    for q in network.parameters():
        q.requires_grad_(False)
    model.network_ = network
    model.identity_ = model_identity(directory)
    return model


def _weights_error(path: Path, what: str, exc: Exception) -> ModelError:
    reason = " ".join(str(exc).split())[:200]
    return ModelError(
        f"{path}: {what} ({type(exc).__name__}: {reason}); write the model again with `mindmeld-lfd train`"
    )
