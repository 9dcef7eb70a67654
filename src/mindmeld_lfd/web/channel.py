"""What the socket and a participant's protocol thread share (:class:`Channel`), and how fast they go (:class:`Pacing`).

The socket's reader hands the channel each wheel angle, trial start and form answer; the protocol thread waits on
it for a trial's start, a tick's label and a form's answers, and gets :class:`SessionClosed` once the socket is
gone. Pacing and lock-step: :mod:`mindmeld_lfd.web.session`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import BaseModel

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.web.messages import AnswersMessage, ConsentMessage, WheelMessage


class SessionClosed(Exception):
    """The participant's connection is gone (or was replaced); the protocol stops where it is."""


@dataclass(frozen=True)
class Pacing:
    """How fast a session runs: ``time_scale`` x real time; lock-step whenever it is not real time."""

    time_scale: float = 1.0
    countdown: float = 3.0
    """Simulated seconds of countdown before each trial."""
    stall_timeout: float = 30.0
    """Wall seconds a lock-step tick waits for the client's answer before the session is closed."""

    def __post_init__(self) -> None:
        if not (self.time_scale > 0 and self.time_scale <= 10_000):
            raise ConfigError(f"--time-scale must be in (0, 10000], got {self.time_scale!r}")
        if not (self.countdown >= 0 and math.isfinite(self.countdown)):
            raise ConfigError(f"--countdown must be a finite number of seconds >= 0, got {self.countdown!r}")
        if not (self.stall_timeout > 0 and math.isfinite(self.stall_timeout)):
            raise ConfigError(f"stall timeout must be > 0 s, got {self.stall_timeout!r}")

    @property
    def lock_step(self) -> bool:
        return self.time_scale != 1.0

    def wall(self, seconds: float) -> float:
        return seconds / self.time_scale


@dataclass(frozen=True)
class Close:
    """Ask the socket's writer to close the connection with this code and reason."""

    code: int
    reason: str


class Channel:
    """What the socket and the protocol thread share: the latest wheel angle, the tick shown, start and close."""

    def __init__(self, send: Callable[[BaseModel | Close], None]):
        self.send = send
        self._cond = threading.Condition()
        self.wheel = 0.0
        self.answered = -1
        self.tick: int | None = None
        self.task: str | None = None
        self._started = False
        self.closed: str | None = None
        self.late_ticks = 0
        self.ticks = 0
        self.form: tuple[type[BaseModel], str] | None = None
        """The form shown now: the message type that answers it and its name (an instrument, ``consent``), or
        None."""
        self._reply = None
        self._last: tuple[tuple[type[BaseModel], str], BaseModel] | None = None
        """The last form answered and its answers (a repeat of them is ignored: a double click)."""

    # -- called from the socket (event-loop thread)
    def on_wheel(self, message: WheelMessage) -> str | None:
        """Take a wheel message; return why it breaks the protocol, or None."""
        with self._cond:
            if message.tick is not None and self.tick is not None:
                # an answer to a tick not yet shown is a client out of step; a late one is just the wheel now
                if message.tick > self.tick:
                    return f"wheel message for tick {message.tick}, but the tick shown is {self.tick}"
                if message.tick == self.tick:
                    self.answered = message.tick
            self.wheel = message.wheel
            self._cond.notify_all()
        return None

    def on_form(self, message: AnswersMessage | ConsentMessage) -> str | None:
        """Take the answers to the form shown; return why they break the protocol, or None.

        A form is answered by its own message type: the consent form by a consent message, a questionnaire by
        an answers message naming it (an answers message "for consent" is a client out of step, not a consent).
        The same answers again to the form answered last (a double click, sent before the page took the form
        away) are ignored: they were taken once, and are stored once."""
        key = form_key(message)
        with self._cond:
            if key != self.form:
                if self._last == (key, message):
                    return None
                return f"{_sent(key)}, but the form shown is {_shown(self.form)}"
            self._reply = message
            self._cond.notify_all()
        return None

    def on_start(self) -> None:
        with self._cond:
            self._started = True
            self._cond.notify_all()

    def close(self, reason: str) -> None:
        with self._cond:
            if self.closed is None:
                self.closed = reason
            self._cond.notify_all()

    # -- called from any thread
    def shown(self) -> tuple[str | None, int | None]:
        """The task and tick shown now, read together under the channel's lock (never one trial's task with
        another's tick)."""
        with self._cond:
            return self.task, self.tick

    # -- called from the protocol thread
    def _check(self) -> None:
        if self.closed is not None:
            raise SessionClosed(self.closed)

    def expect_start(self) -> None:
        """A trial is announced now: a start message from here on starts it."""
        with self._cond:
            self._started = False

    def ask(self, reply_type: type[AnswersMessage] | type[ConsentMessage], form: str, message: BaseModel):
        """Show a form and wait for its answers, a ``reply_type`` message (no time limit: a person may take
        minutes)."""
        key = (reply_type, form)
        with self._cond:
            self._check()
            self.form, self._reply = key, None
        self.send(message)
        with self._cond:
            while self._reply is None:
                self._check()
                self._cond.wait(1.0)
            reply, self.form, self._reply = self._reply, None, None
            self._last = (key, reply)
        return reply

    def wait_start(self) -> None:
        with self._cond:
            while not self._started:
                self._check()
                self._cond.wait(1.0)

    def sleep(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        with self._cond:
            while (left := end - time.monotonic()) > 0:
                self._check()
                self._cond.wait(left)
            self._check()

    def show(self, task: str | None, tick: int | None) -> None:
        with self._cond:
            self._check()
            self.task, self.tick = task, tick
            if tick is None:
                self.answered = -1  # a new trial: its ticks are answered afresh

    def answer(self, tick: int, deadline: float, pacing: Pacing) -> float:
        """The wheel angle that labels ``tick``: at its deadline, and (lock-step) once the client answered it."""
        stall = deadline + pacing.stall_timeout
        with self._cond:
            while True:
                self._check()
                now = time.monotonic()
                answered = not pacing.lock_step or self.answered >= tick
                if answered and now >= deadline:
                    return self.wheel
                if now >= stall:
                    self.closed = f"no answer to tick {tick} within {pacing.stall_timeout:g} s"
                    self.send(Close(1008, self.closed))
                    self._check()
                self._cond.wait(max(1e-4, (deadline if answered else stall) - now))


def form_key(message: AnswersMessage | ConsentMessage) -> tuple[type[BaseModel], str]:
    """The form a client message answers: (its message type, the form's name)."""
    if isinstance(message, ConsentMessage):
        return ConsentMessage, "consent"
    return AnswersMessage, message.instrument


def _sent(key: tuple[type[BaseModel], str]) -> str:
    """What a client's form message is, as a close reason says it."""
    return "a consent answer" if key[0] is ConsentMessage else f"answers to {key[1]!r}"


def _shown(key: tuple[type[BaseModel], str] | None) -> str:
    """The form shown, as a close reason names it."""
    if key is None:
        return "none"
    return "the consent form" if key[0] is ConsentMessage else repr(key[1])
