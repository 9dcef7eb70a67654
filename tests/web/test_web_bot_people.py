"""Which synthetic person a bot is -- the person of its pseudonym's number in the population of ``--seed`` -- and
``mindmeld-lfd bot --resume``: a rerun against the same study adds new people, a fresh store with the same seed gives
the same people (labels and answers), ``--seed`` changes both, and a killed bot's participant is finished by the same
person with no trial twice. In-process servers on 127.0.0.1, lock-step at 1000x."""

import asyncio
import json

import numpy as np
import pytest
from web_helpers import AUTH, EXPERIMENTER, next_message, serving, socket_address

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.surveys import SyntheticRespondent, questionnaire
from mindmeld_lfd.teachers import Population
from mindmeld_lfd.teachers.population import record_teacher
from mindmeld_lfd.web import bot as bot_module
from mindmeld_lfd.web.bot import BotClient, BotResult, Experimenter, bot_person, bot_teachers, bot_truth, person_index

STUDY = "mindmeld-calibration"
FORMS = ("demographics", "jian_trust:dagger", "nasa_tlx:bc")


def _bot(url, task_dir, *options) -> int:
    return main(["bot", "--url", url, "--token", EXPERIMENTER, "--tasks", str(task_dir), "--timeout", "120",
                 *map(str, options)])  # fmt: skip


def _labels(store, participant) -> np.ndarray:
    """Every stored wheel label of ``participant``, in task and tick order."""
    ticks = store.ticks(STUDY, participant=participant).sort_values(["task", "tick"])
    return ticks["label"].to_numpy()


def _expected(seed, participant, task_set) -> np.ndarray:
    """The labels the person of ``participant`` in population ``seed`` gives in one uninterrupted run (episode seed
    0, the server's)."""
    teacher = bot_person(seed, participant, bot_truth(task_set)).teacher
    rows = record_teacher(teacher, participant, list(task_set.tasks), seed=0).sort_values(["task", "step"])
    return rows["label_0"].to_numpy()


def _answers(respondent) -> dict:
    return {form: dict(respondent.answer(questionnaire(form))) for form in FORMS}


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mindmeld-lfd: error: "), err
    return lines[0]


def test_a_bot_is_the_person_of_its_pseudonym_in_the_population_of_its_seed(task_set):
    truth = bot_truth(task_set)
    assert [person_index(name) for name in ("p001", "p004", "p120", "p1000")] == [0, 3, 119, 999]
    for bad in ("p000", "x004", "p", "P004", "p004 ", "p-1", "t001"):
        with pytest.raises(ConfigError, match="a bot takes part as a study app participant"):
            person_index(bad)
    fourth = bot_person(0, "p004", truth)
    assert (fourth.seed, fourth.index) == (0, 3)
    assert fourth.teacher.style == Population(4, seed=0).teacher(3).style
    assert fourth.teacher.seed == Population(9, seed=0).teacher(3).seed  # person i depends on (seed, i) alone
    assert fourth.respondent.seed == SyntheticRespondent.person(0, 3).seed
    assert _answers(fourth.respondent) == _answers(bot_person(0, "p004", truth).respondent)  # the same person
    first, other_seed = bot_person(0, "p001", truth), bot_person(5, "p004", truth)
    for other in (first, other_seed):  # another person, or the same pseudonym of another population
        assert other.teacher.style != fourth.teacher.style
        mine, theirs = _answers(fourth.respondent), _answers(other.respondent)
        assert all(mine[form] != theirs[form] for form in FORMS), (mine, theirs)
    ages = [_answers(bot_person(seed, f"p00{i}", truth).respondent)["demographics"]["age"]
            for seed in (0, 5) for i in (1, 2, 3)]  # fmt: skip
    assert len(set(ages)) >= 5, ages  # the walkthrough's ages 65/58/53 came back with every seed
    assert [t.style for t in bot_teachers(3, 7, task_set)] == [Population(3, seed=7).teacher(i).style for i in range(3)]


