"""Participant tokens: unguessable secrets in the participant's link; the store keeps only their SHA-256.

A token is 32 random bytes (``secrets.token_urlsafe``). Issuing one logs a ``participant_link`` event
with the token's hash in the participant's history (events survive a reset and are exported). A
participant's latest link event holds their only valid token, whichever server on the database wrote
it: issuing a new link for a participant revokes the old one on every server.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
from datetime import UTC, datetime

from mindmeld_lfd.store import EventRecord, StudyStore

LINK_EVENT = "participant_link"
LINK_FIELD = "token_sha256"
"""The payload field of a link event that holds the token's SHA-256 (hex)."""


def new_token() -> str:
    return secrets.token_urlsafe(32)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def same_secret(given: str | None, expected: str) -> bool:
    """Constant-time comparison of a presented secret with the expected one."""
    return given is not None and hmac.compare_digest(given.encode("utf-8"), expected.encode("utf-8"))


class TokenRegistry:
    """Which participant a token belongs to: the one whose latest ``participant_link`` event holds its hash, read
    from the store each time a token is presented, so a link issued or replaced by another server on the database
    counts here at once.

    A presented token costs one query (the participant's latest link, :meth:`StudyStore.latest_event`) when its
    hash is in memory, and one more (:meth:`StudyStore.event_participants`, whose link it is) the first time it is
    seen; memory holds only the participant of each token hash met, never whether it is still valid."""

    def __init__(self, store: StudyStore, study: str):
        self.store, self.study = store, study
        self._lock = threading.Lock()
        self._owners: dict[str, str] = {}
        """token hash -> its participant (one hash per participant: the latest one met)."""
        self._hashes: dict[str, str] = {}
        """participant -> the token hash of theirs in :attr:`_owners`."""

    def _remember(self, participant: str, digest: str) -> None:
        """Under the lock: ``digest`` is ``participant``'s token hash now (their earlier one is forgotten)."""
        old = self._hashes.get(participant)
        if old is not None and old != digest:
            self._owners.pop(old, None)
        self._owners[digest] = participant
        self._hashes[participant] = digest

    def _forget(self, digest: str) -> None:
        """Under the lock: ``digest`` is no participant's token."""
        participant = self._owners.pop(digest, None)
        if participant is not None and self._hashes.get(participant) == digest:
            del self._hashes[participant]

    def issue(self, participant: str) -> str:
        """A new token for ``participant`` (its earlier one stops working, on every server on the database)."""
        token = new_token()
        digest = token_hash(token)
        self.store.record_event(
            self.study,
            EventRecord(participant, LINK_EVENT, datetime.now(UTC), {LINK_FIELD: digest}),
        )
        with self._lock:
            self._remember(participant, digest)
        return token

    def participant(self, token: str | None) -> str | None:
        """The participant of ``token``, or None for an unknown, revoked or malformed token (asks the store)."""
        if not token or len(token) > 128:
            return None
        digest = token_hash(token)
        with self._lock:
            participant = self._owners.get(digest)
        if participant is None:  # a token first seen here: issued by another server, or by none
            owners = self.store.event_participants(self.study, LINK_EVENT, LINK_FIELD, digest)
            if len(owners) != 1:
                return None
            participant = owners[0]
        latest = self.store.latest_event(self.study, participant, LINK_EVENT)
        valid = latest is not None and same_secret(digest, str(latest.payload.get(LINK_FIELD, "")))
        with self._lock:
            if valid:
                self._remember(participant, digest)
            else:
                self._forget(digest)
        return participant if valid else None
