"""The simulated-participant runner: participants fanned out over local processes (joblib/loky) or a Ray
cluster (``backend="ray"``, the optional ``[ray]`` extra), resumable.

``run_study(DIR, config, workers=N)`` writes ``DIR/config.json`` and ``DIR/study.db``, the calibration
task set (``DIR/tasks``, built once), the MIND MELD model (``DIR/meld``) and the saved policies
(``DIR/policies``). The calibration group runs first, then MIND MELD is trained, then the test group.
Each participant is one job: a worker opens the store itself and loads the tasks and the model from the
folder (read-only; nothing is pickled but names and the config) and keeps them for every participant it runs: the
oracle (its labels cached in memory and in ``cache_dir``), the MIND MELD model, the oracle's own drive. One
progress bar counts participants.

Resume: rerunning with the same config skips every participant already complete in the store and redoes
the ones cut off (see :mod:`~mindmeld_lfd.study.mindmeld_study`); a different config in the same folder is
refused, and so is another calibration task set (``--tasks``). Nothing is written before the options, the
task set and the teacher factory (called once, for the first participant) are checked. A local worker whose
runner process is gone (killed) stops before its next write to the store. The runner assumes it is the only one
running the study in ``DIR``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
from pathlib import Path

from mindmeld_lfd.errors import ConfigError, MindMeldError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.mindmeld_study import (
    StudyContext,
    run_calibration_participant,
    run_test_participant,
    truth_for,
)
from mindmeld_lfd.study.study_config import STORE_FILE, StudyConfig
from mindmeld_lfd.study.study_folder import CONFIG_FILE, kept_error, write_or_check_config
from mindmeld_lfd.study.study_setup import correct_calibration_labels, ensure_study, fit_mindmeld
from mindmeld_lfd.study.teachers import factory_identity, parse_factory_spec

TASKS_DIR = "tasks"
MELD_DIR = "meld"
BACKENDS = ("local", "ray")
ADDED_OPTIONS = {
    "correction_gate": False,
    "censored_corrections": False,
    "oracle_dagger": True,
    "warm_trainable": "all",
}
"""Study options added after studies had begun, with the value a config.json written without them means."""


def task_set_fingerprint(task_set) -> str:
    """SHA-256 of a calibration task set's content (its ``tasks.json`` index and every rollout's numbers): the
    same for a task set and the copy of it written to and read back from a folder."""
    import numpy as np

    from mindmeld_lfd.tasks.io import rollout_frame, task_set_index

    digest = hashlib.sha256(json.dumps(task_set_index(task_set), sort_keys=True).encode("utf-8"))
    for task in task_set.tasks:
        digest.update(np.ascontiguousarray(rollout_frame(task.rollout).to_numpy(dtype=float)).tobytes())
    return digest.hexdigest()


def task_set_provenance(task_set) -> dict:
    """What ``config.json`` records of the task set a study runs on (``task_set``: its seed and fingerprint)."""
    return {"seed": int(task_set.config.seed), "fingerprint": task_set_fingerprint(task_set)}


def _task_set(directory: Path, config: StudyConfig, tasks=None, cache_dir=None):
    """The study's calibration tasks and whether ``DIR/tasks`` must still be written: ``DIR/tasks`` when a run
    wrote it (a ``tasks`` given as well must be the same task set), else ``tasks`` (a task set or a task-set
    folder) or the default set built with ``config.task_seed``. Nothing is written here."""
    from mindmeld_lfd.tasks.io import INDEX_FILE, load_task_set

    folder = directory / TASKS_DIR
    given = None
    if tasks is not None:
        given = tasks if hasattr(tasks, "tasks") else load_task_set(tasks)
    if (folder / INDEX_FILE).is_file():
        task_set = load_task_set(folder)
        if given is not None and task_set_fingerprint(given) != task_set_fingerprint(task_set):
            raise ConfigError(
                f"{directory} holds a study run on another calibration task set (its copy: {folder}); rerun with "
                "the same --tasks (or none) to resume it, or choose another --out folder"
            )
        return task_set, False
    if given is not None:
        return given, True
    from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set

    return build_task_set(CalibrationConfig(seed=config.task_seed), cache_dir=cache_dir), True


def _absolute_factory(spec: str) -> str:
    """``FILE.py:NAME`` with ``FILE.py`` made absolute (a resume from another working folder names the same file);
    a ``spec`` not of that form as it is."""
    parsed = parse_factory_spec(spec)
    return str(spec) if parsed is None else f"{parsed[0]}:{parsed[1]}"


def _with_stored_factory(directory: Path, config: StudyConfig) -> StudyConfig:
    """``config`` with its teacher factory as the study in ``directory`` spells it when both name the same file
    (a study begun before the path was stored absolute kept it as typed), else with the absolute path."""
    if config.teacher_factory is None:
        return config
    wanted = _absolute_factory(config.teacher_factory)
    path = directory / CONFIG_FILE
    if path.is_file():
        try:
            stored = json.loads(path.read_text(encoding="utf-8")).get("teacher_factory")
        except (ValueError, AttributeError):
            stored = None  # write_or_check_config names the damage
        if isinstance(stored, str) and ":" in stored and _absolute_factory(stored) == wanted:
            return dataclasses.replace(config, teacher_factory=stored)
    return dataclasses.replace(config, teacher_factory=wanted)


def _check_teacher_factory(config: StudyConfig, task_set) -> None:
    """Call the factory once, for the first calibration participant with its own seed, and have its teacher label
    the first calibration task: a factory that fails, returns no Teacher or a teacher whose labels are out of
    range fails here, before anything is written (nothing of this trial run is kept)."""
    from mindmeld_lfd.study import calibration
    from mindmeld_lfd.study.teachers import make_teacher, participant_name

    name = participant_name("calibration", 0)
    n = config.group_size("calibration")
    teacher = make_teacher(config.teacher_factory, "calibration", n, config.seed, 0, name, truth_for(task_set, None))
    if task_set.tasks:
        calibration.label_task(teacher, task_set.tasks[0], config.seed, participant=name)


class ParentGone(BaseException):
    """The process that started a worker is gone: the worker must not write to the store any more."""


class GuardedStore:
    """A worker's store: every call first checks that the runner process ``parent`` is still this process's
    parent, so a worker orphaned by a killed runner (reparented) stops before its next write."""

    def __init__(self, store: StudyStore, parent: int):
        self._store, self._parent = store, int(parent)

    def check_parent(self) -> None:
        if os.getppid() != self._parent:
            raise ParentGone(f"the study's runner (pid {self._parent}) is gone")

    def __getattr__(self, name: str):
        value = getattr(self._store, name)
        if not callable(value):
            return value

        @functools.wraps(value)
        def guarded(*args, **kwargs):
            self.check_parent()
            return value(*args, **kwargs)

        return guarded


@functools.lru_cache(maxsize=2)
def study_context(
    directory: str, config_json: str, group: str, cache_dir: str | None, parent: int | None = None
) -> StudyContext:
    """One process's view of the study for one group (cached: a worker runs several participants; the test
    group's view holds the MIND MELD model, which does not exist while the calibration group runs). ``parent``:
    the runner's pid when this is a local worker process (its store is a :class:`GuardedStore`)."""
    from mindmeld_lfd.sim.scene import get_scene
    from mindmeld_lfd.study.costs import MeteredModel, MeteredOracle
    from mindmeld_lfd.tasks.io import load_task_set

    path = Path(directory)
    config = StudyConfig.from_dict(json.loads(config_json))
    scene = get_scene(config.scene)
    model = None
    if group == "test":
        from mindmeld_lfd.meld import MindMeld

        model = MeteredModel(MindMeld.load(path / MELD_DIR))
    store = StudyStore.open(path / STORE_FILE)
    if parent is not None:
        store = GuardedStore(store, parent)
    oracle = MeteredOracle(scene, cache_dir=cache_dir)
    return StudyContext(store, config, load_task_set(path / TASKS_DIR), scene, oracle, model, path)


