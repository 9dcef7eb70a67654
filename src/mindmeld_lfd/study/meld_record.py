"""Which MIND MELD model a study is served with, whichever server fitted it: one record in the store's event log.

The study app fits MIND MELD once per study (``serve --protocol mindmeld-study``), but several servers may share the
study's database (two ``serve`` on one SQLite file, one per site on PostgreSQL), each with its own ``STUDY-files``
folder. The first server to fit (or be given, ``--meld-model``) a model records it -- the SHA-256 of its saved files
(:func:`~mindmeld_lfd.meld.model_files.model_identity`), whom it was fitted on, where its files are -- in one write
transaction that reads the records first (:func:`record_model`): the first record wins, and every server then serves
that model or none (:func:`~mindmeld_lfd.web.protocols.StudyProtocol`). The record is a ``meld_model`` event (events
belong to a participant: it is logged on the first participant it was fitted on, else on the study's first
participant; events survive a reset and are exported).
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import EventRecord, StudyStore

MODEL_EVENT = "meld_model"


@dataclass(frozen=True)
class ModelRecord:
    """The model a study is served with: its files' identity (file name -> SHA-256), the participants it was fitted
    on (none for a given model: another study's), the bots among them, the folder it was fitted in or given from
    (``--meld-model``), the host of the server that recorded it, and when."""

    identity: dict
    participants: tuple[str, ...]
    bots: tuple[str, ...]
    folder: str
    given: bool
    host: str
    time: datetime

    @property
    def digest(self) -> str:
        """The first 12 hex digits of its ``weights.pt``'s SHA-256 (``sha256sum weights.pt`` shows them)."""
        return str(self.identity.get("weights.pt", ""))[:12]

    def describe(self) -> str:
        """The record in a few words: when, on whom, where, which weights."""
        who = f"given as --meld-model {self.folder}" if self.given else f"fitted on {', '.join(self.participants)}"
        where = "" if self.given else f" in {self.host}:{self.folder}"
        return f"{self.time:%Y-%m-%d %H:%M} UTC, {who}{where}, weights.pt SHA-256 {self.digest}..."

    def payload(self) -> dict:
        return {
            "model_sha256": dict(self.identity),
            "participants": list(self.participants),
            "bots": list(self.bots),
            "folder": self.folder,
            "given": self.given,
            "host": self.host,
        }


def recorded_model(store: StudyStore, study: str) -> ModelRecord | None:
    """The study's model record, the first one written (None: no server has fitted or been given one yet)."""
    events = store.events(study)
    events = events[events["kind"] == MODEL_EVENT].sort_values("time", kind="stable")
    if events.empty:
        return None
    first = events.iloc[0]
    payload = json.loads(first["payload"])
    return ModelRecord(
        identity=dict(payload["model_sha256"]),
        participants=tuple(payload.get("participants", ())),
        bots=tuple(payload.get("bots", ())),
        folder=str(payload.get("folder", "")),
        given=bool(payload.get("given", False)),
        host=str(payload.get("host", "")),
        time=first["time"].to_pydatetime(),
    )


def record_model(
    store: StudyStore, study: str, identity: dict, participants, bots, folder: Path, *, given: bool
) -> ModelRecord:
    """Record the model whose files have ``identity`` as the study's, unless a record is there already; return the
    study's record (this one, or the one that was first: compare its identity), in one write transaction."""
    with store.study_transaction(study):
        first = recorded_model(store, study)
        if first is not None:
            return first
        participants = sorted(participants)
        holder = participants[0] if participants else min(store.participants(study)["participant"], default=None)
        if holder is None:
            raise StoreError(f"study {study!r} has no participant yet to log its MIND MELD model's record on")
        record = ModelRecord(
            identity=dict(identity),
            participants=tuple(participants),
            bots=tuple(sorted(bots)),
            folder=str(Path(folder).resolve()),
            given=given,
            host=socket.gethostname(),
            time=datetime.now(UTC),
        )
        store.record_event(study, EventRecord(holder, MODEL_EVENT, record.time, record.payload()))
        return record
