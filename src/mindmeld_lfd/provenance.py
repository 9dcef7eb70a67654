"""The software a result was computed with: Python, this package and the numerical libraries, by version.

A fit at a high step size amplifies float rounding, so a library release can move a trained model or a
benchmark figure (docs/meld_defaults.md, eighth session): every artifact keeps the versions it was made with
(a model's ``config.json``, a simulated study's ``software.json``, each BENCHMARKS.md section, a crash report),
and :func:`version_changes` says what differs when one is reused under other versions. :func:`file_sha256` is how
an artifact records an input file by its content (a model's files, a teacher factory, a coach).
"""

from __future__ import annotations

import hashlib
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

NUMERICAL_PACKAGES = (
    "mindmeld-lfd",
    "numpy",
    "scipy",
    "torch",
    "pandas",
    "scikit-learn",
    "dtaidistance",
    "osqp",
    "statsmodels",
    "pingouin",
)
"""The distributions whose versions are recorded (this package and every library that computes a number)."""

NOT_INSTALLED = "not installed"


def file_sha256(path) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def software_versions() -> dict[str, str]:
    """``{"python": ..., "platform": ..., NAME: version for NAME in NUMERICAL_PACKAGES}`` of this process."""
    versions = {"python": platform.python_version(), "platform": f"{platform.system()} {platform.machine()}"}
    for name in NUMERICAL_PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = NOT_INSTALLED
    return versions


def version_changes(recorded: dict | None, current: dict) -> list[str]:
    """``["numpy 2.4.6 -> 2.5.0", ...]``: the entries of ``current`` that differ from ``recorded``.

    An entry ``recorded`` lacks is not a change (it was made before that entry was kept); ``None`` (nothing
    recorded) gives no changes.
    """
    if not recorded:
        return []
    return [
        f"{name} {recorded[name]} -> {value}" for name, value in current.items() if recorded.get(name, value) != value
    ]


def versions_line(versions: dict[str, str], names=("numpy", "scipy", "torch", "pandas")) -> str:
    """``"numpy 2.4.6, scipy 1.17.1, ..."``: the versions of ``names`` in one line (benchmarks, crash reports)."""
    return ", ".join(f"{name} {versions.get(name, NOT_INSTALLED)}" for name in names)
