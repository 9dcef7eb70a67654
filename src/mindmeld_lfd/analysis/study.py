"""The tables an analysis reads, from the study store or from its export (the same frames either way)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pandas as pd

from mindmeld_lfd.errors import AnalysisError, StoreError

STORE_FILE = "study.db"


@dataclasses.dataclass(frozen=True, eq=False)
class StudyTables:
    """A study's tables: evaluations (``trials``), ``participants``, ``embeddings``, ``surveys``, the
    calibration ``ticks``, the ``events`` and the LfD ``rollout_ticks`` (the frames of
    :class:`~mindmeld_lfd.store.StudyStore`'s readers)."""

    name: str
    kind: str
    seed: int
    config: dict
    trials: pd.DataFrame
    participants: pd.DataFrame
    embeddings: pd.DataFrame
    surveys: pd.DataFrame
    ticks: pd.DataFrame
    events: pd.DataFrame | None = None
    rollout_ticks: pd.DataFrame | None = None
    participant_kinds: dict | None = None
    """A people study's whole count of people and bots and which were analysed (``{"people", "bots",
    "analysed"}``), set by :func:`~mindmeld_lfd.analysis.participant_kinds.select_participants`; None: all of them,
    counted from these frames."""


def choose_study(store, study: str | None) -> str:
    """``study`` if given and stored, else the store's only study, else its only MIND MELD study; a clear
    error otherwise."""
    names = store.studies()
    if study is not None:
        if study not in names:
            raise AnalysisError(f"no study {study!r} in {store.url}; it has: {', '.join(names) or 'none'}")
        return study
    if len(names) == 1:
        return names[0]
    mindmeld = [n for n in names if store.study(n).kind == "mindmeld"]
    if len(mindmeld) == 1:
        return mindmeld[0]
    if not names:
        raise AnalysisError(f"{store.url} holds no study yet")
    if not mindmeld:
        raise AnalysisError(f"{store.url} holds {len(names)} studies ({', '.join(names)}); choose one with --study")
    raise AnalysisError(f"{store.url} holds several MIND MELD studies ({', '.join(mindmeld)}); choose one with --study")


def from_store(store, study: str | None = None) -> StudyTables:
    """Read one study's tables from an open store, in one snapshot."""
    name = choose_study(store, study)
    with store.snapshot():
        record = store.study(name)
        trials = store.trials(name, kind="evaluation")
        tables = StudyTables(
            name=name,
            kind=record.kind,
            seed=record.seed,
            config=dict(record.config),
            trials=trials,
            participants=store.participants(name),
            embeddings=store.embeddings(name),
            surveys=store.surveys(name),
            ticks=store.ticks(name, kind="calibration"),
            events=store.events(name),
            rollout_ticks=store.ticks(name, kind="rollout"),
        )
    return tables


def open_store_dir(directory: str | Path):
    """Open ``DIR/study.db`` read-only in spirit (nothing is written); a clear error if it is not there."""
    from mindmeld_lfd.store import StudyStore

    path = Path(directory)
    if not path.is_dir():
        raise AnalysisError(f"{path} is not a folder; give the study folder that holds {STORE_FILE}")
    database = path / STORE_FILE
    if not database.is_file():
        raise StoreError(f"{path} has no {STORE_FILE}; give the folder a study runner wrote (it holds {STORE_FILE})")
    return StudyStore.open(database)


def open_study_store(directory, db, command: str):
    """The store of a study folder ``directory`` (its ``study.db``) or of ``db`` (a SQLite path or SQLAlchemy URL,
    the study app's ``--db``): exactly one of them, else a clear error naming ``command``."""
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.store import StudyStore

    if (directory is None) == (db is None):
        raise ConfigError(f"{command}: give the study folder DIR or --db URL (one of them)")
    return open_store_dir(directory) if db is None else StudyStore.open(db)


def from_export(directory: str | Path) -> StudyTables:
    """Read the tables of a finished ``export_study`` folder (``study.json`` and the Parquet files)."""
    path = Path(directory)
    info_path = path / "study.json"
    if not info_path.is_file():
        raise AnalysisError(f"{path} has no study.json: not a finished study export")
    info = json.loads(info_path.read_text())
    ticks = pd.read_parquet(path / "ticks.parquet")
    return StudyTables(
        name=info["study"],
        kind=info["kind"],
        seed=int(info["seed"]),
        config=info["config"],
        trials=pd.read_parquet(path / "trials.parquet"),
        participants=pd.read_parquet(path / "participants.parquet"),
        embeddings=pd.read_parquet(path / "embeddings.parquet"),
        surveys=pd.read_parquet(path / "surveys.parquet"),
        ticks=ticks[ticks["kind"] == "calibration"].reset_index(drop=True),
        events=pd.read_parquet(path / "events.parquet"),
        rollout_ticks=ticks[ticks["kind"] == "rollout"].reset_index(drop=True),
    )
