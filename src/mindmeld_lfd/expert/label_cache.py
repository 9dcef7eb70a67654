"""The label oracle's disk cache: one folder per (scene, config, code version), safe for several writers.

Layout of ``<cache_dir>/<key>/``:

* ``meta.json``: the scene, the config and the code version, readable;
* ``field.npz``: the scene's cost-to-go field (V and the clearance grid);
* ``labels-<writer>-<n>.npz``: label options (quantized state keys ``(m, 5)`` int64 and
  options ``(m, MAX_OPTIONS, 2)`` float64). Every writer (one :class:`LabelStore` in one
  process) adds a new file per flush holding only what it computed since the last one
  (written to a temporary name, then renamed), and never rewrites a file, so two processes
  writing one folder never lose each other's labels and a flush costs only its own labels;
  readers merge all files. When a folder holds more than ``COMPACT_ABOVE`` files, the first
  reader to take the folder's lock merges them into one and removes the merged ones.

A file that cannot be read, or whose keys and options disagree (not ``(m, 5)`` keys with ``m`` options), is
skipped: its labels are recomputed, not trusted (the disagreement is logged once, naming the file). One store
may be saved to from several threads: each flush gets a file name of its own.

No pickles. The key (:func:`cache_key`) hashes the scene, the config, the format version
and :func:`code_version`, a hash of the source of every module that computes a label, so a
change to the method's code moves labels to a new folder without anyone bumping a number.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import logging
import os
import secrets
import tempfile
import threading
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)

CACHE_FORMAT = 3
"""Layout version of the folder (the code version covers the method)."""
COMPACT_ABOVE = 32
"""A folder with more label files than this is merged into one on the next load."""

_LABEL_MODULES = (
    "expert/cost_to_go.py",
    "expert/horizon.py",
    "expert/prediction.py",
    "expert/two_segments.py",
    "expert/oracle.py",
    "sim/car.py",
    "sim/scene.py",
)


def code_version(paths=None) -> str:
    """Hash of the source files that determine a label (default: the oracle's own modules, read once per process)."""
    if paths is None:
        return _own_code_version()
    digest = hashlib.sha256()
    for path in map(Path, paths):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@functools.cache
def _own_code_version() -> str:
    root = Path(__file__).resolve().parents[1]
    return code_version([root / name for name in _LABEL_MODULES])


def default_cache_dir() -> Path:
    """``$MINDMELD_LFD_CACHE/oracle`` when the variable is set, else ``~/.cache/mindmeld-lfd/oracle``."""
    root = os.environ.get("MINDMELD_LFD_CACHE")
    return Path(root).expanduser() / "oracle" if root else Path.home() / ".cache" / "mindmeld-lfd" / "oracle"


def cache_key(scene_dict: dict, config_dict: dict) -> str:
    """Stable hash of the scene, the config, the cache format and the code version."""
    text = json.dumps(
        {"format": CACHE_FORMAT, "code": code_version(), "scene": scene_dict, "config": config_dict},
        sort_keys=True,
        default=float,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def atomic_savez(path: Path, **arrays) -> None:
    """``np.savez`` to a temporary file beside ``path``, then an atomic rename onto it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _read_labels(path: Path):
    try:
        with np.load(path, allow_pickle=False) as data:
            keys, options = data["keys"], data["options"]
    except (OSError, KeyError, ValueError):  # vanished (compacted) or damaged: recomputed, not trusted
        return None
    if keys.ndim != 2 or keys.shape[1] != 5 or options.ndim != 3 or len(options) != len(keys):
        logger.warning(
            "label cache file %s skipped (its labels are recomputed): keys %s and options %s do not agree",
            path,
            keys.shape,
            options.shape,
        )
        return None
    return keys, options


class LabelStore:
    """The labels of one cache folder: ``load()`` merges every writer's files; ``save(new)`` adds a file
    with ``new``. ``folder=None`` keeps nothing on disk."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        self.writer = f"{os.getpid()}-{secrets.token_hex(4)}"
        self._flushes = 0
        self._lock = threading.Lock()  # two threads' flushes never get the same number

    def load(self) -> dict[tuple, np.ndarray]:
        """Every label option stored in the folder, by quantized state key."""
        if self.folder is None or not self.folder.exists():
            return {}
        files = sorted(self.folder.glob("labels-*.npz"))
        if len(files) > COMPACT_ABOVE:
            files = self._compact(files)
        merged: dict[tuple, np.ndarray] = {}
        for path in files:
            data = _read_labels(path)
            if data is not None:
                merged.update(zip(map(tuple, data[0].tolist()), data[1], strict=True))
        return merged

    def save(self, new: dict[tuple, np.ndarray]) -> None:
        """Write ``new`` to a new file of this writer's (``new`` must not change meanwhile: pass a copy)."""
        if self.folder is None or not new:
            return
        items = list(new.items())  # keys and options from one pass: always the same length
        keys = np.array([key for key, _ in items], dtype=np.int64).reshape(-1, 5)
        options = np.stack([value for _, value in items])
        with self._lock:
            self._flushes += 1
            number = self._flushes
        atomic_savez(self.folder / f"labels-{self.writer}-{number:06d}.npz", keys=keys, options=options)

    def _compact(self, files: list[Path]) -> list[Path]:
        """Merge ``files`` into one under the folder's lock; another process holding it: leave them."""
        with open(self.folder / ".lock", "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return files
            files = sorted(self.folder.glob("labels-*.npz"))  # another reader may have merged them meanwhile
            if len(files) <= COMPACT_ABOVE:
                return files
            merged_keys, merged_options = [], []
            for path in files:
                data = _read_labels(path)
                if data is not None:
                    merged_keys.append(data[0])
                    merged_options.append(data[1])
            merged = []
            if merged_keys:  # none readable (all damaged or gone): nothing to merge
                target = self.folder / f"labels-merged-{secrets.token_hex(4)}.npz"
                atomic_savez(target, keys=np.concatenate(merged_keys), options=np.concatenate(merged_options))
                merged = [target]
            for path in files:  # no writer rewrites a file, so what was merged (or skipped as damaged) can go
                path.unlink(missing_ok=True)
            return merged
