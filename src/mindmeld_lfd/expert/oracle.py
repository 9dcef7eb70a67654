"""The label oracle: the optimal label o_t (wheel degrees) at any car state, cached on disk.

At a state (pose, speed, actual wheel position) the oracle answers what a good driver
watching the car would command there (MIND MELD Sec. V-B: a planner's path to the
ball, then an MPC controller along it). One idea, in two parts:

1. **Where to go**: the scene's cost-to-go field V (:mod:`mindmeld_lfd.expert.cost_to_go`),
   the clearance-weighted length of the best path from every point to the ball, computed
   once per scene and cached. Its clearance weight is the margin a learner needs: the best
   path keeps off the walls wherever the detour is short.
2. **How to steer there**: a receding-horizon (MPC) choice of the wheel command
   (:mod:`mindmeld_lfd.expert.horizon`): each candidate command is driven for 3 s from
   the actual wheel at the steering-rate limit until the car would touch an obstacle or reach
   the ball, and scored by V and heading where it ends, how close and how soon it would touch,
   and steering effort; where holding it would crash, it may also be held for 1 s and then eased,
   straightened or reversed (a second segment), and costs the cheaper. The label is the refined
   cheapest command.

Because every term is continuous in the state, so is the label, except where two ways
around an obstacle (or two ways to turn around) cost the same. There **hysteresis** keeps
the side a driver already chose: the label follows the local minimum of the cost nearest
the previous label unless another is cheaper by ``switch_margin`` metres plus a quarter of its cost
(:meth:`LabelOracle.rollout_labels` along a rollout, or ``previous=`` per state).

Determinism: no randomness anywhere; inputs are quantized (``*_resolution``) and the label
options are computed at the quantized state, so a cache hit returns exactly what a fresh
computation would. The cache (:mod:`mindmeld_lfd.expert.label_cache`) stores the label
*options* of a state (its cheapest local minima), so hysteresis works on cached states too.
"""

from __future__ import annotations

import json
import threading
import weakref
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError, require_non_negative, require_positive
from mindmeld_lfd.expert.cost_to_go import CostToGoField, FieldConfig, compute_field
from mindmeld_lfd.expert.horizon import (
    HorizonConfig,
    command_costs,
    command_options,
    select_labels,
)
from mindmeld_lfd.expert.label_cache import LabelStore, atomic_savez, cache_key, code_version, default_cache_dir
from mindmeld_lfd.sim.car import CarConfig, wrap_angle
from mindmeld_lfd.sim.scene import Scene

_NO_WHEEL = np.iinfo(np.int64).min  # key entry for "current wheel unknown"
_CHUNK = 512  # states solved per vectorised batch (bounds memory: chunk x candidates x horizon)
FLUSH_EVERY = 2048
"""New labels are written to the cache once this many are unsaved, on :meth:`LabelOracle.flush`, and when
the oracle is garbage-collected or the process exits."""


