"""What a running study app holds: its config, the store, the task set, the token registry and live sessions."""

from __future__ import annotations

import asyncio
import itertools
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from mindmeld_lfd.analysis.questionnaires import load_item_file
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study import calibration
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.web.channel import Close, Pacing
from mindmeld_lfd.web.protocol_inputs import PROTOCOLS, StudyOptions, load_inputs
from mindmeld_lfd.web.protocols import make_protocol
from mindmeld_lfd.web.session import ParticipantSession
from mindmeld_lfd.web.tokens import TokenRegistry

MIN_TOKEN_LENGTH = 16


@dataclass(frozen=True)
class ServerConfig:
    """How ``mindmeld-lfd serve`` runs (saved in the study's config is only what shapes the data)."""

    db: str
    experimenter_token: str
    study: str = calibration.DEFAULT_STUDY
    task_seed: int = 0
    """Seed of the calibration task set (``mindmeld-lfd tasks build --seed``)."""
    seed: int = 0
    """The study's seed (every episode's seed)."""
    time_scale: float = 1.0
    countdown: float = 3.0
    stall_timeout: float = 30.0
    rate_limit: float | None = None
    """Socket messages per second a client may send (default: 40 + 2 per tick at the time scale)."""
    cache_dir: str | None = None
    """The label oracle's cache (building the task set)."""
    protocol: str = calibration.PROTOCOL
    """What participants take part in (:data:`mindmeld_lfd.web.protocol_inputs.PROTOCOLS`)."""
    study_options: StudyOptions | None = None
    """The full study's settings (``--protocol mindmeld-study``)."""
    questionnaires: str | None = None
    """A lab's item file (``--questionnaires``): its instruments replace the package's of the same name."""

    def __post_init__(self) -> None:
        if not isinstance(self.experimenter_token, str) or len(self.experimenter_token) < MIN_TOKEN_LENGTH:
            raise ConfigError(
                f"--experimenter-token must be at least {MIN_TOKEN_LENGTH} characters (leave it out to get a random one)"
            )
        self.pacing()  # checks time_scale and countdown
        if self.protocol not in PROTOCOLS:
            raise ConfigError(f"--protocol must be one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")

    def pacing(self) -> Pacing:
        return Pacing(self.time_scale, self.countdown, self.stall_timeout)

    def messages_per_second(self) -> float:
        if self.rate_limit is not None:
            return self.rate_limit
        return 40.0 + 2.0 * self.time_scale / 0.1


REPLACED = Close(4409, "replaced by a newer connection of this participant")
REVOKED = Close(4401, "this link was replaced by a new one; ask the experimenter for the new link")


@dataclass(eq=False)
class Turn:
    """A connection's claim to run its participant's session (:meth:`Hub.acquire`)."""

    participant: str
    number: int
    session: ParticipantSession | None = None
    given_up: bool = False
    """Let go before a session started (replaced meanwhile, or the socket closed)."""
    stopped: bool = False
    """Asked to stop by a newer connection (its socket told 4409)."""

    def busy(self) -> bool:
        """Whether this turn still holds the participant: a session thread runs, or one is about to start."""
        if self.session is None:
            return not self.given_up
        return self.session.thread.is_alive()


