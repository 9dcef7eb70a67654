"""The two files of a saved MIND MELD model folder, and the check that a folder holds them.

Free of torch, so that the command line answers a wrong ``--model`` path before it imports the model's layers.
:func:`model_identity` is what ties a file written for one model (the coach's ``coach.json``) to that model.
"""

from __future__ import annotations

from pathlib import Path

from mindmeld_lfd.artifacts import DESCRIPTIONS, MODEL, OTHER, folder_kind
from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.provenance import file_sha256

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "weights.pt"


def check_model_directory(directory) -> Path:
    """``directory`` as a Path if it holds :data:`CONFIG_FILE` and :data:`WEIGHTS_FILE` of a model; else a ModelError,
    which names the artifact the folder holds instead (a policy, a study...: :mod:`mindmeld_lfd.artifacts`)."""
    directory = Path(directory)
    kind = folder_kind(directory)
    if kind not in (MODEL, OTHER, None):  # another artifact of ours: say which, not which files are missing
        raise ModelError(
            f"{directory} is {DESCRIPTIONS[kind]}, not a MIND MELD model: give the folder `mindmeld-lfd train` wrote"
        )
    if not (directory / CONFIG_FILE).is_file() or not (directory / WEIGHTS_FILE).is_file():
        raise ModelError(
            f"{directory}: not a MIND MELD model directory (needs {CONFIG_FILE} and "
            f"{WEIGHTS_FILE}; write one with `mindmeld-lfd train`)"
        )
    return directory


def model_identity(directory) -> dict[str, str]:
    """The identity of the model saved in ``directory``: file name -> SHA-256 (hex) of :data:`CONFIG_FILE` and
    :data:`WEIGHTS_FILE`, byte for byte. A retrained model has other weights, so another identity; a copied
    folder keeps its identity."""
    directory = check_model_directory(directory)
    return {name: file_sha256(directory / name) for name in (CONFIG_FILE, WEIGHTS_FILE)}
