"""The people-facing questionnaire steps of a study: consent, demographics and the analysis layer's instruments.

A :class:`Questionnaire` is what a respondent is shown: the items of one instrument of the
analysis layer's item file (``analysis/data/questionnaires.json``: Jian et al.'s trust, raw
NASA-TLX, Godspeed, prior experience), or the study's short demographics form. A post-condition
questionnaire names its condition after a colon (``jian_trust:mindmeld``), as the analysis layer
scores it. A :class:`Respondent` (a person behind the web app's socket, or
:class:`SyntheticRespondent`) answers; :func:`validate` checks every answer (a known item, a
number in the instrument's range, a choice from the list) and :func:`ask` stores the whole
questionnaire in one transaction (``StudyStore.record_survey``), so it is either all there or
not at all, and a resumed participant is not asked again. Scoring stays in
:mod:`mindmeld_lfd.analysis.questionnaires`. ``item_set`` is the analysis layer's instruments
(:func:`~mindmeld_lfd.analysis.questionnaires.load_item_file` of a lab's file; default: the package's).
"""

from __future__ import annotations

import abc
import hashlib
import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from mindmeld_lfd.analysis.questionnaires import instruments, split_instrument
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import EventRecord, StudyStore, SurveyResponse
from mindmeld_lfd.teachers.population import check_seed

DEMOGRAPHICS = "demographics"
"""The study's own form (age and gender, what the MIND MELD study reports of its participants)."""
GENDERS = ("female", "male", "non-binary", "prefer not to say")
CONSENT_TEXT = (
    "You will teach a simulated robot car to drive by correcting it with a steering wheel, gamepad or keyboard, "
    "and answer short questionnaires. The study stores your wheel angles, your answers, your age and gender "
    "under a pseudonym, nothing else. You may stop at any time by closing this page."
)
CONSENT_EVENT = "consent"


@dataclass(frozen=True)
class Item:
    id: str
    text: str
    kind: str = "scale"
    """``scale`` (a number from the questionnaire's min to max), ``number`` or ``choice``."""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Questionnaire:
    """One instrument as a respondent sees it (``instrument``: the name its answers are stored under)."""

    instrument: str
    title: str
    anchors: str
    low: float
    high: float
    step: float
    items: tuple[Item, ...]

    @classmethod
    def from_dict(cls, data: Mapping) -> Questionnaire:
        """The questionnaire a server sent (:meth:`to_dict`): a bot answers what the server asks."""
        items = tuple(
            Item(i["id"], i["text"], i.get("kind", "scale"), i.get("min"), i.get("max"), tuple(i.get("choices", ())))
            for i in data["items"]
        )
        return cls(
            data["instrument"], data["title"], data.get("anchors", ""), data["min"], data["max"], data["step"], items
        )

    def to_dict(self) -> dict:
        return {
            "instrument": self.instrument,
            "title": self.title,
            "anchors": self.anchors,
            "min": self.low,
            "max": self.high,
            "step": self.step,
            "items": [
                {"id": i.id, "text": i.text, "kind": i.kind, "min": i.low, "max": i.high, "choices": list(i.choices)}
                for i in self.items
            ],
        }


def questionnaire(instrument: str, item_set: Mapping | None = None) -> Questionnaire:
    """The questionnaire stored as ``instrument`` (``BASE`` or ``BASE:CONDITION``) from the item set."""
    base, _ = split_instrument(instrument)
    if base == DEMOGRAPHICS:
        return Questionnaire(
            instrument,
            "About you",
            "",
            0,
            0,
            1,
            (
                Item("age", "Your age in years", "number", 18, 99),
                Item("gender", "Your gender", "choice", choices=GENDERS),
            ),
        )
    item_set = instruments() if item_set is None else item_set
    spec = item_set.get(base)
    if spec is None:
        known = ", ".join([DEMOGRAPHICS, *sorted(item_set)])
        raise ConfigError(f"no questionnaire {base!r} in the item file; known: {known}")
    low, high = spec["response"]["min"], spec["response"]["max"]
    step = 5 if high - low >= 50 else 1  # NASA-TLX's 21-point scale (0, 5, ..., 100)
    items = tuple(Item(i["id"], i["text"], "scale", low, high) for i in spec["items"])
    return Questionnaire(instrument, spec["title"], spec["response"].get("anchors", ""), low, high, step, items)


