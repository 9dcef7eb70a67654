"""Every message of the study app as a pydantic model: HTTP requests and responses, and the socket's messages.

A participant's browser (or a bot) sends :data:`ClientMessage` objects as JSON text; anything else
(a wrong type, a missing or extra field, a wheel angle out of ``[-540, 540]`` degrees, NaN or infinity,
more than :data:`MAX_MESSAGE_BYTES`) closes the socket with a reason. The server sends the ``Server*``
messages; their ``type`` field names them.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

from mindmeld_lfd.store.enrolment import SEED_LIMIT

WHEEL_LIMIT = 540.0
MAX_MESSAGE_BYTES = 1024
"""Largest socket message a client may send (a wheel message is about 50 bytes)."""
MAX_BODY_BYTES = 16 * 1024
"""Largest HTTP request body."""
PSEUDONYM_PATTERN = r"^[A-Za-z0-9_-]{1,64}$"
SEED_MAX = SEED_LIMIT - 1
"""The largest population seed (``bot --seed`` takes 0..2**32-1)."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


# ---------------------------------------------------------------- client -> server (socket)
class WheelMessage(Strict):
    """The person's wheel angle now; ``tick`` the last tick shown (None between trials)."""

    type: Literal["wheel"]
    wheel: float = Field(ge=-WHEEL_LIMIT, le=WHEEL_LIMIT)
    tick: int | None = Field(default=None, ge=0, le=100_000)


class StartMessage(Strict):
    """The participant is ready for the trial announced last (it starts after the countdown)."""

    type: Literal["start"]


class AnswersMessage(Strict):
    """The answers to the questionnaire shown (``instrument`` as announced): item id -> number or choice."""

    type: Literal["answers"]
    instrument: str = Field(max_length=64)
    answers: dict[Annotated[str, Field(max_length=32)], int | float | Annotated[str, Field(max_length=32)]] = Field(
        max_length=40
    )


class ConsentMessage(Strict):
    """The participant's answer to the consent form."""

    type: Literal["consent"]
    agree: bool


ClientMessage = Annotated[WheelMessage | StartMessage | AnswersMessage | ConsentMessage, Field(discriminator="type")]
client_message = TypeAdapter(ClientMessage)


# ---------------------------------------------------------------- server -> client (socket)
class Progress(BaseModel):
    done: int
    total: int


class HelloMessage(BaseModel):
    type: Literal["hello"] = "hello"
    participant: str
    study: str
    protocol: str
    progress: Progress
    dt: float
    time_scale: float
    lock_step: bool
    countdown: float
    """Seconds of countdown before each trial (wall seconds: already divided by the time scale)."""


class TrialMessage(BaseModel):
    """The next trial: what the episode is (the teacher interface's Episode) and the scene to draw."""

    type: Literal["trial"] = "trial"
    task: str
    index: int
    total: int
    practice: bool
    mode: str
    dt: float
    steps: int | None
    seed: int
    scene: dict


class CountdownMessage(BaseModel):
    type: Literal["countdown"] = "countdown"
    task: str
    seconds: float


class TickMessage(BaseModel):
    """One tick of the scene (the teacher interface's Observation): answer it with a wheel message."""

    type: Literal["tick"] = "tick"
    tick: int
    time: float
    x: float
    y: float
    heading: float
    speed: float
    wheel: float
    command: float


class TrialEndMessage(BaseModel):
    type: Literal["trial_end"] = "trial_end"
    task: str


class SavedMessage(BaseModel):
    """A trial was committed to the store."""

    type: Literal["saved"] = "saved"
    task: str
    progress: Progress


class SurveyMessage(BaseModel):
    """A questionnaire to fill in (``questionnaire``: :meth:`mindmeld_lfd.study.surveys.Questionnaire.to_dict`);
    ``problem`` says why the previous answers were refused."""

    type: Literal["survey"] = "survey"
    questionnaire: dict
    problem: str | None = None


class SurveySavedMessage(BaseModel):
    type: Literal["survey_saved"] = "survey_saved"
    instrument: str


