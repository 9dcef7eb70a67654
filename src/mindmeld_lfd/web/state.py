"""What a running study app holds: its config, the store, the task set, the token registry and live sessions."""

from __future__ import annotations

import asyncio
import threading
from dataclasses import dataclass, field
from pathlib import Path

from mindmeld_lfd.analysis.questionnaires import load_item_file
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study import calibration
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.web.protocols import PROTOCOLS, StudyOptions, load_inputs, make_protocol
from mindmeld_lfd.web.session import Close, Pacing, ParticipantSession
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
    """What participants take part in (:data:`mindmeld_lfd.web.protocols.PROTOCOLS`)."""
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


class Hub:
    """The live sessions, one per participant: a newer connection replaces the older one."""

    def __init__(self):
        self._lock = threading.Lock()
        self.sessions: dict[str, ParticipantSession] = {}

    async def open(self, state: AppState, participant: str, send) -> ParticipantSession:
        with self._lock:
            old = self.sessions.pop(participant, None)
        if old is not None:
            old.channel.send(Close(4409, "replaced by a newer connection of this participant"))
            old.channel.close("replaced by a newer connection")
            await asyncio.get_running_loop().run_in_executor(None, old.thread.join, 60.0)
        session = ParticipantSession(state, participant, send)
        with self._lock:
            self.sessions[participant] = session
        session.start()
        return session

    def release(self, session: ParticipantSession) -> None:
        session.channel.close("disconnected")
        with self._lock:
            if self.sessions.get(session.participant) is session:
                del self.sessions[session.participant]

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
    enrolment: threading.Lock = field(default_factory=threading.Lock)
    """Held while participants are named and added (two requests at once must not pick the same names)."""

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
