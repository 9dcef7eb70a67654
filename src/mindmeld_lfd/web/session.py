"""One participant's session: the protocol runs in its own thread and talks to the socket through a channel.

The server is authoritative: the protocol (:func:`mindmeld_lfd.study.calibration.run_calibration`)
steps the trial; :class:`WebTeacher`, an ordinary :class:`~mindmeld_lfd.teachers.interface.Teacher`,
sends each tick's observation to the browser and answers ``act`` with the wheel angle the browser
last sent. Pacing (:class:`Pacing`): a tick lasts ``dt / time_scale`` wall seconds. At time scale 1
(people) the label is the wheel held when the tick's time is up; at any other scale (bots) the
session is lock-step: a tick also waits for the client's answer to that very tick.

If the socket closes, the teacher raises :class:`SessionClosed` inside the protocol, which leaves the
trial in progress unrecorded; the participant's next connection resumes there.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import BaseModel

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study import surveys
from mindmeld_lfd.study.person_study import Declined, Person
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher
from mindmeld_lfd.web.messages import (
    AnswersMessage,
    CompleteMessage,
    ConsentFormMessage,
    ConsentMessage,
    CountdownMessage,
    FeedbackMessage,
    NoticeMessage,
    Progress,
    SavedMessage,
    SurveyMessage,
    SurveySavedMessage,
    TickMessage,
    TrialEndMessage,
    TrialMessage,
    WheelMessage,
)

log = logging.getLogger("mindmeld_lfd.web")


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
        if not self.countdown >= 0:
            raise ConfigError(f"countdown must be >= 0 s, got {self.countdown!r}")
        if not self.stall_timeout > 0:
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
        self.form: str | None = None
        """The form shown now: an instrument, ``consent``, or None."""
        self._reply = None
        self._last: tuple[str, BaseModel] | None = None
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

        The same answers again to the form answered last (a double click, sent before the page took the form
        away) are ignored: they were taken once, and are stored once."""
        shown = "consent" if isinstance(message, ConsentMessage) else message.instrument
        with self._cond:
            if self.form is None or shown != self.form:
                if self._last == (shown, message):
                    return None
                return f"answers to {shown!r}, but the form shown is {self.form!r}"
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

    # -- called from the protocol thread
    def _check(self) -> None:
        if self.closed is not None:
            raise SessionClosed(self.closed)

    def expect_start(self) -> None:
        """A trial is announced now: a start message from here on starts it."""
        with self._cond:
            self._started = False

    def ask(self, form: str, message: BaseModel):
        """Show a form and wait for its answers (no time limit: a person may take minutes)."""
        with self._cond:
            self._check()
            self.form, self._reply = form, None
        self.send(message)
        with self._cond:
            while self._reply is None:
                self._check()
                self._cond.wait(1.0)
            reply, self.form, self._reply = self._reply, None, None
            self._last = (form, reply)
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


class WebTeacher(Teacher):
    """A person (or bot) behind a socket, as a teacher: the protocol cannot tell it from a model."""

    def __init__(self, channel: Channel, pacing: Pacing, position: Callable[[str], tuple[int, int, bool]]):
        self.channel, self.pacing, self.position = channel, pacing, position
        self._episode: Episode | None = None
        self._t0 = 0.0

    def begin_episode(self, episode: Episode) -> None:
        index, total, practice = self.position(episode.name)
        self._episode = episode
        self.channel.show(episode.name, None)
        self.channel.expect_start()
        self.channel.send(
            TrialMessage(
                task=episode.name,
                index=index,
                total=total,
                practice=practice,
                mode=episode.mode,
                dt=episode.dt,
                steps=episode.steps,
                seed=episode.seed,
                scene=episode.scene.to_dict(),
            )
        )
        self.channel.wait_start()
        countdown = self.pacing.wall(self.pacing.countdown)
        self.channel.send(CountdownMessage(task=episode.name, seconds=countdown))
        self.channel.sleep(countdown)
        self._t0 = time.monotonic()

    def act(self, observation: Observation) -> float:
        period = self.pacing.wall(self._episode.dt)
        scheduled = self._t0 + observation.step * period
        if time.monotonic() - scheduled > period:
            self.channel.late_ticks += 1
        self.channel.ticks += 1
        self.channel.show(self._episode.name, observation.step)
        x, y, heading = observation.pose
        self.channel.send(
            TickMessage(
                tick=observation.step,
                time=observation.time,
                x=x,
                y=y,
                heading=heading,
                speed=observation.speed,
                wheel=observation.wheel,
                command=observation.wheel_command,
            )
        )
        return self.channel.answer(observation.step, scheduled + period, self.pacing)

    def end_episode(self) -> None:
        name = self._episode.name if self._episode else ""
        self.channel.show(None, None)
        self.channel.send(TrialEndMessage(task=name))
        self._episode = None


