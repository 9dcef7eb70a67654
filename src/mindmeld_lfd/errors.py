"""The one small error hierarchy of mindmeld-lfd.

Every error a user can cause (a bad file, an unknown scene, an option out of
range) is a :class:`MindMeldError`. Its message says what was wrong and what
would be right; the command line prints it on one line and exits with status 2.
"""

from __future__ import annotations

import re


class MindMeldError(Exception):
    """Root of every error a user of mindmeld-lfd can cause."""


class ConfigError(MindMeldError, ValueError):
    """An option or configuration value is out of range or unknown."""


class UnknownSceneError(ConfigError, KeyError):
    """A scene name that is not one of the named scenes."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class DatasetError(MindMeldError, ValueError):
    """A dataset file does not follow the exchange format (names file, row, column)."""


class PlanningError(MindMeldError, RuntimeError):
    """The planner or controller failed (no path found, infeasible MPC solve)."""


class ModelError(MindMeldError, ValueError):
    """A model and the data given to it do not fit (k mismatch, unknown participant)."""


def require_positive(config, *names: str) -> None:
    """Raise :class:`ConfigError` naming the first field of ``config`` that is not > 0 (NaN included)."""
    for name in names:
        value = getattr(config, name)
        if not value > 0:
            raise ConfigError(f"{type(config).__name__}.{name} must be > 0, got {value!r}")


def require_non_negative(config, *names: str) -> None:
    """Raise :class:`ConfigError` naming the first field of ``config`` that is not >= 0 (NaN included)."""
    for name in names:
        value = getattr(config, name)
        if not value >= 0:
            raise ConfigError(f"{type(config).__name__}.{name} must be >= 0, got {value!r}")


class StoreError(MindMeldError):
    """The study database cannot be opened or written as asked (not a database, unknown URL, duplicate trial)."""


class RecordError(StoreError, ValueError):
    """A record for the study database has a bad field (names the record, the field, the value and what is right)."""


class ParticipantBusyError(StoreError):
    """Another process on the database (a second server, a study runner) runs the participant, or ran them since
    this one read their record: begun or completed meanwhile, or the same trial, answer, embedding or policy
    written first. Nothing of the refused write is stored."""


class SchemaVersionError(StoreError):
    """The study database was written by a newer mindmeld-lfd whose schema this code does not know."""


class TrainingError(ModelError):
    """Training cannot go on (the loss stopped being a finite number); the message says what to change."""


class AnalysisError(MindMeldError, ValueError):
    """A statistical test cannot run on the study's data (a condition missing, too few participants, no labels)."""


_URL_PASSWORD = re.compile(r"(\w[\w+.-]*://[^/\s:@]*:)[^@/\s]*@")
"""The password of a URL written ``scheme://user:password@host``."""


def hide_url_passwords(text: str) -> str:
    """``text`` with the password of every URL in it written ``***`` (as SQLAlchemy shows a URL): for messages and
    crash files that quote a ``--db`` URL the user gave."""
    return _URL_PASSWORD.sub(r"\1***@", text)
