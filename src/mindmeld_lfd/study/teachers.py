"""Who the simulated participants are: the built-in synthetic population, or a user's ``FILE.py:NAME`` factory.

A factory is a function ``NAME(participant_id: str, seed: int) -> Teacher``, called once each time a
participant is run (a participant that is redone after a crash is made again), and once more by the runner
before anything is written, for the first calibration participant with its seed, to check it (an exception it
raises is a ConfigError naming the factory). The protocol hands every
teacher its truth through the privileged channel synthetic teachers use (``teacher.with_truth(truth)``,
when the teacher has it); a teacher without it is used as returned.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.teachers import Population, Teacher, Truth
from mindmeld_lfd.teachers.population import SEED_LIMIT, check_seed

GROUP_CODES = {"calibration": 1, "test": 2}
TEST_POPULATION_OFFSET = 10_000
"""The test group's built-in population is drawn from ``seed + 10_000`` (disjoint from the calibration group;
taken modulo ``2**32``, as it always was, so a study seed near ``2**32 - 1`` keeps its population)."""


def participant_name(group: str, index: int) -> str:
    """The pseudonym of participant ``index`` of ``group``: ``c001``, ``c002``, ... and ``t001``, ..."""
    return f"{group[0]}{index + 1:03d}"


def participant_seed(seed: int, group: str, index: int) -> int:
    """The seed handed to a factory for one participant (derived from the study seed, group and index)."""
    rng = np.random.default_rng([check_seed(seed, "the study seed"), GROUP_CODES[group], int(index)])
    return int(rng.integers(2**31))


def population(group: str, n: int, seed: int) -> Population:
    """The built-in synthetic population of ``group``."""
    seed = check_seed(seed, "the study seed")
    return Population(n, seed if group == "calibration" else (seed + TEST_POPULATION_OFFSET) % SEED_LIMIT)


def true_style(group: str, n: int, seed: int, index: int) -> dict:
    """A built-in synthetic participant's ground-truth style, as plain JSON (kept in the store)."""
    return {k: float(v) for k, v in asdict(population(group, n, seed).styles[index]).items()}


def load_teacher_factory(spec: str) -> Callable[[str, int], Teacher]:
    """The function named by ``FILE.py:NAME`` (a clear ConfigError when the file or the name is not there)."""
    path, name = _factory_file(spec)
    path_text = str(spec).rpartition(":")[0]
    module_name = f"_mindmeld_teacher_factory_{abs(hash(str(path)))}"
    module = sys.modules.get(module_name)
    if module is None:
        loader_spec = importlib.util.spec_from_file_location(module_name, path)
        if loader_spec is None or loader_spec.loader is None:
            raise ConfigError(f"--teacher-factory: {path_text} cannot be imported as a Python file")
        module = importlib.util.module_from_spec(loader_spec)
        try:
            loader_spec.loader.exec_module(module)
        except Exception as exc:
            raise ConfigError(f"--teacher-factory: importing {path_text} failed: {type(exc).__name__}: {exc}") from exc
        sys.modules[module_name] = module
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ConfigError(f"--teacher-factory: {path_text} has no function {name!r}")
    return factory


def parse_factory_spec(spec: str) -> tuple[Path, str] | None:
    """``FILE.py:NAME`` as FILE.py's absolute path (``~`` expanded) and NAME; None when ``spec`` is not of that
    form. The file need not exist."""
    path_text, sep, name = str(spec).rpartition(":")
    if not sep or not path_text or not name:
        return None
    return Path(path_text).expanduser().resolve(), name


def _factory_file(spec: str) -> tuple[Path, str]:
    """``FILE.py:NAME`` as the file's absolute path and NAME (a ConfigError when it is not that or no file)."""
    parsed = parse_factory_spec(spec)
    if parsed is None:
        raise ConfigError(f"--teacher-factory must be FILE.py:NAME, got {spec!r}")
    if not parsed[0].is_file():
        raise ConfigError(f"--teacher-factory: {str(spec).rpartition(':')[0]} is not a file (FILE.py:NAME)")
    return parsed


def factory_identity(spec: str) -> dict[str, str] | None:
    """What identifies the teacher factory ``FILE.py:NAME`` however its path is spelled: ``{file name: SHA-256 of
    FILE.py's content}`` (a folder's config ``inputs``: a file edited between a run and its resume is another
    input); None when ``spec`` names no existing file (a library caller's description of its callable)."""
    from mindmeld_lfd.provenance import file_sha256

    parsed = parse_factory_spec(spec)
    if parsed is None or not parsed[0].is_file():
        return None
    return {parsed[0].name: file_sha256(parsed[0])}


def make_teacher(
    factory: str | None, group: str, n: int, seed: int, index: int, participant: str, truth: Truth
) -> Teacher:
    """Participant ``index`` of ``group`` (``n`` people) as a teacher holding ``truth``."""
    if factory is None:
        return population(group, n, seed).teacher(index, truth)
    make = load_teacher_factory(factory)
    try:
        teacher = make(participant, participant_seed(seed, group, index))
    except Exception as exc:  # an error in the user's file, not ours
        raise ConfigError(
            f"--teacher-factory {factory} raised {type(exc).__name__}: {exc} (making {participant})"
        ) from exc
    if not isinstance(teacher, Teacher):
        raise ConfigError(
            f"--teacher-factory {factory} returned {type(teacher).__name__} for {participant}, not a Teacher "
            "(mindmeld_lfd.teachers.Teacher)"
        )
    with_truth = getattr(teacher, "with_truth", None)
    return with_truth(truth) if callable(with_truth) else teacher