@dataclass(frozen=True)
class OracleConfig:
    """Everything that determines a label; its hash (with the code version) keys the cache."""

    cost_to_go: FieldConfig = field(default_factory=FieldConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    car: CarConfig = field(default_factory=CarConfig)
    switch_margin: float = 1.5
    """Hysteresis: metres of cost another way must save before the label switches to it."""
    position_resolution: float = 1e-3
    heading_resolution: float = 1e-4
    speed_resolution: float = 1e-3
    wheel_resolution: float = 1e-2

    def __post_init__(self) -> None:
        require_positive(self, "position_resolution", "heading_resolution", "speed_resolution", "wheel_resolution")
        require_non_negative(self, "switch_margin")

    def to_dict(self) -> dict:
        return asdict(self)


class LabelOracle:
    """Optimal labels for one scene: batched ``labels(poses, speeds, wheels)``, ``rollout_labels`` along a
    rollout, and ``label(pose, speed, wheel)`` for one state.

    ``cache_dir=None`` uses :func:`default_cache_dir`; ``persist=False`` keeps everything in memory.
    The cost-to-go field is computed (or loaded) on first use and exposed as ``field_``.

    Thread-safe: one oracle may serve several threads (the study app's sessions). A lock guards the first load
    of the cache, the inserts of new labels and the taking of a flush's labels; the field has a lock of its own
    for its first computation. New labels are solved outside the locks, so one thread's batch never stalls
    another's cache hits; two threads asking the same new state both solve it and the first answer is kept
    (the label is a function of the quantized state, so both answers are the same).
    """

    def __init__(
        self, scene: Scene, config: OracleConfig = OracleConfig(), cache_dir=None, persist: bool = True
    ) -> None:
        if not isinstance(scene, Scene):
            raise ConfigError(f"LabelOracle needs a Scene, got {type(scene).__name__}")
        if not isinstance(config, OracleConfig):
            raise ConfigError(f"LabelOracle needs an OracleConfig, got {type(config).__name__}")
        self.scene = scene
        self.config = config
        self.persist = persist
        self.key = cache_key(scene.to_dict(), config.to_dict())
        root = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        self.cache_path = root / self.key
        self._store = LabelStore(self.cache_path if persist else None)
        self._field: CostToGoField | None = None
        self._options: dict[tuple, np.ndarray] = {}
        self._unsaved: dict[tuple, np.ndarray] = {}
        self._loaded = False
        self._lock = threading.RLock()  # the labels: the first load, the inserts, a flush's copy-and-clear
        self._field_lock = threading.Lock()  # the field's first computation
        self.field_loaded_from_cache_ = False
        # what is computed but not yet written is written when the oracle goes away or the process exits
        weakref.finalize(self, _flush, self._store, self._unsaved, self._lock)

    # ------------------------------------------------------------ the field
    @property
    def field_(self) -> CostToGoField:
        if self._field is None:
            with self._field_lock:  # two threads at first use: one computes (or loads), the other waits for it
                if self._field is None:
                    found = self._load_field() if self.persist else None
                    self.field_loaded_from_cache_ = found is not None
                    if found is None:
                        found = compute_field(self.scene, self.config.cost_to_go)
                        if self.persist:
                            self._save_field(found)
                    self._field = found
        return self._field

    def _load_field(self) -> CostToGoField | None:
        path = self.cache_path / "field.npz"
        try:
            with np.load(path, allow_pickle=False) as data:
                goal = tuple(float(v) for v in data["goal"])
                return CostToGoField(data["values"], data["clearance"], float(data["resolution"]), goal)
        except (OSError, KeyError, ValueError):
            return None  # missing or damaged: recomputed, not trusted

    def _save_field(self, cost_to_go: CostToGoField) -> None:
        self.cache_path.mkdir(parents=True, exist_ok=True)
        meta = {"code": code_version(), "scene": self.scene.to_dict(), "config": self.config.to_dict()}
        (self.cache_path / "meta.json").write_text(json.dumps(meta, indent=1, default=float))
        atomic_savez(
            self.cache_path / "field.npz",
            values=cost_to_go.values,
            clearance=cost_to_go.clearance,
            resolution=np.float64(cost_to_go.resolution),
            goal=np.asarray(cost_to_go.goal, dtype=float),
        )

    # ----------------------------------------------------------- the labels
    def _quantize(self, poses: np.ndarray, speeds: np.ndarray, wheels: np.ndarray) -> np.ndarray:
        cfg = self.config
        keys = np.empty((len(poses), 5), dtype=np.int64)
        keys[:, 0] = np.round(poses[:, 0] / cfg.position_resolution)
        keys[:, 1] = np.round(poses[:, 1] / cfg.position_resolution)
        keys[:, 2] = np.round(wrap_angle(poses[:, 2]) / cfg.heading_resolution)
        keys[:, 3] = np.round(speeds / cfg.speed_resolution)
        known = np.isfinite(wheels)
        keys[:, 4] = np.where(known, np.round(np.where(known, wheels, 0.0) / cfg.wheel_resolution), _NO_WHEEL)
        return keys

    def _states_of(self, keys: np.ndarray):
        cfg = self.config
        poses = np.column_stack(
            [
                keys[:, 0] * cfg.position_resolution,
                keys[:, 1] * cfg.position_resolution,
                keys[:, 2] * cfg.heading_resolution,
            ]
        )
        wheels = np.where(keys[:, 4] == _NO_WHEEL, np.nan, keys[:, 4] * cfg.wheel_resolution)
        return poses, keys[:, 3] * cfg.speed_resolution, wheels

    def _checked(self, poses, speeds, wheels):
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ConfigError(f"poses must have shape (n, 3) [x, y, heading], got {poses.shape}")
        n = len(poses)
        speeds = np.broadcast_to(np.asarray(speeds, dtype=float), (n,))
        wheels = np.full(n, np.nan) if wheels is None else np.broadcast_to(np.asarray(wheels, dtype=float), (n,))
        bad = ~(np.isfinite(poses).all(axis=1) & np.isfinite(speeds))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ConfigError(
                f"a state is a finite pose [x, y, heading] and a finite speed; row {i} is "
                f"{poses[i].tolist()} at speed {float(speeds[i])!r}"
            )
        infinite = np.isinf(wheels)
        if infinite.any():
            i = int(np.flatnonzero(infinite)[0])
            raise ConfigError(
                f"a wheel position is finite degrees, or None/NaN for unknown; row {i} is {float(wheels[i])!r}"
            )
        return poses, speeds, wheels

    def options(self, poses, speeds, wheels=None) -> np.ndarray:
        """``(n, MAX_OPTIONS, 2)`` the label options (local minima of the cost: command, cost) at each state."""
        poses, speeds, wheels = self._checked(poses, speeds, wheels)
        keys = self._quantize(poses, speeds, wheels)
        rows = list(map(tuple, keys.tolist()))
        with self._lock:
            self._ensure_loaded()
            missing = sorted({row for row in rows if row not in self._options})
        for start in range(0, len(missing), _CHUNK):
            chunk = np.array(missing[start : start + _CHUNK], dtype=np.int64)
            found = self._solve(*self._states_of(chunk))  # outside the lock: the slow part
            with self._lock:
                for row, value in zip(map(tuple, chunk.tolist()), found, strict=True):
                    if row not in self._options:  # another thread may have solved it meanwhile: keep the first
                        self._options[row] = value
                        self._unsaved[row] = value
        with self._lock:
            result = np.stack([self._options[row] for row in rows]) if rows else np.empty((0, 3, 2))
            full = len(self._unsaved) >= FLUSH_EVERY
        if full:
            self.flush()
        return result

    def _solve(self, poses, speeds, wheels) -> np.ndarray:
        cfg = self.config
        costs, commands = command_costs(self.field_, poses, speeds, wheels, cfg.car, cfg.horizon)
        return command_options(costs, commands)

    def labels(self, poses, speeds, wheels=None, previous=None) -> np.ndarray:
        """Optimal labels o_t ``(n,)`` in wheel degrees at independent states.

        ``poses`` ``(n, 3)`` [x, y, heading], ``speeds`` ``(n,)`` or a scalar (m/s), ``wheels`` the actual
        wheel positions in degrees (``None`` or NaN: unknown, the wheel is taken to be where it is
        commanded; ±inf is a :class:`ConfigError`), ``previous`` each state's previous label for
        hysteresis (``None``/NaN: none).
        """
        found = self.options(poses, speeds, wheels)
        return select_labels(found, previous, self.config.switch_margin)

    def rollout_labels(self, poses, speeds, wheels=None) -> np.ndarray:
        """Labels along one rollout (rows in time order): each row's hysteresis follows the label
        chosen at the row before, as a person watching the rollout would."""
        found = self.options(poses, speeds, wheels)
        return select_labels(found, None, self.config.switch_margin, sequence=True)

    def label(self, pose, speed: float, wheel: float | None = None, previous: float | None = None) -> float:
        """The label at one state (see :meth:`labels`)."""
        wheels = None if wheel is None else [wheel]
        prior = None if previous is None else [previous]
        return float(self.labels(np.asarray(pose, dtype=float)[None, :], [speed], wheels, prior)[0])

    def _ensure_loaded(self) -> None:
        with self._lock:  # a second thread waits for the first's load instead of seeing the dict swapped
            if not self._loaded:
                loaded = self._store.load()
                loaded.update(self._options)
                self._options = loaded
                self._loaded = True

    def flush(self) -> None:
        """Write the labels computed since the last flush to a new cache file of this writer's."""
        _flush(self._store, self._unsaved, self._lock)

    @property
    def cached_labels(self) -> int:
        """How many states' labels are held (loaded from the cache or computed)."""
        with self._lock:
            self._ensure_loaded()
            return len(self._options)


def _flush(store: LabelStore, unsaved: dict[tuple, np.ndarray], lock: threading.RLock) -> None:
    """Take ``unsaved``'s labels and clear it under ``lock``, then write them (outside it) to a new file.

    A function of its own, not a method, so the oracle's finalizer can call it without keeping the oracle alive.
    A save that raises (a full disk, a read-only folder) puts the taken labels back, for the next flush."""
    with lock:
        taken = dict(unsaved)
        unsaved.clear()
    try:
        store.save(taken)
    except BaseException:
        with lock:
            for key, value in taken.items():
                unsaved.setdefault(key, value)
        raise


__all__ = ["LabelOracle", "OracleConfig", "cache_key", "default_cache_dir"]