class WebRespondent(surveys.Respondent):
    """A person behind a socket filling in forms: each is a message out and an answer message back."""

    def __init__(self, channel: Channel):
        self.channel = channel

    def consent(self, text: str) -> bool:
        return self.channel.ask("consent", ConsentFormMessage(text=text)).agree

    def answer(self, questionnaire: surveys.Questionnaire, problem: str | None = None):
        message = SurveyMessage(questionnaire=questionnaire.to_dict(), problem=problem)
        return self.channel.ask(questionnaire.instrument, message).answers

    def saved(self, questionnaire: surveys.Questionnaire) -> None:
        self.channel.send(SurveySavedMessage(instrument=questionnaire.instrument))


class ParticipantSession:
    """A participant's live session: the app's protocol in a thread, fed by a socket."""

    def __init__(self, app_state, participant: str, send: Callable[[BaseModel | Close], None]):
        self.state, self.participant = app_state, participant
        self.channel = Channel(send)
        tasks = app_state.task_set.tasks
        index = {t.name: (i, len(tasks), t.practice) for i, t in enumerate(tasks)}

        def position(name: str) -> tuple[int, int, bool]:
            if name in index:
                return index[name]
            done, total, _ = app_state.protocol.progress(participant)
            return done, total, name == "practice_drive"

        self.teacher = WebTeacher(self.channel, app_state.pacing, position)
        self.person = Person(
            self.teacher,
            WebRespondent(self.channel),
            notify=lambda step, text: self.channel.send(NoticeMessage(step=step, text=text)),
            on_trial=self._saved,
            feedback=lambda k, text: self.channel.send(FeedbackMessage(round=k, text=text)),
        )
        self.thread = threading.Thread(target=self._run, name=f"session-{participant}", daemon=True)

    def start(self) -> None:
        self.thread.start()

    def _progress(self) -> Progress:
        done, total, _ = self.state.protocol.progress(self.participant)
        return Progress(done=done, total=total)

    def _saved(self, task: str) -> None:
        self.channel.send(SavedMessage(task=task, progress=self._progress()))

    def _run(self) -> None:
        try:
            self.state.protocol.run(self.participant, self.person)
            self.channel.send(CompleteMessage(progress=self._progress()))
            self.channel.send(Close(1000, "the protocol is complete"))
        except SessionClosed:
            pass
        except Declined:
            self.channel.send(NoticeMessage(step="declined", text="Thank you. You did not consent; nothing more."))
            self.channel.send(Close(1000, "the participant did not consent"))
        except ConfigError as error:  # the study cannot go on yet (say MIND MELD has no calibration group)
            log.warning("session of %s stopped: %s", self.participant, error)
            self.channel.send(NoticeMessage(step="waiting", text=str(error)))
            self.channel.send(Close(1013, str(error)[:120]))
        except Exception as error:  # a bug of ours or a store failure: the participant is told, the log has it
            log.exception("session of %s failed", self.participant)
            self.channel.send(Close(1011, f"server error: {type(error).__name__}"[:120]))
        finally:
            self.channel.close("the protocol ended")