def validate(q: Questionnaire, participant: str, answers: Mapping[str, object]) -> list[SurveyResponse]:
    """The answers as store rows, one per item; ConfigError naming the item when any is missing or not right."""
    if not isinstance(answers, Mapping):
        raise ConfigError(f"{q.instrument}: answers must be an object item -> value, got {type(answers).__name__}")
    known = {i.id for i in q.items}
    extra = sorted(set(answers) - known)
    if extra:
        raise ConfigError(f"{q.instrument}: unknown item(s) {extra}; the items are {sorted(known)}")
    rows = []
    for item in q.items:
        if item.id not in answers:
            raise ConfigError(f"{q.instrument}: item {item.id!r} ({item.text}) is not answered")
        value = answers[item.id]
        if item.kind == "choice":
            if value not in item.choices:
                raise ConfigError(
                    f"{q.instrument}: item {item.id!r} must be one of {list(item.choices)}, got {value!r}"
                )
        else:
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ConfigError(f"{q.instrument}: item {item.id!r} must be a number, got {value!r}")
            low, high = (item.low, item.high) if item.kind == "number" else (q.low, q.high)
            if not low <= value <= high or (item.kind == "scale" and (value - low) % q.step != 0):
                raise ConfigError(
                    f"{q.instrument}: item {item.id!r} must be from {low:g} to {high:g}"
                    + (f" in steps of {q.step:g}" if item.kind == "scale" and q.step != 1 else "")
                    + f", got {value!r}"
                )
            if item.kind == "number" and value != int(value):
                raise ConfigError(f"{q.instrument}: item {item.id!r} must be a whole number, got {value!r}")
            value = int(value) if float(value).is_integer() else float(value)
        rows.append(SurveyResponse(participant, q.instrument, item.id, value))
    return rows


class Respondent(abc.ABC):
    """Answers questionnaires and the consent form (a person behind a socket, or a model)."""

    @abc.abstractmethod
    def consent(self, text: str) -> bool:
        """Whether the participant agrees to ``text``."""

    @abc.abstractmethod
    def answer(self, questionnaire: Questionnaire, problem: str | None = None) -> Mapping[str, object]:
        """The answers item -> value (``problem``: why the previous answers were refused)."""

    def saved(self, questionnaire: Questionnaire) -> None:  # noqa: B027 - optional hook
        """The answers were stored."""


class SyntheticRespondent(Respondent):
    """A synthetic participant's answers: seeded uniform draws over each item's range (no model of attitudes)."""

    def __init__(self, seed: int = 0):
        self.seed = check_seed(seed, "SyntheticRespondent seed")

    @classmethod
    def person(cls, population_seed: int, index: int) -> SyntheticRespondent:
        """The respondent of person ``index`` of the synthetic population ``population_seed`` (a bot's, beside
        ``Population(n, population_seed).teacher(index)``): its seed is drawn from both, so another person or another
        population answers otherwise, and the same pair always answers alike."""
        population_seed = check_seed(population_seed, "the population seed")
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or index < 0:
            raise ConfigError(f"a person's index must be a whole number >= 0, got {index!r}")
        return cls(int(np.random.default_rng([population_seed, 3, int(index)]).integers(2**31)))

    def consent(self, text: str) -> bool:
        return True

    def answer(self, questionnaire: Questionnaire, problem: str | None = None) -> Mapping[str, object]:
        digest = hashlib.sha256(questionnaire.instrument.encode()).digest()
        rng = np.random.default_rng([self.seed, int.from_bytes(digest[:4], "little")])
        out: dict[str, object] = {}
        for item in questionnaire.items:
            if item.kind == "choice":
                out[item.id] = item.choices[int(rng.integers(len(item.choices)))]
            elif item.kind == "number":
                out[item.id] = int(rng.integers(int(item.low), int(item.high) + 1))
            else:
                points = int(round((questionnaire.high - questionnaire.low) / questionnaire.step))
                out[item.id] = questionnaire.low + questionnaire.step * int(rng.integers(points + 1))
        return out


def answered(store: StudyStore, study: str, participant: str) -> set[str]:
    """The instruments this participant has answered (stored as a whole by :func:`ask`)."""
    surveys = store.surveys(study)
    return set(surveys.loc[surveys["participant"] == participant, "instrument"])


MAX_ATTEMPTS = 20
"""Refused answer sets before the session gives up (a person fixes one item at a time; a broken client loops)."""


def ask(
    store: StudyStore,
    study: str,
    participant: str,
    respondent: Respondent,
    instrument: str,
    item_set: Mapping | None = None,
) -> bool:
    """Ask ``instrument`` unless already answered; store the answers in one transaction. True if asked now."""
    if instrument in answered(store, study, participant):
        return False
    q = questionnaire(instrument, item_set)
    problem = None
    for _ in range(MAX_ATTEMPTS):
        try:
            rows = validate(q, participant, respondent.answer(q, problem))
        except ConfigError as error:
            problem = str(error)
            continue
        store.record_survey(study, rows)
        respondent.saved(q)
        return True
    raise ConfigError(f"{participant}: {MAX_ATTEMPTS} answer sets to {instrument} refused; last: {problem}")


def consented(store: StudyStore, study: str, participant: str) -> bool | None:
    """True / False when the participant agreed / declined; None when not asked yet."""
    events = store.events(study)
    mine = events[(events["participant"] == participant) & (events["kind"] == CONSENT_EVENT)]
    if mine.empty:
        return None
    return bool(json.loads(mine.iloc[-1]["payload"]).get("agree"))


def ask_consent(store: StudyStore, study: str, participant: str, respondent: Respondent) -> bool:
    """Ask for consent unless answered (an event with the text's SHA-256); return the answer."""
    before = consented(store, study, participant)
    if before is not None:
        return before
    agree = bool(respondent.consent(CONSENT_TEXT))
    digest = hashlib.sha256(CONSENT_TEXT.encode()).hexdigest()
    store.record_event(
        study, EventRecord(participant, CONSENT_EVENT, datetime.now(UTC), {"agree": agree, "text_sha256": digest})
    )
    return agree
