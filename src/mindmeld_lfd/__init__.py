"""mindmeld-lfd: MIND MELD and Reciprocal MIND MELD as software.

Importing the package registers the gymnasium environment
``mindmeld_lfd/DriveToBall-v0``.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from mindmeld_lfd.errors import MindMeldError

try:
    __version__ = version("mindmeld-lfd")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["MindMeldError", "__version__"]
