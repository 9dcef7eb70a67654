"""One participant's session: the protocol runs in its own thread and talks to the socket through a channel.

The server is authoritative: the protocol (:func:`mindmeld_lfd.study.calibration.run_calibration`)
steps the trial; :class:`WebTeacher`, an ordinary :class:`~mindmeld_lfd.teachers.interface.Teacher`,
sends each tick's observation to the browser and answers ``act`` with the wheel angle the browser
last sent. Pacing (:class:`~mindmeld_lfd.web.channel.Pacing`): a tick lasts ``dt / time_scale`` wall
seconds. At time scale 1 (people) the label is the wheel held when the tick's time is up; at any other
scale (bots) the session is lock-step: a tick also waits for the client's answer to that very tick.

If the socket closes, the teacher raises :class:`~mindmeld_lfd.web.channel.SessionClosed` inside the
protocol, which leaves the trial in progress unrecorded; the participant's next connection resumes there.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from pydantic import BaseModel

from mindmeld_lfd.errors import ConfigError, RecordError, SchemaVersionError, StoreError
from mindmeld_lfd.store import ParticipantBusyError
from mindmeld_lfd.study import surveys
from mindmeld_lfd.study.person_study import Declined, Person
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher
from mindmeld_lfd.web.channel import Channel, Close, Pacing, SessionClosed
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
)
from mindmeld_lfd.web.protocols import NotReady

log = logging.getLogger("mindmeld_lfd.web")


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
        return self.channel.ask(ConsentMessage, "consent", ConsentFormMessage(text=text)).agree

    def answer(self, questionnaire: surveys.Questionnaire, problem: str | None = None):
        message = SurveyMessage(questionnaire=questionnaire.to_dict(), problem=problem)
        return self.channel.ask(AnswersMessage, questionnaire.instrument, message).answers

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
        except Exception as error:  # each kind is told apart in _stopped
            self._stopped(error)
        finally:
            self.channel.close("the protocol ended")

    def _stopped(self, error: Exception) -> None:
        """Close the session the protocol stopped with ``error``: a reason the participant may read (no field of
        ours, no traceback), a log line for the experimenter; a traceback only for an error of ours."""
        who = f"session of {self.participant} stopped"
        if _database_busy(error):
            log.warning("%s: the study database %s is locked by another process (a write waited for it in vain); "
                        "the participant's page retries", who, self.state.config.db)  # fmt: skip
            self._close(1013, BUSY)
        elif isinstance(error, NotReady):  # the study cannot go on yet (MIND MELD has no calibration group)
            log.warning("%s: %s", who, error)
            self.channel.send(NoticeMessage(step="waiting", text=error.page))
            self._close(1013, error.page)
        elif isinstance(error, ParticipantBusyError):
            # the participant's record is not as this session left it: another process (a second server on the
            # same database) runs or ran them; nothing of this session is marked complete
            log.warning("%s: the store refused it (another server on %s?): %s", who, self.state.config.db, error)
            self._close(1013, ELSEWHERE)
        elif isinstance(error, StoreError) and not isinstance(error, RecordError | SchemaVersionError):
            # another refusal of the store (a stored record the protocol cannot replay, say): not the participant's
            # doing; the log says which, the page retries
            log.warning("%s: the store refused it: %s", who, error)
            self._close(1013, STOPPED)
        elif isinstance(error, ConfigError):  # a setting the server's start checks let through
            log.warning("%s: %s", who, error)
            self._close(1013, STOPPED)
        else:  # a bug of ours or a store failure: the participant is told, the log has it
            log.error("session of %s failed", self.participant, exc_info=error)
            self._close(1011, f"server error: {type(error).__name__}")

    def _close(self, code: int, reason: str) -> None:
        self.channel.send(Close(code, reason[:120]))


BUSY = "the study's database is busy; try again in a moment"
ELSEWHERE = "this participant's session is running elsewhere (another server?); try again later"
STOPPED = "the study cannot go on now; the experimenter's server log says why"


def _database_busy(error: BaseException | None) -> bool:
    """Whether ``error`` (or an error it was raised from) is SQLite's "database is locked" (another process held
    the write lock longer than the store's busy timeout) or PostgreSQL's lock timeout. Other database errors (a
    missing table, a full disk) are not."""
    import sqlite3

    from sqlalchemy.exc import OperationalError

    for _ in range(10):  # a chain of causes, bounded
        if error is None:
            return False
        if isinstance(error, OperationalError):
            error = error.orig
        if isinstance(error, sqlite3.Error):
            name = getattr(error, "sqlite_errorname", "")
            if name.startswith(("SQLITE_BUSY", "SQLITE_LOCKED")) or (not name and "database is locked" in str(error)):
                return True
        elif (getattr(error, "sqlstate", None) or getattr(error, "pgcode", None)) == "55P03":  # lock_not_available
            return True
        error = error.__cause__ or error.__context__
    return False