def test_a_rerun_adds_new_people_and_a_fresh_store_gives_the_same_people(live_server, task_dir, task_set, tmp_path,
                                                                         capsys):  # fmt: skip
    url, state = live_server
    assert _bot(url, task_dir, "--participants", 1) == 0  # --seed 0, the default
    assert _bot(url, task_dir, "--participants", 1) == 0  # the same command again: p002
    runs = capsys.readouterr().out
    assert runs.count('"complete": 1') == 2 and runs.count('"seed": 0') == 2
    first, second = _labels(state.store, "p001"), _labels(state.store, "p002")
    assert len(first) == len(second) > 1000
    assert np.abs(first - second).max() > 10.0  # another person, not p001's copy
    np.testing.assert_array_equal(first, _expected(0, "p001", task_set))
    np.testing.assert_array_equal(second, _expected(0, "p002", task_set))
    with serving(tmp_path / "fresh.db", task_set) as (fresh_url, fresh):
        assert _bot(fresh_url, task_dir, "--participants", 2, "--seed", 0) == 0
        for participant, labels in (("p001", first), ("p002", second)):  # the same seed and pseudonym: the same
            np.testing.assert_array_equal(_labels(fresh.store, participant), labels)


def test_the_bots_answers_follow_the_seed_and_the_pseudonym(live_server, task_dir, task_set, tmp_path, monkeypatch,
                                                            capsys):  # fmt: skip
    """What each bot of the command is handed (``run_bot`` replaced: nothing drives, every bot says complete): its
    teacher and respondent are the person of its pseudonym in the population of ``--seed``."""
    handed = {}

    async def run_bot(url, participant, token, teacher, *, respondent=None, **options):
        handed.setdefault(participant, []).append((teacher.style, _answers(respondent)))
        return BotResult(participant, complete=True)

    monkeypatch.setattr(bot_module, "run_bot", run_bot)
    url, _ = live_server
    assert _bot(url, task_dir, "--participants", 3) == 0
    assert _bot(url, task_dir, "--participants", 3) == 0  # a rerun: p004..p006
    assert sorted(handed) == ["p001", "p002", "p003", "p004", "p005", "p006"]
    seed0 = {p: handed[p][0] for p in handed}
    with serving(tmp_path / "seed5.db", task_set) as (seed5_url, _):  # the same pseudonyms, --seed 5
        assert _bot(seed5_url, task_dir, "--participants", 3, "--seed", 5) == 0
    seed5 = {p: handed[p][1] for p in ("p001", "p002", "p003")}
    for index, participant in enumerate(sorted(handed)):
        expected = _answers(SyntheticRespondent.person(0, index))
        assert seed0[participant][1] == expected
        assert seed0[participant][0] == Population(6, seed=0).teacher(index).style
    ages = [seed0[p][1]["demographics"]["age"] for p in sorted(seed0)]
    assert ages[:3] != ages[3:] and [seed5[p][1]["demographics"]["age"] for p in sorted(seed5)] != ages[:3]
    for participant in seed5:
        assert all(seed5[participant][1][form] != seed0[participant][1][form] for form in FORMS)
    with serving(tmp_path / "fresh.db", task_set) as (fresh_url, _):
        handed.clear()
        assert _bot(fresh_url, task_dir, "--participants", 6) == 0  # a fresh store, --seed 0: the same six people
        assert {p: handed[p][0] for p in handed} == seed0
    capsys.readouterr()


async def _drive_part(url, token, person, trials, ticks, limit=60_000):
    """Take part as ``person`` until ``trials`` trials are saved and ``ticks`` ticks of the next one are answered,
    then drop the connection (a killed bot): what the server has then."""
    import websockets

    result = BotResult(person.participant)
    client = BotClient(person.teacher, result, person.respondent)
    async with websockets.connect(socket_address(url, token), max_size=1 << 22) as ws:
        client.connected()
        for _ in range(limit):
            message = json.loads(await asyncio.wait_for(ws.recv(), 10.0))
            if result.trials_saved == trials and message["type"] == "tick" and message["tick"] >= ticks:
                return result
            for reply in client.on_message(message):
                await ws.send(reply)
    raise AssertionError(f"{person.participant}: {trials} trials not saved within {limit} messages")


