"""Bots: synthetic teachers that take part in a running study over the same socket a browser uses.

A bot is a :class:`~mindmeld_lfd.teachers.synthetic.SyntheticTeacher` on the client side of the
socket: each ``trial`` message becomes ``begin_episode``, each ``tick`` an ``act`` whose answer is sent
back as the wheel angle, each ``trial_end`` ``end_episode``. Its privileged channel to the optimal
labels is the task set it builds (or loads) itself, never the server. When the connection drops
(the server restarted), it reconnects with the same token and the server resumes it at its first
unfinished task; the same episode gives the same labels, so a resumed bot records what an
uninterrupted one would have.

**Which person a bot is.** The bot that takes part as participant ``pNNN`` is person ``NNN - 1`` of the synthetic
population ``--seed`` (:func:`bot_person`): its teacher is ``Population(NNN, seed).teacher(NNN - 1)`` and its
respondent ``SyntheticRespondent.person(seed, NNN - 1)``. So a second run against the same study (new pseudonyms)
adds new people, the same seed and pseudonym on a fresh store are the same person, and a participant resumed by
``bot --resume`` is driven by the person it had. The store records the seed with each bot (created with
``"population_seed"``, or taken over with it: a ``synthetic`` event), and the server refuses a resume with another
one (``StudyStore.mark_synthetic``), so a bot's labels never mix two people.
"""

from __future__ import annotations

import asyncio
import json
import re
import time
from dataclasses import dataclass, field

import httpx

from mindmeld_lfd.errors import ConfigError, MindMeldError
from mindmeld_lfd.sim.scene import Scene
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher

EXAMPLE_URL = "http://127.0.0.1:8000"

PROTOCOLS = ("mindmeld-calibration", "mindmeld-study", "reciprocal-study")
"""What a bot can take part in."""


@dataclass
class BotResult:
    participant: str
    complete: bool = False
    connections: int = 0
    trials_saved: int = 0
    surveys: int = 0
    feedback: list = field(default_factory=list)
    """The robot's feedback heard after each round (Reciprocal; None = silence)."""
    ticks: int = 0
    closes: list[tuple[int, str]] = field(default_factory=list)
    gave_up: str | None = None
    """Why the bot stopped before the protocol was complete (None: it completed, or ran out of --timeout)."""

    def progress(self) -> tuple[int, int, int]:
        """What a connection can move on: ticks answered, trials saved, forms answered."""
        return self.ticks, self.trials_saved, self.surveys


def socket_url(url: str, token: str) -> str:
    base = url.rstrip("/")
    if base.startswith("https://"):
        base = "wss://" + base[len("https://") :]
    elif base.startswith("http://"):
        base = "ws://" + base[len("http://") :]
    else:
        raise ConfigError(f"--url must start with http:// or https://, got {url!r}")
    return f"{base}/ws?token={token}"


