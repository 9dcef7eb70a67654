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


def _register_environments() -> None:
    # An entry-point string: the simulator itself is imported only when the env is made.
    from gymnasium.envs.registration import register, registry

    if "mindmeld_lfd/DriveToBall-v0" not in registry:
        register(id="mindmeld_lfd/DriveToBall-v0", entry_point="mindmeld_lfd.sim.env:DriveToBallEnv")


_register_environments()

__all__ = ["MindMeldError", "__version__"]