def _link_events(store, study=STUDY) -> int:
    events = store.events(study)
    return int((events["kind"] == "participant_link").sum())


def _synthetic_events(study, store) -> dict:
    """participant -> the payload of its ``synthetic`` event (the test fails if one has two)."""
    events = store.events(study)
    rows = events[events["kind"] == "synthetic"]
    assert rows["participant"].is_unique, rows
    return {p: json.loads(payload) for p, payload in zip(rows["participant"], rows["payload"], strict=True)}


def test_a_killed_bot_is_resumed_by_the_same_person_and_bad_resumes_change_nothing(live_server, task_dir, task_set,
                                                                                    capsys):  # fmt: skip
    url, state = live_server
    experimenter = Experimenter(url, EXPERIMENTER)
    links = experimenter.create_participants(2, population_seed=3)  # as `bot --participants 2 --seed 3` makes them
    experimenter.close()
    assert [state.store.population_seed(STUDY, p) for p in ("p001", "p002")] == [3, 3]
    person = bot_person(3, "p002", bot_truth(task_set))
    cut = asyncio.run(_drive_part(url, links[1]["token"], person, trials=3, ticks=20))
    assert cut.trials_saved == 3 and cut.ticks > 3 * 50
    assert state.store.participant(STUDY, "p002")[1] == "in_progress"
    assert _bot(url, task_dir, "--resume", "p002,p001", "--seed", 3) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["resumed"] and summary["complete"] == 2 and summary["trials_saved"] == 13 + 16
    assert [b["participant"] for b in summary["bots"]] == ["p002", "p001"]
    trials = state.store.trials(STUDY)
    assert trials.groupby("participant").size().to_dict() == {"p001": 16, "p002": 16}
    assert trials.set_index(["participant", "task"]).index.is_unique  # no trial twice
    for participant in ("p001", "p002"):  # the same person's labels as an uninterrupted run's, every tick
        np.testing.assert_array_equal(_labels(state.store, participant), _expected(3, participant, task_set))
    people = state.store.participants(STUDY).set_index("participant")
    assert (people["status"] == "complete").all() and people["synthetic"].all()

    async def old_link():
        import websockets

        async with websockets.connect(socket_address(url, links[1]["token"])) as ws:
            return await next_message(ws)

    assert asyncio.run(old_link())["code"] == 4401  # the killed bot's link was revoked by the resume

    # a person of the experimenter page who has begun, and the refusals: one line, status 2, nothing changed
    (begun,) = state.store.enrol(STUDY, 1, lambda names: state.protocol.add(names, None))
    state.store.begin_participant(STUDY, begun)
    before = (_link_events(state.store), state.store.participants(STUDY).to_dict())
    refused = {
        "p002": "--resume: p002 is complete: nothing to resume; nothing was changed",
        "p002,p001": "--resume: p002, p001 are complete: nothing to resume; nothing was changed",
        "p001,p009,p003": "--resume: p009 is not a participant of study 'mindmeld-calibration'; p003 is a person who "
        "has begun (in_progress); a bot does not take over their data; nothing was changed",  # p001: skipped
        "": "--resume takes 1..400 pseudonyms separated by commas",
        "p001,,p002": "--resume takes 1..400 pseudonyms separated by commas",
        "p1x": "--resume: 'p1x' is not a study app pseudonym",
        "p004,p005,p004": "--resume names p004 more than once",
    }
    for value, said in refused.items():
        assert _bot(url, task_dir, "--resume", value) == 2, value
        assert said in _one_error_line(capsys), value
    assert _bot(url, task_dir, "--resume", "p001", "--participants", 2) == 2
    assert "not both" in _one_error_line(capsys)
    assert _link_events(state.store) == before[0] and state.store.participants(STUDY).to_dict() == before[1]


