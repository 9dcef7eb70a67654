"""The calibration task set on disk: a versioned folder with ``tasks.json`` and one Parquet table per rollout.

Layout of a task-set folder (format version :data:`FORMAT_VERSION`)::

    tasks.json              format version, the configs used, every task's metadata and scene
    rollouts/task_01.parquet  one row per control step (columns :data:`ROLLOUT_COLUMNS`)
    ...

``tasks.json`` is written last (and removed first when a folder is rebuilt), so a
folder whose build was interrupted has no ``tasks.json`` and is refused by
:func:`load_task_set` instead of being read half-old, half-new. Everything needed
to re-render a frame is there: the scene (``Scene.to_dict``) in ``tasks.json`` and
the pose, speed and wheel of every step in the Parquet table.
"""

from __future__ import annotations

import dataclasses
import json
import os
import typing
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError, DatasetError
from mindmeld_lfd.sim.scene import Pose, Scene
from mindmeld_lfd.tasks.calibration import (
    CalibrationConfig,
    CalibrationTask,
    CalibrationTaskSet,
    Rollout,
    TaskPlan,
    TestTask,
)

FORMAT_VERSION = 1
"""Bumped whenever the folder layout or a column changes meaning."""
INDEX_FILE = "tasks.json"
ROLLOUT_FOLDER = "rollouts"
ROLLOUT_COLUMNS = (
    "step",
    "time",
    "x",
    "y",
    "heading",
    "speed",
    "acceleration",
    "yaw_rate",
    "wheel",
    "command",
    "optimal_label",
)
"""Per-step columns: step (int), time s, rear-axle pose (m, m, rad), speed m/s, acceleration m/s^2,
yaw rate rad/s, actual wheel deg, the robot's wheel command deg, the optimal label o_t deg."""
_KIND = "mindmeld-lfd calibration task set"


# ---------------------------------------------------------------- conversion
def rollout_frame(rollout: Rollout) -> pd.DataFrame:
    """A rollout as its Parquet table (columns :data:`ROLLOUT_COLUMNS`)."""
    return pd.DataFrame(
        {
            "step": rollout.step.astype(np.int64),
            "time": rollout.time,
            "x": rollout.pose[:, 0],
            "y": rollout.pose[:, 1],
            "heading": rollout.pose[:, 2],
            "speed": rollout.speed,
            "acceleration": rollout.acceleration,
            "yaw_rate": rollout.yaw_rate,
            "wheel": rollout.wheel,
            "command": rollout.command,
            "optimal_label": rollout.optimal_label,
        },
        columns=list(ROLLOUT_COLUMNS),
    )


def _config_dict(config: CalibrationConfig) -> dict:
    data = dataclasses.asdict(config)
    data["plan"] = [dataclasses.asdict(p) for p in config.plan]
    return data


def _config_from_dict(data: dict, source: str) -> CalibrationConfig:
    try:
        values = dict(data)
        values["plan"] = tuple(TaskPlan(**p) for p in values["plan"])
        return CalibrationConfig(**values)
    except (KeyError, TypeError, ConfigError) as exc:
        raise DatasetError(f"{source}: field 'config' is not a valid CalibrationConfig: {exc}") from exc


def _plain(value):
    """JSON-able copy of a config (dataclasses become dicts, tuples lists, numpy scalars floats)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _dataclass_from_plain(cls, data):
    """Inverse of :func:`_plain` for a dataclass whose fields are plain values, tuples or dataclasses."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if not f.init or f.name not in data:
            continue
        value, hint = data[f.name], hints.get(f.name)
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = _dataclass_from_plain(hint, value)
        elif isinstance(value, list):
            value = tuple(value)
        values[f.name] = value
    return cls(**values)


def _oracle_config_from_dict(data: dict, source: str):
    from mindmeld_lfd.expert.oracle import OracleConfig

    try:
        return _dataclass_from_plain(OracleConfig, data)
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{source}: field 'oracle_config' is not a valid OracleConfig: {exc}") from exc


