"""Naming new participants: the lowest free pseudonyms of a study taken and added in one write transaction
(:meth:`StoreEnrolment.enrol`), so no name is given out twice, whichever thread, process or server asks."""

from __future__ import annotations

from collections.abc import Callable
from datetime import UTC, datetime

from sqlalchemy import select, text, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import frames
from mindmeld_lfd.store.schema import Event, Participant

ENROL_ATTEMPTS = 8
"""How many times :meth:`StudyStore.enrol` takes new names when another writer took them first."""
_PG_ENROL_LOCK = 0x6D6D6570  # "mmep": PostgreSQL advisory lock (with the study's id) held while naming participants


class _NameTaken(Exception):
    """An enrolment attempt did not add exactly the names it took (another writer stored one meanwhile)."""


class StoreEnrolment(frames.StoreReads):
    """The study store's enrolment of new participants (a part of :class:`~mindmeld_lfd.store.StudyStore`)."""

    def enrol(
        self,
        study: str,
        count: int,
        add: Callable[[list[str]], object],
        *,
        prefix: str = "p",
        synthetic: bool = False,
    ) -> list[str]:
        """Name ``count`` new participants of ``study`` and add them, atomically; return their pseudonyms.

        One write transaction reads the study's pseudonyms, takes the ``count`` lowest free ones (``p001``,
        ``p002``, ...) and calls ``add(names)``, which must add exactly those participants through this store
        (``add_participants``); its reads and writes in this thread join the transaction, so what it counts (say
        the participants before, for counterbalancing) is what is written. So no name is ever given out twice,
        by two threads, two processes or two servers on one database: SQLite's write lock is held from the
        transaction's start, PostgreSQL's enrolments of one study wait for each other (an advisory lock), and a
        name another writer took meanwhile (a unique-key conflict, or ``add`` finding it already stored) rolls
        the attempt back and the names are taken again, at most :data:`ENROL_ATTEMPTS` times.

        ``synthetic``: the new participants are synthetic teachers (``mindmeld-lfd bot``), not people; they are
        marked so in the same transaction, so a bot is never stored, even for a moment, as a person.
        """
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise StoreError(f"enrol needs a count of participants >= 1, got {count!r}")
        if not isinstance(synthetic, bool):
            raise StoreError(f"enrol's synthetic must be True or False, got {synthetic!r}")
        for _ in range(ENROL_ATTEMPTS):
            try:
                with self._unit() as unit:
                    names = self._free_pseudonyms(unit.session, study, count, prefix)
                    add(names)
                    if sorted(unit.added) != sorted(names):
                        raise _NameTaken(names, unit.added)
                    if synthetic:
                        self._mark_synthetic(unit.session, study, names)
                return names
            except (IntegrityError, _NameTaken):
                continue
        raise StoreError(
            f"could not name {count} new participant(s) of study {study!r} in {ENROL_ATTEMPTS} attempts: other "
            "writers kept taking the same pseudonyms; try again"
        )

    def mark_synthetic(self, study: str, participant: str) -> None:
        """Store a participant who has not begun (``pending``) as a synthetic teacher, with a ``synthetic`` event: a
        bot takes them over (``mindmeld-lfd bot --resume`` of a participant created on the experimenter page). A bot
        stays as it is; a person who has begun is refused (StoreError): their data stays a person's."""
        begun = (
            f"participant {participant!r} of study {study!r} is a person who has begun; a bot does not take over a "
            "person's data"
        )
        with self._write() as session:
            row = self._participant_row(session, study, participant)
            if row.synthetic:
                return
            if row.status != "pending":
                raise StoreError(begun.replace("has begun", f"has begun ({row.status})"))
            # the status is checked again by the UPDATE itself: a server on the same PostgreSQL database may have
            # begun the person since the read above (SQLite's write lock already rules that out)
            marked = session.execute(
                update(Participant)
                .where(Participant.id == row.id, Participant.status == "pending")
                .values(synthetic=True)
                .execution_options(synchronize_session=False)
            )
            if marked.rowcount != 1:
                raise StoreError(begun)
            session.add(Event(participant_id=row.id, time=datetime.now(UTC), kind="synthetic", payload={}))

    def _mark_synthetic(self, session: Session, study: str, names: list[str]) -> None:
        study_row = self._study_row(session, study)
        query = select(Participant).where(Participant.study_id == study_row.id, Participant.pseudonym.in_(names))
        for row in session.scalars(query):
            row.synthetic = True
        session.flush()

    def _free_pseudonyms(self, session: Session, study: str, count: int, prefix: str) -> list[str]:
        study_row = self._study_row(session, study)
        if self.engine.dialect.name == "postgresql":  # enrolments of one study, at every site, one at a time
            session.execute(
                text("SELECT pg_advisory_xact_lock(:key, :study)"), {"key": _PG_ENROL_LOCK, "study": study_row.id}
            )
        taken = set(session.scalars(select(Participant.pseudonym).where(Participant.study_id == study_row.id)))
        names: list[str] = []
        n = 0
        while len(names) < count:  # at most count + len(taken) steps
            n += 1
            if (name := f"{prefix}{n:03d}") not in taken:
                names.append(name)
        return names