class Experimenter:
    """The experimenter API of a running server, with its token: the bots' client (the participants it creates are
    stored as synthetic teachers)."""

    def __init__(self, url: str, token: str, timeout: float = 30.0):
        socket_url(url, "")  # the scheme is checked before anything is sent
        self.url = url.rstrip("/")
        self.client = httpx.Client(
            base_url=self.url, headers={"Authorization": f"Bearer {token}"}, timeout=timeout, trust_env=False
        )

    def _request(self, method: str, path: str, expect: tuple[str, ...] = (), **options) -> dict:
        """The JSON answer of ``method path``; a refused or failed request is one readable error naming the
        address and what the server said (:class:`~mindmeld_lfd.errors.ConfigError` for a 4xx); ``expect``: the
        keys the answer must have."""
        where = f"{method} {self.url}{path}"
        try:
            response = self.client.request(method, path, **options)
        except httpx.TransportError as error:
            raise ConfigError(f"no study app answers at {self.url}: {error}") from None
        if response.status_code == 401:
            raise ConfigError(f"{self.url} refused the experimenter token (--token)")
        said = f"{response.status_code} {response.reason_phrase}".strip() + _detail(response)
        if response.is_redirect:
            moved = response.headers.get("location", "elsewhere")
            raise ConfigError(f"{where} redirects to {moved}; give the study app's own address as --url")
        if response.status_code in (404, 405):
            raise ConfigError(f"{where} was refused: {said}; is --url the study app's address, e.g. {EXAMPLE_URL}?")
        if 400 <= response.status_code < 500:
            raise ConfigError(f"{where} was refused: {said}")
        if not response.is_success:
            raise MindMeldError(f"{where} failed on the server: {said} (the server's log says why)")
        try:
            answer = response.json()
        except ValueError:
            answer = None
        if not isinstance(answer, dict) or not set(expect) <= set(answer):
            raise ConfigError(f"{where} did not answer like a study app; is --url its address, e.g. {EXAMPLE_URL}?")
        return answer

    def study(self) -> dict:
        return self._request("GET", "/api/study", expect=("study", "protocol", "task_seed", "tasks"))

    def progress(self) -> dict:
        return self._request("GET", "/api/participants", expect=("participants",))

    def create_participants(
        self, count: int, group: str | None = None, *, synthetic: bool = True, population_seed: int | None = None
    ) -> list[dict]:
        """``count`` new participants (``group``: the MIND MELD study's), stored as synthetic teachers: this is the
        bots' client, so the participants it makes are bots unless ``synthetic=False``. ``population_seed``: the
        bots' ``--seed``, recorded with them (``bot --resume`` with another one is then refused)."""
        body = {"count": count} if group is None else {"count": count, "group": group}
        if synthetic:  # a server without the flag refuses it (422): better than storing bots as people
            body["synthetic"] = True
            if population_seed is not None:
                body["population_seed"] = int(population_seed)
        elif population_seed is not None:
            raise ConfigError("a population seed is a bot's: create_participants(..., synthetic=True)")
        return self._request("POST", "/api/participants", expect=("participants",), json=body)["participants"]

    def new_link(self, participant: str, *, synthetic: bool = False, population_seed: int | None = None) -> dict:
        """A new link for ``participant`` (its old token stops working); ``synthetic``: a bot takes it over, so a
        person who has not begun (created on the experimenter page) is stored as a bot first, in the transaction
        that makes the link. ``population_seed``: the bot's ``--seed``; the server refuses (a ConfigError naming the
        seed, nothing changed) a participant recorded with another one, and records it where none is."""
        path = f"/api/participants/{participant}/link"
        if synthetic:
            body = {"synthetic": True}
            if population_seed is not None:
                body["population_seed"] = int(population_seed)
            return self._request("POST", path, expect=("participant", "token"), json=body)
        if population_seed is not None:
            raise ConfigError("a population seed is a bot's: new_link(..., synthetic=True)")
        return self._request(
            "POST", path, expect=("participant", "token"), content=b"", headers={"Content-Length": "0"}
        )

    def close(self) -> None:
        self.client.close()


def _detail(response: httpx.Response, limit: int = 200) -> str:
    """`` (what the server said)``: its JSON ``detail``, else the start of its text, on one line; "" if nothing."""
    try:
        text = response.json().get("detail", "")
    except (ValueError, AttributeError):
        text = response.text
    text = " ".join(str(text).split())
    if text.lower() == response.reason_phrase.lower():  # FastAPI's 404: {"detail": "Not Found"}
        return ""
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f" ({text})" if text else ""


