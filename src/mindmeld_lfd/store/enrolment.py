"""Naming new participants: the lowest free pseudonyms of a study taken and added in one write transaction
(:meth:`StoreEnrolment.enrol`), so no name is given out twice, whichever thread, process or server asks."""

from __future__ import annotations

from collections.abc import Callable
from datetime import UTC, datetime
from typing import TypeVar

from sqlalchemy import select, text, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import frames
from mindmeld_lfd.store.schema import Event, Participant

ENROL_ATTEMPTS = 8
"""How many times :meth:`StudyStore.enrol` takes new names when another writer took them first."""
_PG_ENROL_LOCK = 0x6D6D6570  # "mmep": PostgreSQL advisory lock (with the study's id) held while naming participants
SYNTHETIC_EVENT = "synthetic"
SEED_FIELD = "population_seed"
"""The field of a ``synthetic`` event's payload that holds the seed of the bot's synthetic population (``bot --seed``):
the bot of ``pNNN`` is person NNN of that population, so a bot resumed with another seed would be another person."""
SEED_LIMIT = 2**32
"""A population seed is a whole number in ``0..SEED_LIMIT - 1``, as ``bot --seed`` takes."""
T = TypeVar("T")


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
        population_seed: int | None = None,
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
        ``population_seed`` (only with ``synthetic``): the seed of the bots' synthetic population (``bot --seed``),
        recorded for each in a ``synthetic`` event of the same transaction (:meth:`population_seed` reads it).
        """
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise StoreError(f"enrol needs a count of participants >= 1, got {count!r}")
        if not isinstance(synthetic, bool):
            raise StoreError(f"enrol's synthetic must be True or False, got {synthetic!r}")
        _check_seed(population_seed)
        if population_seed is not None and not synthetic:
            raise StoreError("enrol's population_seed is a bot's: it needs synthetic=True")
        for _ in range(ENROL_ATTEMPTS):
            try:
                with self._unit() as unit:
                    names = self._free_pseudonyms(unit.session, study, count, prefix)
                    add(names)
                    if sorted(unit.added) != sorted(names):
                        raise _NameTaken(names, unit.added)
                    if synthetic:
                        self._mark_synthetic(unit.session, study, names, population_seed)
                return names
            except (IntegrityError, _NameTaken):
                continue
        raise StoreError(
            f"could not name {count} new participant(s) of study {study!r} in {ENROL_ATTEMPTS} attempts: other "
            "writers kept taking the same pseudonyms; try again"
        )

    def mark_synthetic(self, study: str, participant: str, *, population_seed: int | None = None) -> None:
        """Store a participant who has not begun (``pending``) as a synthetic teacher, with a ``synthetic`` event: a
        bot takes them over (``mindmeld-lfd bot --resume`` of a participant created on the experimenter page). A bot
        stays as it is; a person who has begun is refused (StoreError): their data stays a person's.

        ``population_seed``: the seed of the synthetic population of the bot that takes over (``bot --seed``). A
        participant whose recorded seed (:meth:`population_seed`) is another one is refused (StoreError), nothing
        changed: its bot would go on as another person, its data mixing two. One with none recorded (a person taken
        over now, or a bot stored before seeds were recorded) gets it recorded, in the ``synthetic`` event's payload
        (``{"population_seed": S}``) of this same transaction."""
        _check_seed(population_seed)
        begun = (
            f"participant {participant!r} of study {study!r} is a person who has begun; a bot does not take over a "
            "person's data"
        )
        with self._write() as session:
            row = self._participant_row(session, study, participant)
            # read again, locked: on PostgreSQL a take-over by another server waits here, so two seeds are never both
            # recorded (SQLite's write lock already rules that out; it has no FOR UPDATE and SQLAlchemy leaves it out)
            session.refresh(row, with_for_update=True)
            recorded = self._recorded_seed(session, row.id)
            if population_seed is not None and recorded is not None and recorded != population_seed:
                raise StoreError(
                    f"participant {participant!r} is the bot of population seed {recorded}, not {population_seed} "
                    f"(its labels would mix two synthetic people): rerun bot --resume with --seed {recorded}; "
                    "nothing was changed"
                )
            payload = {} if population_seed is None else {SEED_FIELD: population_seed}
            if row.synthetic:
                if population_seed is not None and recorded is None:  # a bot stored before seeds were recorded
                    session.add(_synthetic_event(row.id, payload))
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
            session.add(_synthetic_event(row.id, payload))

    def hand_to_bot(
        self, study: str, participant: str, link: Callable[[], T], *, population_seed: int | None = None
    ) -> T:
        """A bot takes ``participant`` over: :meth:`mark_synthetic` and ``link()`` -- which makes the bot's new link
        through this store (``TokenRegistry.issue``: a ``participant_link`` event) -- in one write transaction, whose
        writes and reads in this thread ``link`` joins; return what ``link`` returns. A refusal (a person who has
        begun, another recorded population seed) or an error of ``link`` writes nothing: never a bot marked without
        its link, nor a link given to a bot that was refused."""
        with self._unit():
            self.mark_synthetic(study, participant, population_seed=population_seed)
            return link()

    def population_seed(self, study: str, participant: str) -> int | None:
        """The seed of the synthetic population of ``participant``'s bot (``bot --seed``) as recorded when the bot
        was created or took the participant over; None: a person, or a bot stored before seeds were recorded."""
        with self._read() as session:
            return self._recorded_seed(session, self._participant_row(session, study, participant).id)

    def population_seeds(self, study: str) -> dict[str, int]:
        """participant -> :meth:`population_seed` of every participant of ``study`` with one recorded, in one query
        (the experimenter's listing, which ``bot --resume`` checks before it asks for any link)."""
        with self._read() as session:
            study_row = self._study_row(session, study)
            rows = session.execute(
                select(Participant.pseudonym, Event.payload)
                .join(Event, Event.participant_id == Participant.id)
                .where(Participant.study_id == study_row.id, Event.kind == SYNTHETIC_EVENT)
                .order_by(Event.id)
            )
            return first_seeds(rows)

    @staticmethod
    def _recorded_seed(session: Session, participant_id: int) -> int | None:
        """The population seed of the participant's first ``synthetic`` event that holds one (at most one does)."""
        rows = session.execute(
            select(Event.participant_id, Event.payload)
            .where(Event.participant_id == participant_id, Event.kind == SYNTHETIC_EVENT)
            .order_by(Event.id)
        )
        return first_seeds(rows).get(participant_id)

    def _mark_synthetic(self, session: Session, study: str, names: list[str], population_seed: int | None) -> None:
        study_row = self._study_row(session, study)
        query = select(Participant).where(Participant.study_id == study_row.id, Participant.pseudonym.in_(names))
        for row in session.scalars(query).all():
            row.synthetic = True
            if population_seed is not None:
                session.add(_synthetic_event(row.id, {SEED_FIELD: population_seed}))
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


def _check_seed(seed) -> None:
    """A population seed is None (not recorded) or a whole number in 0..2**32-1, as ``bot --seed`` takes."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT):
        raise StoreError(f"a population seed is a whole number in 0..{SEED_LIMIT - 1} or None, got {seed!r}")


def first_seeds(rows) -> dict:
    """participant -> the population seed of its first ``synthetic`` event that holds one, from ``(participant,
    payload)`` rows of such events in event order (a participant none of whose events holds one is left out): the
    store's reads here and the report's from an events table (``analysis.reciprocal_report``)."""
    seeds = {}
    for participant, payload in rows:
        seed = payload.get(SEED_FIELD) if isinstance(payload, dict) else None
        if participant not in seeds and isinstance(seed, int) and not isinstance(seed, bool):
            seeds[participant] = seed
    return seeds


def _synthetic_event(participant_id: int, payload: dict) -> Event:
    return Event(participant_id=participant_id, time=datetime.now(UTC), kind=SYNTHETIC_EVENT, payload=payload)