def test_resume_keeps_each_participants_stored_group_and_takes_over_a_person_not_yet_begun(task_set, task_dir,
                                                                                           tmp_path, monkeypatch,
                                                                                           capsys):  # fmt: skip
    """The MIND MELD study: resumed participants run group by group as stored, the calibration group first (MIND MELD
    is fitted on it); a person of the experimenter page who has not begun is stored as a bot when the bot takes
    them (``run_bots`` replaced: nothing drives)."""
    import httpx

    batches = []

    async def run_bots(url, links, seed, task_set, oracle=None, **options):
        batches.append(([link["participant"] for link in links], seed))
        return [BotResult(link["participant"], complete=True) for link in links]

    monkeypatch.setattr(bot_module, "run_bots", run_bots)
    with serving(tmp_path / "mm.db", task_set, protocol="mindmeld-study", study="mindmeld-study") as (url, state):

        def create(count, group, synthetic):
            body = {"count": count, "group": group, "synthetic": synthetic}
            response = httpx.post(url + "/api/participants", json=body, headers=AUTH, trust_env=False)
            assert response.status_code == 201, response.text

        create(1, "test", True)  # p001
        create(1, "calibration", True)  # p002
        create(1, "calibration", False)  # p003: a person, not begun
        assert _bot(url, task_dir, "--protocol", "mindmeld-study", "--resume", "p001,p002,p003", "--seed", 4) == 0
        capsys.readouterr()
        assert batches == [(["p002", "p003"], 4), (["p001"], 4)]
        people = state.store.participants("mindmeld-study").set_index("participant")
        assert people["synthetic"].to_dict() == {"p001": True, "p002": True, "p003": True}
        assert people["group"].to_dict() == {"p001": "test", "p002": "calibration", "p003": "calibration"}
        # p001, p002: bots created without a seed (as before seeds were recorded), resumed: --seed 4 recorded now;
        # p003 taken over: stored as a bot with --seed 4, one event each
        assert _synthetic_events("mindmeld-study", state.store) == {p: {"population_seed": 4} for p in people.index}
        assert {p: state.store.population_seed("mindmeld-study", p) for p in people.index} == dict.fromkeys(
            people.index, 4
        )
        # the link API itself: a person who has begun is a 409 and keeps their link; a flag not a boolean a 422
        create(1, "test", False)  # p004
        state.store.begin_participant("mindmeld-study", "p004")
        post = lambda body: httpx.post(url + "/api/participants/p004/link", json=body, headers=AUTH, trust_env=False)  # noqa: E731
        assert post({"synthetic": True}).status_code == 409 and post({"synthetic": "yes"}).status_code == 422
        assert not state.store.participants("mindmeld-study").set_index("participant").loc["p004", "synthetic"]
        assert _bot(url, task_dir, "--protocol", "mindmeld-study", "--resume", "p001",
                    "--calibration-participants", 2) == 2  # fmt: skip
        assert "--resume keeps each one's stored group" in _one_error_line(capsys)
    capsys.readouterr()