def _job(
    directory: str, config_json: str, group: str, index: int, cache_dir: str | None = None, parent: int | None = None
) -> str:
    """Run one participant. ``parent``: the runner's pid, given to a local worker process: once the runner is
    gone, the worker exits before its next write to the store (a rerun redoes the participant)."""
    import torch

    torch.set_num_threads(1)
    try:
        ctx = study_context(directory, config_json, group, cache_dir, parent)
        if group == "calibration":
            return run_calibration_participant(ctx, index)
        return run_test_participant(ctx, index)
    except ParentGone:
        os._exit(3)  # no one waits for this worker's result, and its queued jobs must not run


def _run_jobs(directory: Path, config: StudyConfig, group: str, indices: list[int], workers: int, bar, **how) -> None:
    config_json = json.dumps(config.to_dict(), sort_keys=True)
    cache_dir = None if how.get("cache_dir") is None else str(how["cache_dir"])
    args = [(str(directory), config_json, group, i, cache_dir) for i in indices]
    if how.get("backend") == "ray":
        from mindmeld_lfd.study.ray_backend import run_ray_jobs

        for _ in run_ray_jobs(_job, args, workers):
            bar.update(1)
        return
    if workers == 1 or len(args) <= 1:
        for a in args:
            _job(*a)
            bar.update(1)
        return
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=min(workers, len(args)), backend="loky", return_as="generator_unordered")
    for _ in parallel(delayed(_job)(*a, parent=os.getpid()) for a in args):
        bar.update(1)