class BotClient:
    """The client side of the participant socket for one synthetic teacher: a message in, the replies out."""

    def __init__(self, teacher: Teacher, result: BotResult, respondent=None):
        from mindmeld_lfd.study.surveys import SyntheticRespondent

        self.teacher, self.result = teacher, result
        self.respondent = respondent if respondent is not None else SyntheticRespondent(0)
        self.episode_open = False

    def connected(self) -> None:
        """A new connection: the server will announce the trial to (re)start."""
        self.result.connections += 1
        if self.episode_open:
            self.teacher.end_episode()
            self.episode_open = False

    def on_message(self, message: dict) -> list[str]:
        kind = message.get("type")
        if kind == "trial":
            if self.episode_open:
                self.teacher.end_episode()
            self.teacher.begin_episode(
                Episode(
                    name=message["task"],
                    scene=Scene.from_dict(message["scene"]),
                    dt=message["dt"],
                    mode=message["mode"],
                    steps=message["steps"],
                    seed=message["seed"],
                )
            )
            self.episode_open = True
            return ['{"type": "start"}']
        if kind == "tick":
            wheel = self.teacher.act(
                Observation(
                    step=message["tick"],
                    time=message["time"],
                    pose=(message["x"], message["y"], message["heading"]),
                    speed=message["speed"],
                    wheel=message["wheel"],
                    wheel_command=message["command"],
                )
            )
            self.result.ticks += 1
            return [json.dumps({"type": "wheel", "wheel": float(wheel), "tick": message["tick"]})]
        if kind == "trial_end":
            self.teacher.end_episode()
            self.episode_open = False
        elif kind == "consent_form":
            return [json.dumps({"type": "consent", "agree": bool(self.respondent.consent(message["text"]))})]
        elif kind == "survey":
            from mindmeld_lfd.study.surveys import Questionnaire

            q = Questionnaire.from_dict(message["questionnaire"])  # the server's item set, whatever its file
            answers = self.respondent.answer(q, message.get("problem"))
            self.result.surveys += 1
            return [json.dumps({"type": "answers", "instrument": q.instrument, "answers": dict(answers)})]
        elif kind == "feedback":
            self.result.feedback.append(message["text"])
        elif kind == "saved":
            self.result.trials_saved += 1
        elif kind == "complete":
            self.result.complete = True
        return []


async def run_bot(
    url: str,
    participant: str,
    token: str,
    teacher: Teacher,
    *,
    respondent=None,
    reconnect_for: float = 60.0,
    deadline: float | None = None,
) -> BotResult:
    """Take part as ``participant`` until the protocol is complete; reconnect while the connections make progress
    (ticks answered, trials saved, forms answered), and give up after ``reconnect_for`` s of connections without
    any (the server down, or closing the session again and again, say with 1013), saying why in ``gave_up``."""
    import websockets

    result = BotResult(participant)
    client = BotClient(teacher, result, respondent)
    target = socket_url(url, token)
    stalled_since: float | None = None  # when the connections stopped making progress
    while not result.complete:
        if deadline is not None and time.monotonic() > deadline:
            break
        before = result.progress()
        try:
            async with websockets.connect(target, max_size=1 << 22, open_timeout=10) as ws:
                client.connected()
                async for text in ws:
                    for reply in client.on_message(json.loads(text)):
                        await ws.send(reply)
            code, reason = ws.close_code, ws.close_reason
        except (TimeoutError, OSError, websockets.ConnectionClosed, websockets.InvalidHandshake) as error:
            said = getattr(error, "rcvd", None)  # the server's close frame, if one came: its code and reason
            code, reason = (said.code, said.reason or type(error).__name__) if said else (None, type(error).__name__)
        if code is not None:
            result.closes.append((code, reason or ""))
        if result.complete:
            break
        if code == 4401:
            raise ConfigError(f"the server refused the token of participant {participant!r}: {reason}")
        now = time.monotonic()
        if result.progress() != before:
            stalled_since = None
        elif stalled_since is None:
            stalled_since = now
        if stalled_since is not None and now - stalled_since > reconnect_for:
            last = f"the last close: {code} {reason!r}" if code is not None else f"the last error: {reason}"
            result.gave_up = f"no progress in {now - stalled_since:.0f} s of reconnecting (--reconnect-for); {last}"
            break
        await asyncio.sleep(0.2)
    return result