def test_resume_with_another_seed_than_the_recorded_one_is_refused_and_changes_nothing(live_server, task_dir,
                                                                                     monkeypatch, capsys):  # fmt: skip
    """The store records each bot's population seed (``bot --seed``); ``bot --resume`` with another one is one line,
    status 2, naming the participant and its seed, and nothing in the store changes; with the recorded seed (or
    none recorded) it runs, recording the seed of a person it takes over (``run_bots`` replaced: nothing drives)."""
    import httpx

    batches = []

    async def run_bots(url, links, seed, task_set, oracle=None, **options):
        batches.append(([link["participant"] for link in links], seed))
        return [BotResult(link["participant"], complete=False) for link in links]  # left as killed bots leave them

    monkeypatch.setattr(bot_module, "run_bots", run_bots)
    url, state = live_server
    store = state.store
    assert _bot(url, task_dir, "--participants", 2, "--seed", 3) == 1  # p001, p002 (not complete: nothing drove)
    assert _bot(url, task_dir, "--participants", 1, "--seed", 4) == 1  # p003
    (person,) = store.enrol(STUDY, 1, lambda names: state.protocol.add(names, None))  # p004: the page's, not begun
    capsys.readouterr()
    assert _synthetic_events(STUDY, store) == {"p001": {"population_seed": 3}, "p002": {"population_seed": 3},
                                               "p003": {"population_seed": 4}}  # fmt: skip
    assert [store.population_seed(STUDY, p) for p in ("p001", "p002", "p003", person)] == [3, 3, 4, None]

    def snapshot():
        return store.events(STUDY).to_dict(), store.participants(STUDY).to_dict(), _link_events(store)

    before = snapshot()
    assert before[2] == 3 and batches == [(["p001", "p002"], 3), (["p003"], 4)]
    # every participant is checked against the listing's recorded seeds before any link is asked for
    assert _bot(url, task_dir, "--resume", "p004,p002,p001", "--seed", 5) == 2
    line = _one_error_line(capsys)
    assert line == ("mindmeld-lfd: error: --resume: p002, p001 are bots of population seed 3, not 5 (rerun with "
                    "--seed 3); nothing was changed")  # fmt: skip
    assert snapshot() == before and len(batches) == 2  # the same events, links, participants; no bot ran
    assert not store.participants(STUDY).set_index("participant").loc[person, "synthetic"]  # still a person
    assert _bot(url, task_dir, "--resume", "p001,p003", "--seed", 3) == 2  # p001 is right, p003 is not: no link
    assert "p003 is the bot of population seed 4, not 3 (rerun with --seed 4); nothing was changed" in _one_error_line(
        capsys
    )
    assert snapshot() == before and len(batches) == 2

    # the recorded seed: runs; the person taken over gets --seed 3 recorded, in the take-over
    assert _bot(url, task_dir, "--resume", "p004,p002,p001", "--seed", 3) == 1
    capsys.readouterr()
    assert batches[2] == (["p004", "p002", "p001"], 3) and _link_events(store) == before[2] + 3
    assert store.participants(STUDY).set_index("participant").loc[person, "synthetic"]
    assert _synthetic_events(STUDY, store) == {**{p: {"population_seed": 3} for p in ("p001", "p002", person)},
                                               "p003": {"population_seed": 4}}  # fmt: skip
    assert _bot(url, task_dir, "--resume", person, "--seed", 0) == 2  # now a bot of seed 3
    assert "p004 is the bot of population seed 3, not 0 (rerun with --seed 3)" in _one_error_line(capsys)
    # a complete one among them (a cut-off run's printed line names every bot it made): skipped, said, the rest run
    store.begin_participant(STUDY, "p001")
    store.mark_complete(STUDY, "p001")
    links = _link_events(store)
    assert _bot(url, task_dir, "--resume", "p001,p002", "--seed", 3) == 1  # (run_bots leaves p002 not complete)
    assert "mindmeld-lfd: --resume: p001 already complete, skipped" in capsys.readouterr().err.splitlines()
    assert batches[-1] == (["p002"], 3) and _link_events(store) == links + 1  # a new link for p002 only

    # the API: the link refused (409, no link), a seed without "synthetic" or out of range a 422 naming it
    post = lambda path, body: httpx.post(url + path, json=body, headers=AUTH, trust_env=False)  # noqa: E731
    links = _link_events(store)
    refused = post("/api/participants/p003/link", {"synthetic": True, "population_seed": 3})
    assert refused.status_code == 409 and "population seed 4, not 3" in refused.json()["detail"]
    for body in ({"population_seed": 4}, {"synthetic": False, "population_seed": 4}):
        for path in ("/api/participants/p003/link", "/api/participants"):
            response = post(path, {**body, "count": 1} if path == "/api/participants" else body)
            assert response.status_code == 422, (path, response.text)
            (problem,) = response.json()["detail"]
            assert problem == {"loc": ["body"], "msg": "Value error, population_seed is the seed of a bot's population: "
                               'it needs "synthetic": true'}  # fmt: skip
    for seed in (-1, 2**32, True, "4", 4.0):
        for path in ("/api/participants/p003/link", "/api/participants"):
            body = {"synthetic": True, "population_seed": seed, **({"count": 1} if path == "/api/participants" else {})}
            response = post(path, body)
            assert response.status_code == 422 and response.json()["detail"][0]["loc"] == ["body", "population_seed"]
    assert _link_events(store) == links and len(store.participants(STUDY)) == 4  # nothing made
    made = post("/api/participants", {"count": 1, "synthetic": True, "population_seed": 2**32 - 1})
    assert made.status_code == 201 and store.population_seed(STUDY, "p005") == 2**32 - 1
    assert post("/api/participants/p003/link", {"synthetic": True, "population_seed": 4}).status_code == 200
    assert _link_events(store) == links + 2  # p005's link and p003's new one