def run_study(
    directory,
    config: StudyConfig,
    workers: int = 1,
    progress: bool = True,
    tasks=None,
    cache_dir=None,
    backend: str = "local",
) -> dict:
    """Run (or resume) the study in ``directory``; return the store's status summary at the end.

    ``tasks``: the calibration task set (or its folder) on the first run (default: built from
    ``config.task_seed``); ``cache_dir``: the label oracle's cache (default: its own default folder).
    ``backend``: ``"local"`` (joblib/loky processes, or the calling process when ``workers`` is 1) or
    ``"ray"`` (tasks on a Ray cluster: the one ``RAY_ADDRESS`` names, else a local one of ``workers`` CPUs)."""
    from tqdm.auto import tqdm

    from mindmeld_lfd.store import status_summary

    if not (isinstance(workers, int) and workers >= 1):
        raise ConfigError(f"--workers must be an integer >= 1, got {workers!r}")
    if backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        from mindmeld_lfd.study.ray_backend import require_ray

        require_ray()  # a missing extra fails here, before any work
    directory = Path(directory)
    # Everything a user can get wrong is checked before anything is written into the study folder.
    if config.teacher_factory is not None:
        from mindmeld_lfd.study.teachers import load_teacher_factory

        load_teacher_factory(config.teacher_factory)  # a bad FILE.py:NAME fails here, as typed
    config = _with_stored_factory(directory, config)
    task_set, write_tasks = _task_set(directory, config, tasks, cache_dir)
    if config.teacher_factory is not None:
        _check_teacher_factory(config, task_set)
    used = task_set_provenance(task_set)
    directory.mkdir(parents=True, exist_ok=True)
    # a config.json written before the task set was recorded: DIR/tasks (checked above) is the set it ran on
    # the factory's file by its content: one edited since the study began is refused; a folder begun before its
    # content was recorded compares the path, as it did
    factory = config.teacher_factory
    inputs = {} if factory is None else {"inputs": {"teacher_factory": factory_identity(factory)}}
    wanted = {**config.to_dict(), "task_set": used, **inputs}
    write_or_check_config(directory, wanted, added={**ADDED_OPTIONS, "task_set": used, **inputs})
    if write_tasks:
        from mindmeld_lfd.tasks.io import write_task_set

        write_task_set(task_set, directory / TASKS_DIR)
    store = StudyStore.create(directory / STORE_FILE)
    ensure_study(store, config, task_set)
    participants = store.participants(config.study)
    complete = set(participants.loc[participants["status"] == "complete", "participant"])
    total = config.calibration_participants + config.test_participants
    session = contextlib.nullcontext()
    if backend == "ray":
        from mindmeld_lfd.study.ray_backend import ray_session

        session = ray_session(workers)  # one Ray start for both groups
    try:
        with (
            session,
            tqdm(total=total, initial=len(complete), desc="participants", unit="p", disable=not progress) as bar,
        ):
            for group in ("calibration", "test"):
                if group == "test":
                    model = fit_mindmeld(store, config, task_set, directory / MELD_DIR)
                    correct_calibration_labels(store, config, task_set, model)
                todo = [i for i, p in enumerate(config.participants(group)) if p not in complete]
                _run_jobs(directory, config, group, todo, workers, bar, backend=backend, cache_dir=cache_dir)
    except MindMeldError as error:  # a user's mistake seen mid-study (a teacher's bad label): say what is kept
        raise kept_error(error, directory, "the study so far is kept") from error
    return status_summary(store, config.study)
