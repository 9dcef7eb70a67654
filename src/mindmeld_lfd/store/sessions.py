"""The store's connection to its database: one write transaction per change, consistent reads, row lookups.

:class:`StoreSessions` is the base of ``StudyStore``; its readers (``frames.StoreReads``)
and writers (``store.StudyStore``) use only these sessions and lookups.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field

from sqlalchemy import Engine, select, text
from sqlalchemy.orm import Session

from mindmeld_lfd.errors import ParticipantBusyError, StoreError
from mindmeld_lfd.store.engine import WRITE_OPTION
from mindmeld_lfd.store.schema import Participant, Study

_PG_STUDY_LOCK = 0x6D6D7374  # "mmst": PostgreSQL advisory lock (with the study's name hashed) of study_transaction


@dataclass(eq=False)
class WriteUnit:
    """A write transaction that the store's other writes and reads in the same thread join (:meth:`StoreSessions._unit`)."""

    session: Session
    added: list[str] = field(default_factory=list)
    """The pseudonyms of the participants this transaction inserted."""


class StoreSessions:
    """An engine at the head revision, with write transactions, read snapshots and lookups by name."""

    def __init__(self, engine: Engine, revision: str) -> None:
        self.engine = engine
        self.revision = revision
        """The schema revision of the database (the code's head once opened)."""
        self._write_engine = engine.execution_options(**{WRITE_OPTION: True})
        self._local = threading.local()  # .unit: the WriteUnit this thread is inside; .pinned: its snapshot

    @property
    def url(self) -> str:
        """The database URL, password hidden."""
        return self.engine.url.render_as_string(hide_password=True)

    def close(self) -> None:
        """Release the database connections."""
        self.engine.dispose()

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.url!r}, revision={self.revision!r})"

    # ------------------------------------------------------------ sessions
    @contextlib.contextmanager
    def _write(self) -> Iterator[Session]:
        """One write transaction: committed when the block ends, rolled back (nothing written) if it raises.

        Inside a :meth:`_unit` of this thread the block joins that transaction instead (a second write transaction
        of the same thread would wait for the unit's own SQLite write lock)."""
        unit = self._current_unit()
        if unit is not None:
            yield unit.session
            return
        with Session(self._write_engine, expire_on_commit=False) as session, session.begin():
            yield session

    def _current_unit(self) -> WriteUnit | None:
        return getattr(self._local, "unit", None)

    def _pinned(self) -> Session | None:
        """The session of the :meth:`snapshot` this thread is inside, if any (other threads never see it)."""
        return getattr(self._local, "pinned", None)

    @contextlib.contextmanager
    def _unit(self) -> Iterator[WriteUnit]:
        """One write transaction that every write and read of this store in this thread joins until the block ends
        (other threads keep their own transactions): what is read in it is what is written in it."""
        if self._current_unit() is not None:
            raise RuntimeError("a write unit is already open in this thread")
        with Session(self._write_engine, expire_on_commit=False) as session, session.begin():
            self._local.unit = unit = WriteUnit(session)
            try:
                yield unit
            finally:
                self._local.unit = None

    @contextlib.contextmanager
    def study_transaction(self, study: str) -> Iterator[None]:
        """One write transaction (as :meth:`_unit`: this thread's reads and writes of the store join it and see its
        own writes) in which no other thread's or server's ``study_transaction`` of the same ``study`` runs: SQLite
        holds its write lock from the start, PostgreSQL takes a transaction-scoped advisory lock of the study first.
        For a read-then-write over several store calls (a study's MIND MELD record and its derivations)."""
        with self._unit() as unit:
            if self.engine.dialect.name == "postgresql":
                unit.session.execute(
                    text("SELECT pg_advisory_xact_lock(:key, hashtext(:study))"),
                    {"key": _PG_STUDY_LOCK, "study": study},
                )
            yield

    @contextlib.contextmanager
    def _read(self) -> Iterator[Session]:
        unit = self._current_unit()
        if unit is not None:
            yield unit.session
            return
        pinned = self._pinned()
        if pinned is not None:
            yield pinned
            return
        with Session(self.engine, expire_on_commit=False) as session, session.begin():
            yield session

    @contextlib.contextmanager
    def snapshot(self) -> Iterator[StoreSessions]:
        """Within the block every read sees the database as it was when the block began (used by export).

        The snapshot is the calling thread's: its other reads of this store join it while it lasts, and the other
        threads' reads (a server's sessions beside an experimenter's listing) keep reading the database as it is.
        """
        if self._pinned() is not None:  # already inside a snapshot: keep it
            yield self
            return
        engine = self.engine
        if engine.dialect.name != "sqlite":  # a SQLite read transaction is a snapshot already (WAL)
            engine = engine.execution_options(isolation_level="REPEATABLE READ")
        with Session(engine, expire_on_commit=False) as session, session.begin():
            session.execute(select(Study.id).limit(1))  # the snapshot starts at the first read
            self._local.pinned = session
            try:
                yield self
            finally:
                self._local.pinned = None

    def _study_row(self, session: Session, study: str) -> Study:
        row = session.scalar(select(Study).where(Study.name == study))
        if row is None:
            known = session.scalars(select(Study.name).order_by(Study.name)).all()
            raise StoreError(
                f"no study {study!r} in {self.url}; known studies: {', '.join(known) or 'none'} (add_study first)"
            )
        return row

    def _participant_row(self, session: Session, study: str, participant: str) -> Participant:
        study_row = self._study_row(session, study)
        row = session.scalar(
            select(Participant).where(Participant.study_id == study_row.id, Participant.pseudonym == participant)
        )
        if row is None:
            raise StoreError(f"no participant {participant!r} in study {study!r}; add_participants first")
        return row

    def _writable_participant(self, session: Session, study: str, participant: str) -> Participant:
        row = self._participant_row(session, study, participant)
        if row.status == "complete":  # completed by another process meanwhile, or a caller writing once more
            raise ParticipantBusyError(
                f"participant {participant!r} of study {study!r} is complete: nothing more is written for them"
            )
        if row.status != "in_progress":
            raise StoreError(f"participant {participant!r} of study {study!r} is {row.status}: begin_participant first")
        return row