class Hub:
    """The live sessions, one per participant: the newest connection wins, and never two run at once.

    A connection takes a turn (:meth:`acquire`): the participant's older connection, if any, is asked to stop
    (its socket is closed with 4409) and the newcomer waits until that session's thread has ended -- it may be
    busy for a while, say training a policy. A still newer connection arriving meanwhile takes the turn from the
    waiting one (4409 too). Only the holder of the latest turn starts a session (:meth:`start`), and only when no
    thread of the participant's runs: at every moment at most one protocol thread per participant.
    """

    POLL = 0.02
    """Wall seconds between looks at an older session's thread while waiting for it to end."""
    TELL_AFTER = 1.0
    """Wall seconds of waiting after which the waiting connection is told why (a replaced session that stops at
    once, the usual case, says nothing)."""

    def __init__(self, wait: float = 60.0):
        self.wait = wait
        """Wall seconds a connection waits for an older session's thread to end before it is told to retry (1013)."""
        self._lock = threading.Lock()
        self.sessions: dict[str, ParticipantSession] = {}
        self._latest: dict[str, int] = {}
        self._holders: dict[str, Turn] = {}
        self._revoked: dict[str, int] = {}
        """participant -> the first turn number after their link was last replaced (older turns came on it)."""
        self._numbers = itertools.count(1)

    def _stop(self, turn: Turn, close: Close = REPLACED) -> None:
        """Ask the session of an older turn to stop (under the lock); one whose thread has ended has closed its
        socket already (every way out of ``ParticipantSession._run`` does)."""
        if turn.session is None or turn.stopped or not turn.busy():
            return
        turn.stopped = True
        turn.session.channel.send(close)
        turn.session.channel.close("replaced by a newer connection" if close is REPLACED else "link revoked")
        if self.sessions.get(turn.participant) is turn.session:
            del self.sessions[turn.participant]

    async def acquire(self, participant: str, on_wait=None) -> Turn | Close:
        """This connection's turn once no older session of ``participant`` runs, or why it gets none: 4409 (a newer
        connection came meanwhile) or 1013 (the older session did not end within :attr:`wait` s: try again).
        ``on_wait()`` (a coroutine function) is awaited once if the connection waits longer than :attr:`TELL_AFTER`."""
        with self._lock:
            number = next(self._numbers)
            self._latest[participant] = number
            holder = self._holders.get(participant)
            if holder is not None:
                self._stop(holder)
        began = time.monotonic()
        end, tell = began + self.wait, began + self.TELL_AFTER
        while True:
            with self._lock:
                if self._latest[participant] != number:
                    return REVOKED if number < self._revoked.get(participant, 0) else REPLACED
                holder = self._holders.get(participant)
                if holder is None or not holder.busy():
                    turn = Turn(participant, number)
                    self._holders[participant] = turn
                    return turn
            now = time.monotonic()
            if now >= end:
                return Close(1013, f"an earlier connection of {participant} is still finishing; try again")
            if on_wait is not None and now >= tell:
                tell = math.inf
                await on_wait()
            await asyncio.sleep(self.POLL)

    def revoke(self, participant: str) -> bool:
        """``participant``'s link was replaced (a new one issued): every connection of theirs open now came with an
        older token, so the running session is stopped (its socket closed with 4401, the trial in progress not
        saved) and a connection waiting for its turn is refused with 4401. Returns whether a session was stopped.
        Call it after the registry knows the new token, so that a connection it lets in meanwhile has that one."""
        with self._lock:
            number = next(self._numbers)
            self._latest[participant] = number  # every turn before this one is over
            self._revoked[participant] = number
            holder = self._holders.get(participant)
            stopped = holder is not None and holder.session is not None and not holder.stopped and holder.busy()
            if holder is not None:
                self._stop(holder, REVOKED)
            return stopped

    def revoke_turn(self, turn: Turn) -> None:
        """``turn`` came with a link that is no longer its participant's (found later: a new link issued by another
        server on the database): its session is stopped as :meth:`revoke` stops one (4401), and only it -- a newer
        connection of the participant may hold the new link."""
        with self._lock:
            self._stop(turn, REVOKED)

    def start(self, turn: Turn, session: ParticipantSession) -> Close | None:
        """Start ``session`` on ``turn`` (None), or say why nothing started: :data:`REVOKED` if the participant's link
        was replaced since the turn was taken (its number is below their revocation), else :data:`REPLACED` (a newer
        connection has taken the turn, or this one's socket closed)."""
        with self._lock:
            if self._latest.get(turn.participant) != turn.number or turn.given_up:
                turn.given_up = True
                return REVOKED if turn.number < self._revoked.get(turn.participant, 0) else REPLACED
            turn.session = session
            self.sessions[turn.participant] = session
            session.start()
        return None

    def release(self, turn: Turn) -> None:
        """The turn's socket is closed: its session stops (its thread ends at the protocol's next step)."""
        if turn.session is not None:
            turn.session.channel.close("disconnected")
        with self._lock:
            if turn.session is None:
                turn.given_up = True
            elif self.sessions.get(turn.participant) is turn.session:
                del self.sessions[turn.participant]

    def live(self) -> dict[str, ParticipantSession]:
        with self._lock:
            return dict(self.sessions)


@dataclass
class AppState:
    config: ServerConfig
    store: StudyStore
    task_set: CalibrationTaskSet
    registry: TokenRegistry
    protocol: object
    item_set: dict | None = None
    """The questionnaires' instruments (``--questionnaires``); None: the package's."""
    hub: Hub = field(default_factory=Hub)
    export_lock: threading.Lock = field(default_factory=threading.Lock)
    """Held while an export is built (one at a time: each takes a process and seconds of CPU)."""

    @property
    def study(self) -> str:
        return self.config.study

    @property
    def seed(self) -> int:
        return self.config.seed

    @property
    def pacing(self) -> Pacing:
        return self.config.pacing()

    @classmethod
    def open(cls, config: ServerConfig, task_set: CalibrationTaskSet | None = None) -> AppState:
        # every setting and file is checked before the store is opened: a mistake leaves no new database behind
        inputs = load_inputs(config.protocol, config.study, config.task_seed, config.seed, config.study_options)
        item_set = None if config.questionnaires is None else load_item_file(config.questionnaires)
        if task_set is None:
            from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set

            task_set = build_task_set(CalibrationConfig(seed=config.task_seed), cache_dir=config.cache_dir)
        elif task_set.config.seed != config.task_seed:
            raise ConfigError(f"the task set was built with seed {task_set.config.seed}, not {config.task_seed}")
        store = StudyStore.create(config.db)
        directory = Path(config.db).parent if "://" not in config.db else Path.cwd()
        directory = directory / f"{config.study}-files"
        protocol = make_protocol(
            config.protocol,
            store,
            config.study,
            task_set,
            config.seed,
            config.study_options,
            directory,
            item_set,
            inputs,
        )
        return cls(config, store, task_set, TokenRegistry(store, config.study), protocol, item_set)