class ConsentFormMessage(BaseModel):
    type: Literal["consent_form"] = "consent_form"
    text: str


class NoticeMessage(BaseModel):
    """What happens now between trials (``step``: ``training`` while the robot learns)."""

    type: Literal["notice"] = "notice"
    step: str
    text: str


class FeedbackMessage(BaseModel):
    """The robot's feedback after a round (Reciprocal MIND MELD): shown, and spoken when ``speak``."""

    type: Literal["feedback"] = "feedback"
    round: int
    text: str | None
    """None: the robot says nothing (the no-feedback condition)."""
    speak: bool = True


class CompleteMessage(BaseModel):
    type: Literal["complete"] = "complete"
    progress: Progress


# ---------------------------------------------------------------- HTTP
class Health(BaseModel):
    status: Literal["ok"] = "ok"


class CreateParticipants(Strict):
    """Experimenter: make ``count`` new participants (pseudonyms ``p001``, ``p002``, ... continuing the study's)."""

    count: int = Field(ge=1, le=200)
    group: Literal["calibration", "test"] | None = None
    """The MIND MELD study's group (default: ``test``; the calibration protocol has only ``calibration``)."""
    synthetic: bool = False
    """Synthetic teachers (``mindmeld-lfd bot``), not people: stored so, so that their data is never taken for
    people's (the export's ``synthetic`` column, ``report --participants``)."""
    population_seed: int | None = Field(default=None, ge=0, le=SEED_MAX)
    """Only with ``synthetic``: the seed of the bots' synthetic population (``bot --seed``), recorded with each in
    the same transaction (a ``synthetic`` event), so that ``bot --resume`` with another seed is refused."""

    @model_validator(mode="after")
    def _seed_is_a_bots(self):
        return _seed_needs_synthetic(self)


class NewLink(Strict):
    """Experimenter: a new link for a participant (the request's body is optional)."""

    synthetic: bool = False
    """A bot takes the participant over (``mindmeld-lfd bot --resume``): a person who has not begun is first stored
    as a synthetic teacher (``StudyStore.mark_synthetic``); a person who has begun is a 409."""
    population_seed: int | None = Field(default=None, ge=0, le=SEED_MAX)
    """Only with ``synthetic``: the seed of the taking bot's population (``bot --seed``). A participant whose
    recorded seed is another one is a 409 naming it, nothing changed; one with none recorded gets this one recorded,
    in the transaction that makes the link (``StudyStore.hand_to_bot``)."""

    @model_validator(mode="after")
    def _seed_is_a_bots(self):
        return _seed_needs_synthetic(self)


def _seed_needs_synthetic(body):
    if body.population_seed is not None and not body.synthetic:
        raise ValueError('population_seed is the seed of a bot\'s population: it needs "synthetic": true')
    return body


class ParticipantLink(BaseModel):
    participant: str
    token: str
    """The participant's secret; shown once, only its SHA-256 is stored."""
    link: str
    """Path of the participant's page, token included (``/?token=...``)."""


class ParticipantLinks(BaseModel):
    participants: list[ParticipantLink]


class ParticipantProgress(BaseModel):
    participant: str
    group: str
    condition_order: str
    """The stored condition order, comma-separated (``dagger,bc,mindmeld``; the Reciprocal study's one condition,
    ``cooperative``); empty for a participant without one (the calibration group)."""
    synthetic: bool
    """A bot (``mindmeld-lfd bot``), not a person."""
    population_seed: int | None = None
    """A bot's synthetic population seed (``bot --seed``) as the store records it; None: a person, or none recorded."""
    status: str
    done: int
    total: int
    connected: bool
    task: str | None
    tick: int | None


class StudyProgress(BaseModel):
    study: str
    protocol: str
    participants: list[ParticipantProgress]


class StudyInfo(BaseModel):
    study: str
    protocol: str
    task_seed: int
    seed: int
    tasks: list[str]
    dt: float
    time_scale: float
    lock_step: bool