def test_bot_takes_the_servers_protocol_unless_told_and_refuses_another(tmp_path, task_set, task_dir, monkeypatch,
                                                                        capsys):  # fmt: skip
    """Without ``--protocol`` the bots take part in what the server runs (a MIND MELD study: 2 calibration bots by
    default, then the test bots); a ``--protocol`` the server does not run, or ``--calibration-participants``
    outside the MIND MELD study, is one line, status 2, and nobody is created (``run_bots`` replaced)."""
    batches = []

    async def run_bots(url, links, seed, task_set, oracle=None, **options):
        batches.append([link["participant"] for link in links])
        return [BotResult(link["participant"], complete=True) for link in links]

    monkeypatch.setattr(bot_module, "run_bots", run_bots)
    with serving(tmp_path / "mm.db", task_set, protocol="mindmeld-study", study="mindmeld-study") as (url, state):
        assert _bot(url, task_dir, "--protocol", "mindmeld-calibration", "--participants", 1) == 2
        assert _one_error_line(capsys).endswith("the server runs --protocol mindmeld-study, not mindmeld-calibration")
        assert state.store.participants("mindmeld-study").empty and batches == []
        assert _bot(url, task_dir, "--participants", 1) == 0  # the server's protocol: 2 calibration bots, then 1 test
        said = capsys.readouterr().err.splitlines()  # first, before any bot runs: what to --resume if cut off
        assert said[0] == (
            f"mindmeld-lfd: bots p001, p002, p003 (population seed 0); if this run is cut off, "
            f"`mindmeld-lfd bot --url {url} --token T --tasks {task_dir} --resume p001,p002,p003 --seed 0` finishes "
            "them (those already complete are skipped)"
        )
        assert batches == [["p001", "p002"], ["p003"]]
        groups = state.store.participants("mindmeld-study").set_index("participant")["group"].to_dict()
        assert groups == {"p001": "calibration", "p002": "calibration", "p003": "test"}
    with serving(tmp_path / "cal.db", task_set) as (url, state):  # the calibration protocol
        assert _bot(url, task_dir, "--participants", 1, "--calibration-participants", 1) == 2
        assert _one_error_line(capsys).endswith("--calibration-participants is for --protocol mindmeld-study, not "
                                                "mindmeld-calibration")  # fmt: skip
        assert state.store.participants(STUDY).empty


def test_bot_refuses_a_server_protocol_it_does_not_know(live_server, task_dir, monkeypatch, capsys):
    """A newer server's protocol: these bots would not know its steps, so nobody is created."""
    url, state = live_server
    study = bot_module.Experimenter.study
    monkeypatch.setattr(bot_module.Experimenter, "study", lambda self: {**study(self), "protocol": "new-study"})
    assert _bot(url, task_dir, "--participants", 1) == 2
    assert "the server runs --protocol new-study, which this bot cannot take part in" in _one_error_line(capsys)
    assert state.store.participants(STUDY).empty