PSEUDONYM = re.compile(r"p([0-9]{1,6})")
"""The study app's pseudonyms (``p001``, ...; ``StudyStore.enrol``): ``p`` and the participant's number."""


def person_index(participant: str) -> int:
    """The index in the synthetic population of the person who takes part as ``participant``: its pseudonym's number
    less one (``p004`` -> 3); a ConfigError for a name the study app does not give (``p`` and a number from 1)."""
    match = PSEUDONYM.fullmatch(participant) if isinstance(participant, str) else None
    if match is None or int(match.group(1)) < 1:
        raise ConfigError(f"a bot takes part as a study app participant p001, p002, ..., not {participant!r}")
    return int(match.group(1)) - 1


@dataclass(frozen=True)
class BotPerson:
    """Who a bot is: the synthetic person of ``participant`` (:func:`person_index`) in the population of ``seed``,
    as a teacher (its labels) and a respondent (its forms)."""

    participant: str
    seed: int
    index: int
    teacher: Teacher
    respondent: object
    """A :class:`~mindmeld_lfd.study.surveys.SyntheticRespondent`."""


def bot_truth(task_set, oracle=None):
    """What the bots know: the task set's optimal labels (and, for live drives, ``oracle``: a label oracle, or a
    function scene -> oracle)."""
    from mindmeld_lfd.teachers import Truth

    return Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks}, oracle=oracle)


def bot_person(seed: int, participant: str, truth) -> BotPerson:
    """The synthetic person who takes part as ``participant`` with population ``seed``: person ``person_index`` of
    ``Population(.., seed)``, its teacher knowing ``truth`` and its respondent ``SyntheticRespondent.person``."""
    from mindmeld_lfd.study.surveys import SyntheticRespondent
    from mindmeld_lfd.teachers import Population

    index = person_index(participant)
    teacher = Population(index + 1, seed=seed).teacher(index, truth)  # person i depends on (seed, i) alone
    return BotPerson(participant, int(seed), index, teacher, SyntheticRespondent.person(seed, index))


def bot_people(seed: int, participants: list[str], task_set, oracle=None) -> list[BotPerson]:
    """The synthetic person of each participant (:func:`bot_person`), knowing the task set's optimal labels."""
    truth = bot_truth(task_set, oracle)
    return [bot_person(seed, participant, truth) for participant in participants]


def bot_teachers(n: int, seed: int, task_set, oracle=None) -> list[Teacher]:
    """The teachers of the bots of participants ``p001``..``pN`` with population ``seed`` (:func:`bot_person`): the
    first ``n`` people of ``Population(n, seed)``, each knowing the task set's optimal labels (and ``oracle``)."""
    from mindmeld_lfd.teachers.population import participant_name

    names = [participant_name(i) for i in range(n)]
    return [person.teacher for person in bot_people(seed, names, task_set, oracle)]


def scene_oracles():
    """scene -> its label oracle, built once per scene (a bot's privileged channel in live drives)."""
    from mindmeld_lfd.expert.oracle import LabelOracle

    cache: dict[str, object] = {}

    def oracle_for(scene: Scene):
        if scene.name not in cache:
            cache[scene.name] = LabelOracle(scene)
        return cache[scene.name]

    return oracle_for


async def run_bots(url: str, links: list[dict], seed: int, task_set, oracle=None, **options) -> list[BotResult]:
    """Every bot at once, one socket each: the bot of each link (``participant``, ``token``) is the synthetic person
    of that participant in the population ``seed`` (:func:`bot_person`), its teacher and its respondent."""
    people = bot_people(seed, [link["participant"] for link in links], task_set, oracle)
    return list(
        await asyncio.gather(
            *(
                run_bot(
                    url, link["participant"], link["token"], person.teacher, respondent=person.respondent, **options
                )
                for link, person in zip(links, people, strict=True)
            )
        )
    )
