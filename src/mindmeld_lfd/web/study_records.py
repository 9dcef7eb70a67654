"""What a study run with people stores about itself: its config (the settings that apply to people and the files it
was started with) and the check of a restart against the stored one (:func:`add_study_checked`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyRecord, StudyStore
from mindmeld_lfd.study import person_study
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.study.study_folder import config_differences, short_value

NOT_RECORDED = object()
"""A value of ``add_study_checked``'s ``defaults``: a study stored before the key was recorded did not say, so a
restart is not checked on it (and the stored config, without the key, is kept)."""


def add_study_checked(
    store: StudyStore, record: StudyRecord, defaults: dict | None = None, ignore: tuple[str, ...] = ()
) -> None:
    """``store.add_study(record)``, but a study of that name stored with other settings is refused in one line
    naming each setting that differs, stored and given. ``defaults``: what a key missing from an older stored
    config meant (:data:`NOT_RECORDED`: not checked); a study stored before the key was kept, and started again
    with that value, keeps its config. ``ignore``: keys never compared (where a file was, whose identity is
    compared instead; keys older configs stored and the current one no longer writes)."""
    if record.name not in store.studies():
        store.add_study(record)
        return
    stored = store.study(record.name)
    defaults = defaults or {}
    old = {**defaults, **stored.config}
    differs = [
        line
        for key in sorted((set(old) | set(record.config)) - set(ignore))
        if old.get(key) is not NOT_RECORDED and old.get(key) != record.config.get(key)
        for line in config_differences(key, old.get(key), record.config.get(key))
    ]
    differs += [
        f"{field} (stored {short_value(getattr(stored, field))}, given {short_value(getattr(record, field))})"
        for field in ("kind", "seed")
        if getattr(stored, field) != getattr(record, field)
    ]
    if differs:
        raise ConfigError(
            f"study {record.name!r} in {store.url} was started with other settings (differs in: "
            f"{', '.join(differs)}); start it with the settings it has, or give another --study or --db"
        )
    store.add_study(dataclasses.replace(record, config=stored.config))


PEOPLE_FILES = ("meld_model", "coach_file")
"""A people study's config keys that record where the files it was started with were: recorded, not compared on a
restart (a moved folder holds the same study; the model and coach are compared by identity, the questionnaires by
their item set's SHA-256, :func:`item_set_record`)."""
SIMULATED_ONLY = ("calibration_participants", "test_participants", "oracle_dagger", "teacher_factory")
"""The simulated MIND MELD study's settings that mean nothing for people (how many synthetic people, whether
oracle-DAgger runs, which synthetic teachers): a people study's config leaves them out (one stored before kept
them: a restart ignores them)."""


def model_identity(meld_model: str | None) -> dict | None:
    """``--meld-model``'s files' identity (:func:`~mindmeld_lfd.meld.model_files.model_identity`); None without."""
    from mindmeld_lfd.meld.model_files import model_identity as identity

    return None if meld_model is None else identity(meld_model)


def _absolute(path) -> str | None:
    return None if path is None else str(Path(path).resolve())


def item_set_record(item_set) -> dict | None:
    """Which questionnaires a people study asks: None for the package's; else the SHA-256 of the item set served
    (its canonical JSON) and the instruments the lab's ``--questionnaires`` file replaced."""
    if item_set is None:
        return None
    import hashlib

    from mindmeld_lfd.analysis.questionnaires import instruments

    package = instruments()
    text = json.dumps(item_set, sort_keys=True, ensure_ascii=False, default=str)
    return {
        "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
        "replaced": sorted(name for name, value in item_set.items() if package.get(name) != value),
    }


def people_study_config(config: StudyConfig, task_set, options, item_set=None) -> dict:
    """The stored config of the MIND MELD study with people: the simulated study's settings that apply to people
    (not :data:`SIMULATED_ONLY`), the free practice drive and the files it was started with
    (:func:`people_files`)."""
    stored = person_study.study_config_for_store(config, task_set)
    return {
        **{key: value for key, value in stored.items() if key not in SIMULATED_ONLY},
        "practice_seconds": options.practice_seconds,
        **people_files(options, item_set, model_identity(options.meld_model)),
    }


def people_files(options, item_set, identity: dict | None, coach=None, coach_file=None) -> dict:
    """What a people study was started with: ``meld_model`` (the folder, absolute; None: fitted on the
    calibration group), ``model_identity`` (its files' SHA-256), ``questionnaires`` (:func:`item_set_record`) and,
    given a coach (Reciprocal), ``coach_file`` and ``coach``: the simulated study's summary of it
    (:func:`~mindmeld_lfd.study.reciprocal_runner.coach_summary`: ``w*``, the boundaries) with the quartile edges
    of the person's ``epsilon`` (Table I)."""
    files = {
        "meld_model": _absolute(options.meld_model),
        "model_identity": identity,
        "questionnaires": item_set_record(item_set),
    }
    if coach is not None:
        from mindmeld_lfd.study.reciprocal_runner import coach_summary

        edges = coach.advisor("none", "both").edges_
        files["coach_file"] = _absolute(coach_file)
        files["coach"] = {
            **coach_summary(coach),
            "quartile_edges": {d: [float(v) for v in e] for d, e in edges.items()},
        }
    return files
