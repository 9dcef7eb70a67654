"""The two files of a saved MIND MELD model folder, and the check that a folder holds them.

Free of torch, so that the command line answers a wrong ``--model`` path before it imports the model's layers.
"""

from __future__ import annotations

from pathlib import Path

from mindmeld_lfd.errors import ModelError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "weights.pt"


def check_model_directory(directory) -> Path:
    """``directory`` as a Path if it holds :data:`CONFIG_FILE` and :data:`WEIGHTS_FILE`; else a ModelError."""
    directory = Path(directory)
    if not (directory / CONFIG_FILE).is_file() or not (directory / WEIGHTS_FILE).is_file():
        raise ModelError(
            f"{directory}: not a MIND MELD model directory (needs {CONFIG_FILE} and "
            f"{WEIGHTS_FILE}; write one with `mindmeld-lfd train`)"
        )
    return directory
