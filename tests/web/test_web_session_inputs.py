"""What a session does with inputs it cannot take: a message of the wrong type for the form shown, a database
held locked by another program, a participant running elsewhere -- each a close code and a readable reason,
never a 1011 with a traceback for the participant's mistake or another program's."""

import json
import logging

from web_helpers import AUTH

from mindmeld_lfd.web.protocol_inputs import StudyOptions

STUDY = "mindmeld-study"
TINY = StudyOptions(iterations=1, policy_epochs=1, policy_min_updates=10, meld_epochs=2, time_limit=3.0,
                    practice_seconds=2.0)  # fmt: skip


def _study_client(make_client, tmp_path, name):
    (tmp_path / name).mkdir()
    return make_client(db=str(tmp_path / name / "study.db"), protocol=STUDY, study=STUDY, study_options=TINY)


def _create(client, count, group):
    response = client.post("/api/participants", json={"count": count, "group": group}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()["participants"]


def _until(ws, kind, limit=2000):
    for _ in range(limit):
        message = ws.receive()
        if message["type"] == "websocket.close":
            raise AssertionError(f"closed {message['code']} {message.get('reason')!r} before a {kind!r} message")
        if (data := json.loads(message["text"]))["type"] == kind:
            return data
    raise AssertionError(f"no {kind!r} message in {limit}")


def _close(ws, limit=2000) -> dict:
    for _ in range(limit):
        message = ws.receive()
        if message["type"] == "websocket.close":
            return message
    raise AssertionError(f"no close in {limit} messages")


def test_a_form_answered_by_the_wrong_message_type_is_a_protocol_violation(make_client, tmp_path, caplog):
    """An answers message "for consent" at the consent form, and a consent message at a questionnaire, are
    1008 naming both forms (not 1011, no traceback); nothing is stored and the form is asked again on
    reconnect."""
    client = _study_client(make_client, tmp_path, "wrong")
    token = _create(client, 1, "calibration")[0]["token"]
    store = client.app.state.study.store
    caplog.set_level(logging.INFO, logger="mindmeld_lfd.web")
    with client.websocket_connect(f"/ws?token={token}") as ws:
        _until(ws, "consent_form")
        ws.send_json({"type": "answers", "instrument": "consent", "answers": {}})
        close = _close(ws)
    assert close["code"] == 1008, close
    assert close["reason"] == "answers to 'consent', but the form shown is the consent form"
    with client.websocket_connect(f"/ws?token={token}") as ws:
        _until(ws, "consent_form")  # asked again: nothing was taken
        ws.send_json({"type": "answers", "instrument": "consent", "answers": {"agree": 1}})
        assert _close(ws)["code"] == 1008
    assert store.events(STUDY)["kind"].tolist().count("consent") == 0
    with client.websocket_connect(f"/ws?token={token}") as ws:
        _until(ws, "consent_form")
        ws.send_json({"type": "consent", "agree": True})
        assert _until(ws, "survey")["questionnaire"]["instrument"] == "demographics"
        ws.send_json({"type": "consent", "agree": False})  # not a repeat of the answer taken: a wrong type
        ws.send_json({"type": "consent", "agree": True})  # never reached: the socket is closed at the first
        close = _close(ws)
    assert close["code"] == 1008 and close["reason"] == "a consent answer, but the form shown is 'demographics'"
    assert store.events(STUDY)["kind"].tolist().count("consent") == 1 and store.surveys(STUDY).empty
    assert not [r for r in caplog.records if r.exc_info], "a client's wrong message logged a traceback"


# ---------------------------------------------------------------- 2: numbers checked at start; a bot that gets nowhere
def test_serve_refuses_a_number_out_of_range_at_start_naming_the_option(task_dir, tmp_path, monkeypatch, capsys):
    """inf, NaN and out-of-range values of every numeric option: status 2, one line naming the option and what
    is right, no database (infinity once reached every participant as a 1013 naming LearnerConfig.time_limit)."""
    from web_helpers import serve_in_process

    db = tmp_path / "n" / "study.db"
    cases = (
        (("--protocol", STUDY, "--practice-seconds", "inf"), "--practice-seconds inf: give a finite number of seconds > 0"),
        (("--protocol", STUDY, "--practice-seconds", "nan"), "--practice-seconds nan: give a finite number"),
        (("--protocol", STUDY, "--practice-seconds", 0), "--practice-seconds 0: give a finite number of seconds > 0"),
        (("--protocol", STUDY, "--time-limit", "inf"), "--time-limit inf: give a finite number of seconds > 0"),
        (("--protocol", STUDY, "--iterations", 0), "--iterations 0: give an integer >= 1"),
        (("--protocol", STUDY, "--meld-epochs", -3), "--meld-epochs -3: give an integer >= 1"),
        (("--time-scale", "nan"), "--time-scale nan: give a finite number in (0, 10000]"),
        (("--time-scale", "inf"), "--time-scale inf: give a finite number in (0, 10000]"),
        (("--countdown", "inf"), "--countdown inf: give a finite number of seconds in [0, 600]"),
        (("--countdown", -1), "--countdown -1: give a finite number of seconds in [0, 600]"),
    )  # fmt: skip
    for options, named in cases:
        status, served = serve_in_process(monkeypatch, *options, "--db", db, "--tasks", task_dir)
        err = capsys.readouterr().err
        assert status == 2 and served == [], (options, err)
        assert err.count("\n") == 1 and f"mindmeld-lfd: error: {named}" in err, (options, err)
        assert not db.parent.exists()


def test_the_drives_configs_are_built_when_the_app_is_made(make_client, tmp_path):
    """The app itself (not only the command line) builds the learner configs of the rounds and the free practice
    drive before it serves anyone: an infinite practice drive is refused there, naming the option."""
    import dataclasses

    import pytest

    from mindmeld_lfd.errors import ConfigError

    (tmp_path / "inf").mkdir()
    for field, option in (("practice_seconds", "--practice-seconds inf"), ("time_limit", "--time-limit inf")):
        options = dataclasses.replace(TINY, **{field: float("inf")})
        with pytest.raises(ConfigError, match=f"^{option}: give a finite number of seconds > 0"):
            make_client(db=str(tmp_path / "inf" / "study.db"), protocol=STUDY, study=STUDY, study_options=options)
    assert not (tmp_path / "inf" / "study.db").exists()


def _always_not_ready(state, monkeypatch):
    from mindmeld_lfd.web.protocols import NotReady

    def run(participant, person):
        raise NotReady("MIND MELD is fitted on the calibration group, which has 0 complete participant(s)")

    monkeypatch.setattr(state.protocol, "run", run)


def test_a_bot_gives_up_after_reconnect_for_seconds_of_closes_without_progress(live_server, task_set, monkeypatch):
    """A server that closes every session with 1013 at once: the bot reconnects for --reconnect-for (1 s) and gives
    up, saying why, long before its deadline (20 s); it used to count each connection as progress."""
    import asyncio
    import time

    from mindmeld_lfd.web.bot import bot_teachers, run_bot

    url, state = live_server
    _always_not_ready(state, monkeypatch)
    link = _create_live(url, 1)[0]
    started = time.monotonic()
    result = asyncio.run(run_bot(url, link["participant"], link["token"], bot_teachers(1, 0, task_set)[0],
                                 reconnect_for=1.0, deadline=started + 20.0))  # fmt: skip
    elapsed = time.monotonic() - started
    assert not result.complete and 1.0 < elapsed < 5.0, elapsed
    assert result.connections >= 3 and {code for code, _ in result.closes} == {1013}
    assert result.gave_up.startswith(
        "no progress in 1 s of reconnecting (--reconnect-for); the last close: 1013 "
        "'MIND MELD is fitted on the calibration group"
    )  # the server's reason


def test_the_bot_command_exits_non_zero_with_one_line_when_its_bots_give_up(live_server, task_dir, monkeypatch,
                                                                               capsys):  # fmt: skip
    import time

    from web_helpers import EXPERIMENTER

    from mindmeld_lfd.cli import main

    url, state = live_server
    _always_not_ready(state, monkeypatch)
    started = time.monotonic()
    status = main(["bot", "--url", url, "--participants", "2", "--token", EXPERIMENTER, "--tasks", str(task_dir),
                   "--reconnect-for", "1", "--timeout", "30"])  # fmt: skip
    elapsed = time.monotonic() - started
    out, err = capsys.readouterr()
    assert status == 1 and elapsed < 10.0, elapsed
    assert json.loads(out)["complete"] == 0
    announced, *lines = err.splitlines()  # first the bots and their --resume line, then why each gave up
    assert announced.startswith("mindmeld-lfd: bots p001, p002 (population seed 0); if this run is cut off"), err
    assert len(lines) == 2 and all(line.startswith("mindmeld-lfd: bot p00") for line in lines), err
    assert all(" gave up: no progress in 1 s of reconnecting" in line and "1013" in line for line in lines)


def _create_live(url, count):
    import httpx

    response = httpx.post(url + "/api/participants", json={"count": count}, headers=AUTH, trust_env=False)
    assert response.status_code == 201, response.text
    return response.json()["participants"]


# ---------------------------------------------------------------- 3: the database locked by another program
def test_a_database_locked_by_another_program_closes_1013_and_the_trial_is_redone(make_client, tmp_path, task_set,
                                                                                 monkeypatch, caplog):  # fmt: skip
    """Another program holds SQLite's write lock while task_01 is saved (the store's busy timeout cut to 0.3 s):
    the session is closed 1013 "try again" with one log line naming the file, no traceback; released, the
    participant's next connection redoes task_01, saved once."""
    import functools
    import sqlite3

    from web_helpers import create, run_over_socket

    from mindmeld_lfd.store import engine, store
    from mindmeld_lfd.web.bot import BotClient, BotResult
    from mindmeld_lfd.web.session import BUSY

    monkeypatch.setattr(store, "make_engine", functools.partial(engine.make_engine, busy_timeout_s=0.3))
    db = tmp_path / "locked.db"
    client = make_client(db=str(db))
    link = create(client)[0]
    caplog.set_level(logging.INFO, logger="mindmeld_lfd.web")
    other = sqlite3.connect(db, timeout=5.0, isolation_level=None)  # the other program
    teacher = _calibration_teacher(task_set)
    result = BotResult("p001")
    bot = BotClient(teacher, result)
    with client.websocket_connect(f"/ws?token={link['token']}") as ws:
        bot.connected()
        for _ in range(5000):
            message = ws.receive()
            if message["type"] == "websocket.close":
                break
            data = json.loads(message["text"])
            if data["type"] == "tick" and data["tick"] == 0:
                other.execute("BEGIN IMMEDIATE")  # held from task_01's first tick until after the close
            for reply in bot.on_message(data):
                ws.send_text(reply)
    other.execute("ROLLBACK")
    other.close()
    assert message["code"] == 1013 and message["reason"] == BUSY, message
    assert result.trials_saved == 0 and result.ticks == task_set.tasks[0].rollout.length
    study = client.app.state.study
    assert study.store.trials("mindmeld-calibration").empty
    told = [r for r in caplog.records if r.name == "mindmeld_lfd.web" and r.levelno >= logging.WARNING]
    assert len(told) == 1 and not told[0].exc_info, [r.getMessage() for r in told]
    assert f"the study database {db} is locked by another process" in told[0].getMessage()
    first = task_set.tasks[0].rollout.length
    result, close = run_over_socket(client, link["token"], _calibration_teacher(task_set), stop_after_ticks=first + 1)
    assert close is None and result.trials_saved == 1  # task_01 redone and saved, once
    assert study.store.trials("mindmeld-calibration")["task"].tolist() == ["task_01"]


def test_only_a_busy_or_locked_database_counts_as_busy():
    """Other database errors (a missing table, a disk I/O error) stay server errors; a busy one wrapped by the
    store (a StoreError raised from it) is still busy."""
    import sqlite3

    from sqlalchemy.exc import OperationalError

    from mindmeld_lfd.errors import StoreError
    from mindmeld_lfd.web.session import _database_busy

    def real(sql):
        holder = sqlite3.connect(":memory:")
        try:
            holder.execute(sql)
        except sqlite3.OperationalError as error:
            return OperationalError(sql, {}, error)
        raise AssertionError(f"{sql} did not fail")

    missing = real("SELECT * FROM nowhere")
    assert not _database_busy(missing) and not _database_busy(ValueError("database is locked?"))
    busy = sqlite3.OperationalError("database is locked")
    busy.sqlite_errorname = "SQLITE_BUSY"
    wrapped = OperationalError("INSERT", {}, busy)
    assert _database_busy(wrapped)
    try:
        try:
            raise wrapped
        except OperationalError as error:
            raise StoreError("cannot write the trial") from error
    except StoreError as store_error:
        assert _database_busy(store_error)


def _calibration_teacher(task_set, index=0, seed=7):
    from mindmeld_lfd.teachers import Population, Truth

    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    return Population(index + 1, seed=seed).teacher(index, truth)


# ---------------------------------------------------------------- 4: the participant running elsewhere
def test_a_participant_begun_or_completed_by_another_server_is_closed_1013_never_complete(make_client, tmp_path,
                                                                                         task_set, monkeypatch,
                                                                                         caplog):  # fmt: skip
    """A second server on the same database begins the participant between this session's read ("pending") and
    its begin: 1013 "running elsewhere", no complete message, the participant not marked complete, no trial, no
    traceback. And when the other server completes them during this session's last task, the mark_complete it
    refuses is the same 1013, not a 1011 with a traceback."""
    from web_helpers import create, run_over_socket

    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.web.session import ELSEWHERE

    db = tmp_path / "two.db"
    client = make_client(db=str(db))
    first, second = create(client, 2)
    study = client.app.state.study
    other = StudyStore.open(db)  # the other server's store
    caplog.set_level(logging.INFO, logger="mindmeld_lfd.web")
    begin = study.store.begin_participant

    def raced_begin(name, participant, **options):
        other.begin_participant(name, participant)  # the other server was quicker
        return begin(name, participant, **options)

    monkeypatch.setattr(study.store, "begin_participant", raced_begin)
    result, close = run_over_socket(client, first["token"], _calibration_teacher(task_set))
    assert close["code"] == 1013 and close["reason"] == ELSEWHERE, close
    assert not result.complete and result.ticks == 0
    assert study.store.participant("mindmeld-calibration", "p001")[1] == "in_progress"
    assert study.store.trials("mindmeld-calibration").empty
    monkeypatch.setattr(study.store, "begin_participant", begin)

    mark_complete = study.store.mark_complete

    def completed_elsewhere(name, participant):
        other.mark_complete(name, participant)  # the other server finished them first
        return mark_complete(name, participant)

    monkeypatch.setattr(study.store, "mark_complete", completed_elsewhere)
    result, close = run_over_socket(client, second["token"], _calibration_teacher(task_set, 1))
    assert close["code"] == 1013 and close["reason"] == ELSEWHERE, close
    assert not result.complete and result.trials_saved == 16
    other.close()
    told = [r for r in caplog.records if r.name == "mindmeld_lfd.web" and r.levelno >= logging.WARNING]
    assert len(told) == 2 and not any(r.exc_info for r in told), [r.getMessage() for r in told]
    assert all("the store refused it (another server on" in r.getMessage() for r in told)


# ---------------------------------------------------------------- 5: a restart with other settings
def test_a_restart_with_other_settings_names_each_that_differs_on_one_line(task_dir, task_set, tmp_path, monkeypatch,
                                                                           capsys):  # fmt: skip
    """--iterations 2 and --practice-seconds 3 on a study started with 1 and 2: status 2, one short line naming
    each setting with both values. A study stored before practice_seconds was in its config ran with 60 s: it
    restarts with the default and is refused another length."""
    from web_helpers import serve_in_process

    from mindmeld_lfd.store import StudyRecord, StudyStore
    from mindmeld_lfd.study import person_study

    db = tmp_path / "restart" / "study.db"
    start = ("--protocol", STUDY, "--db", db, "--tasks", task_dir, "--iterations", 1, "--practice-seconds", 2)
    status, served = serve_in_process(monkeypatch, *start)
    assert status == 0 and len(served) == 1
    assert served[0].state.study.store.study(STUDY).config["practice_seconds"] == 2.0
    capsys.readouterr()
    status, _ = serve_in_process(monkeypatch, *start[:-4], "--iterations", 2, "--practice-seconds", 3)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and len(err) < 400, err
    assert "differs in: iterations (stored 1, given 2), practice_seconds (stored 2.0, given 3.0));" in err
    status, served = serve_in_process(monkeypatch, *start)  # the same settings: resumed
    assert status == 0 and len(served) == 1

    old = tmp_path / "old" / "study.db"
    store = StudyStore.create(old)
    config = StudyOptions().study_config(STUDY, 0, 0)
    store.add_study(StudyRecord(STUDY, "mindmeld", person_study.study_config_for_store(config, task_set), 0))
    store.close()
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--db", old, "--tasks", task_dir)
    assert status == 0 and "practice_seconds" not in served[0].state.study.store.study(STUDY).config
    capsys.readouterr()
    status, _ = serve_in_process(monkeypatch, "--protocol", STUDY, "--db", old, "--tasks", task_dir,
                                 "--practice-seconds", 30)  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and "differs in: practice_seconds (stored 60.0, given 30.0));" in err, err


# ---------------------------------------------------------------- 6: options that were silently ignored
def test_a_typed_study_name_is_kept_and_a_task_seed_beside_a_task_folder_must_match(task_dir, tmp_path, monkeypatch,
                                                                                    capsys):  # fmt: skip
    from web_helpers import serve_in_process

    db = tmp_path / "names" / "study.db"
    status, served = serve_in_process(monkeypatch, "--study", "mindmeld-calibration", "--protocol", STUDY,
                                      "--db", db, "--tasks", task_dir)  # fmt: skip
    assert status == 0 and served[0].state.study.study == "mindmeld-calibration"
    assert served[0].state.study.store.studies() == ["mindmeld-calibration"]
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--db", tmp_path / "d" / "s.db",
                                      "--tasks", task_dir)  # fmt: skip
    assert status == 0 and served[0].state.study.study == STUDY  # no --study: the protocol's name
    capsys.readouterr()
    other = tmp_path / "seed" / "study.db"
    status, served = serve_in_process(monkeypatch, "--task-seed", 3, "--tasks", task_dir, "--db", other)
    err = capsys.readouterr().err
    assert status == 2 and served == [] and err.count("\n") == 1 and not other.parent.exists()
    assert f"--task-seed 3: the task set in --tasks {task_dir} was built with seed 0; leave out --task-seed" in err
    status, served = serve_in_process(monkeypatch, "--task-seed", 0, "--tasks", task_dir, "--db", other)
    assert status == 0 and served[0].state.study.task_set.config.seed == 0  # the folder's own seed: agreed