def task_set_index(task_set: CalibrationTaskSet) -> dict:
    """The content of ``tasks.json`` for a task set."""
    tasks = []
    for task in task_set.tasks:
        r = task.rollout
        tasks.append(
            {
                "name": task.name,
                "index": task.index,
                "scene_name": task.scene.name,
                "behaviour": task.behaviour,
                "description": task.description,
                "outcome": task.outcome,
                "practice": task.practice,
                "steps": r.length,
                "duration": r.duration,
                "dt": r.dt,
                "final_pose": [float(v) for v in r.final_pose],
                "parameters": _plain(task.parameters),
                "rollout": f"{ROLLOUT_FOLDER}/{task.name}.parquet",
                "scene": task.scene.to_dict(),
            }
        )
    return {
        "format_version": FORMAT_VERSION,
        "kind": _KIND,
        "config": _config_dict(task_set.config),
        "car": dataclasses.asdict(task_set.config.car_config()),
        "oracle_config": _plain(task_set.oracle_config),
        "tasks": tasks,
        "test_tasks": [
            {
                "name": t.name,
                "scene_name": t.scene_name,
                "start": dataclasses.asdict(t.start),
                "time_limit": t.time_limit,
                "scene": t.scene.to_dict(),
            }
            for t in task_set.test_tasks
        ],
    }


# ---------------------------------------------------------------- write / load
def write_task_set(task_set: CalibrationTaskSet, out_dir) -> Path:
    """Write the task set into ``out_dir`` (created if needed); returns the path of ``tasks.json``.

    Every path is checked before anything is touched (:func:`_check_writable`), so a folder, file or
    temporary name in the way is refused with the folder, and a task set already in it, left as it was.
    """
    out_dir = Path(out_dir)
    index_path = out_dir / INDEX_FILE
    rollouts = out_dir / ROLLOUT_FOLDER
    paths = [rollouts / f"{task.name}.parquet" for task in task_set.tasks]
    _check_writable(out_dir, rollouts, [index_path, *paths])
    rollouts.mkdir(parents=True, exist_ok=True)
    # Remove the index first: until the new one is in place the folder reads as unfinished.
    index_path.unlink(missing_ok=True)
    for task, path in zip(task_set.tasks, paths):
        tmp = path.with_name(path.name + ".tmp")
        rollout_frame(task.rollout).to_parquet(tmp, index=False)
        tmp.replace(path)
    tmp = index_path.with_name(INDEX_FILE + ".tmp")
    tmp.write_text(json.dumps(task_set_index(task_set), indent=2) + "\n", encoding="utf-8")
    tmp.replace(index_path)
    return index_path


def _check_writable(out_dir: Path, rollouts: Path, files: list[Path]) -> None:
    """Refuse a task-set folder that could not be written whole: a file where a folder goes, a folder that may
    not be written into, a folder where a file goes (``tasks.json``, a rollout table), or the temporary name of
    one of them taken by a folder."""
    hint = "move it away or write the task set elsewhere; nothing in the folder was changed"
    if out_dir.exists() and not out_dir.is_dir():
        raise DatasetError(f"{out_dir}: exists and is not a folder; give a folder for the task set")
    if rollouts.exists() and not rollouts.is_dir():
        raise DatasetError(f"{rollouts}: is a file, but a task set keeps its rollout tables in this folder; {hint}")
    for folder in (out_dir, rollouts):
        if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
            raise DatasetError(f"{folder}: not writable, so the task set cannot be written there; {hint}")
    for path in files:
        for candidate in (path, path.with_name(path.name + ".tmp")):
            if candidate.exists() and not candidate.is_file():
                what = "a folder" if candidate.is_dir() else "not a regular file"
                raise DatasetError(f"{candidate}: is {what}, but the task set writes a file there; {hint}")


def load_task_set(directory) -> CalibrationTaskSet:
    """Read and validate a task-set folder written by :func:`write_task_set`.

    Raises :class:`DatasetError` naming the file and what is wrong: no folder, no
    ``tasks.json``, another format version, a missing rollout table, a missing column,
    or a table whose length disagrees with ``tasks.json``.
    """
    directory = Path(directory)
    hint = "build one with `mindmeld-lfd tasks build --out DIR`"
    if not directory.is_dir():
        what = "a file, not a task-set folder" if directory.exists() else "no such folder"
        raise DatasetError(f"{directory}: {what}; {hint}")
    index_path = directory / INDEX_FILE
    if not index_path.is_file():
        raise DatasetError(f"{index_path}: missing, so {directory} is not a (complete) task set; {hint}")
    try:
        index = json.loads(index_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{index_path}: not valid JSON ({exc}); {hint}") from exc
    if not isinstance(index, dict) or "format_version" not in index:
        raise DatasetError(f"{index_path}: no field 'format_version'; not a task-set index; {hint}")
    if index["format_version"] != FORMAT_VERSION:
        raise DatasetError(
            f"{index_path}: format version {index['format_version']!r}, but this mindmeld-lfd "
            f"reads version {FORMAT_VERSION}; rebuild it with `mindmeld-lfd tasks build`"
        )
    for key in ("config", "oracle_config", "tasks", "test_tasks"):
        if key not in index:
            raise DatasetError(f"{index_path}: missing field {key!r}; {hint}")
    config = _config_from_dict(index["config"], str(index_path))
    oracle_config = _oracle_config_from_dict(index["oracle_config"], str(index_path))
    tasks = tuple(_load_task(directory, index_path, i, entry) for i, entry in enumerate(index["tasks"]))
    test = []
    for i, entry in enumerate(index["test_tasks"]):
        try:
            test.append(
                TestTask(entry["name"], entry["scene_name"], Pose(**entry["start"]), float(entry["time_limit"]))
            )
        except (KeyError, TypeError) as exc:
            raise DatasetError(f"{index_path}: test_tasks[{i}] is missing or has a bad field: {exc}") from exc
    return CalibrationTaskSet(config=config, oracle_config=oracle_config, tasks=tasks, test_tasks=tuple(test))


def _load_task(directory: Path, index_path: Path, i: int, entry: dict) -> CalibrationTask:
    where = f"{index_path}: tasks[{i}]"
    try:
        name, rollout_file, steps = entry["name"], entry["rollout"], int(entry["steps"])
        scene = Scene.from_dict(entry["scene"])
        dt, final_pose = float(entry["dt"]), np.asarray(entry["final_pose"], dtype=float)
        behaviour, outcome, practice = entry["behaviour"], entry["outcome"], bool(entry["practice"])
        parameters, task_index = dict(entry["parameters"]), int(entry["index"])
    except (KeyError, TypeError, ValueError, ConfigError) as exc:
        raise DatasetError(f"{where} is missing or has a bad field: {exc}") from exc
    path = directory / rollout_file
    if not path.is_file():
        raise DatasetError(
            f"{path}: missing rollout table of task {name!r} (listed in {index_path}); "
            f"rebuild the task set with `mindmeld-lfd tasks build`"
        )
    try:
        frame = pd.read_parquet(path)
    except Exception as exc:  # a corrupt or non-Parquet file
        raise DatasetError(f"{path}: could not be read as Parquet: {exc}") from exc
    missing = [c for c in ROLLOUT_COLUMNS if c not in frame.columns]
    if missing:
        raise DatasetError(
            f"{path}: missing column {missing[0]!r}; a rollout table has columns {', '.join(ROLLOUT_COLUMNS)}"
        )
    if len(frame) != steps:
        raise DatasetError(f"{path}: {len(frame)} rows, but {index_path} says task {name!r} has {steps} steps")
    step = frame["step"].to_numpy()
    if not np.array_equal(step, np.arange(steps)):
        row = int(np.argmax(step != np.arange(steps)))
        raise DatasetError(
            f"{path}: row {row + 1}, column 'step': {step[row]!r}; expected {row} "
            f"(steps count 0, 1, 2, ... without gaps)"
        )
    for column in ROLLOUT_COLUMNS[1:]:
        values = frame[column].to_numpy(float)
        if not np.isfinite(values).all():
            row = int(np.argmax(~np.isfinite(values)))
            raise DatasetError(f"{path}: row {row + 1}, column {column!r}: NaN or infinite; expected a finite number")
    rollout = Rollout(
        dt=dt,
        step=step.astype(np.int64),
        time=frame["time"].to_numpy(float),
        pose=frame[["x", "y", "heading"]].to_numpy(float),
        speed=frame["speed"].to_numpy(float),
        acceleration=frame["acceleration"].to_numpy(float),
        yaw_rate=frame["yaw_rate"].to_numpy(float),
        wheel=frame["wheel"].to_numpy(float),
        command=frame["command"].to_numpy(float),
        optimal_label=frame["optimal_label"].to_numpy(float),
        final_pose=final_pose,
    )
    return CalibrationTask(
        name=name,
        index=task_index,
        scene=scene,
        behaviour=behaviour,
        outcome=outcome,
        practice=practice,
        parameters=parameters,
        rollout=rollout,
    )
