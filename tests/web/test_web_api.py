"""The HTTP side: health, the experimenter's token, participants and links, progress, export, request limits."""

import io
import json
import sqlite3
import threading
import zipfile
from datetime import UTC, datetime
from types import SimpleNamespace

import pandas as pd
import pytest
from web_helpers import AUTH, EXPERIMENTER, create, run_over_socket, serve_in_process

from mindmeld_lfd.store import TrialRecord
from mindmeld_lfd.teachers import Population, Truth
from mindmeld_lfd.web.channel import Channel


def test_health_is_public_and_ok(make_client):
    client = make_client()
    response = client.get("/api/health")
    assert response.status_code == 200 and response.json() == {"status": "ok"}


@pytest.mark.parametrize(
    "headers",
    [{}, {"Authorization": "Bearer wrong-token-wrong-token"}, {"Authorization": "experimenter-token-for-tests"}],
)
def test_experimenter_endpoints_need_the_token(make_client, headers):
    client = make_client()
    for method, path in (("get", "/api/study"), ("get", "/api/participants"), ("get", "/api/export")):
        assert getattr(client, method)(path, headers=headers).status_code == 401
    assert client.post("/api/participants", json={"count": 1}, headers=headers).status_code == 401
    assert client.post("/api/participants/p001/link", headers=headers).status_code == 401
    assert len(client.app.state.study.store.participants("mindmeld-calibration")) == 0


def test_participants_get_pseudonyms_and_unguessable_tokens_stored_only_as_hashes(make_client, tmp_path):
    client = make_client()
    first, second = create(client, 3), create(client, 2)
    names = [p["participant"] for p in first + second]
    assert names == ["p001", "p002", "p003", "p004", "p005"]
    tokens = [p["token"] for p in first + second]
    assert len(set(tokens)) == 5 and min(len(t) for t in tokens) >= 43  # 32 random bytes, base64url
    assert all(p["link"] == f"/?token={p['token']}" for p in first + second)
    with open(tmp_path / "study.db", "rb") as db:
        raw = db.read()
    assert not any(t.encode() in raw for t in tokens)  # only SHA-256 digests are in the database
    info = client.get("/api/study", headers=AUTH).json()
    assert info["tasks"][:2] == ["task_01", "task_02"] and len(info["tasks"]) == 16 and info["dt"] == 0.1
    assert client.post("/api/participants/p999/link", headers=AUTH).status_code == 404


def test_participants_created_at_once_by_two_requests_get_distinct_names_and_working_tokens(make_client):
    import threading

    client = make_client()
    links, threads = [], [threading.Thread(target=lambda: links.extend(create(client, 3))) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert sorted(p["participant"] for p in links) == [f"p{i:03d}" for i in range(1, 13)]
    registry = client.app.state.study.registry
    assert [registry.participant(p["token"]) for p in links] == [p["participant"] for p in links]


def test_tokens_survive_a_server_restart(make_client, task_set):
    client = make_client()
    link = create(client)[0]
    client.__exit__(None, None, None)
    again = make_client()
    with again.websocket_connect(f"/ws?token={link['token']}") as ws:
        assert json.loads(ws.receive_text())["participant"] == "p001"


def test_export_holds_every_trial_and_tick(make_client, task_set):
    client = make_client()
    links = create(client, 2)
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    for i, link in enumerate(links):
        run_over_socket(client, link["token"], Population(2, seed=3).teacher(i, truth))
    response = client.get("/api/export", headers=AUTH)
    assert response.status_code == 200 and response.headers["content-type"] == "application/zip"
    archive = zipfile.ZipFile(io.BytesIO(response.content))
    assert "study.json" in archive.namelist()
    trials = pd.read_parquet(io.BytesIO(archive.read("all_trials.parquet")))
    assert len(trials) == 32 and set(trials["kind"]) == {"calibration"}
    assert trials.groupby("participant").size().to_dict() == {"p001": 16, "p002": 16}
    ticks = pd.read_parquet(io.BytesIO(archive.read("ticks.parquet")))
    assert len(ticks) == 2 * sum(t.rollout.length for t in task_set.tasks)
    assert ticks["label"].notna().all() and ticks["optimal"].notna().all()


MALFORMED_BODIES = [
    b"",
    b"{",
    b"null",
    b"[]",
    b'{"count": "3"}',
    b'{"count": 3.5}',
    b'{"count": 0}',
    b'{"count": 201}',
    b'{"count": NaN}',
    b'{"count": Infinity}',
    b'{"count": 1e400}',
    b'{"count": true}',
    b'{"count": 1, "extra": 1}',
    b'{"cnt": 1}',
    b'{"count": -1}',
    '{"count": "\u00e9\u0000"}'.encode(),
    b'{"count": 99999999999999999999999999}',
]


def test_malformed_requests_get_4xx_never_5xx_and_write_nothing(make_client, tmp_path):
    client = make_client()
    statuses = []
    for i in range(300):  # a bounded loop over malformed bodies, paths and headers
        body = MALFORMED_BODIES[i % len(MALFORMED_BODIES)]
        statuses.append(
            client.post("/api/participants", content=body, headers={**AUTH, "Content-Type": "application/json"})
        )
        if i % 10 == 0:
            statuses.append(client.post("/api/participants", content=b"{" * 20_000, headers=AUTH))
            statuses.append(client.post("/api/participants/..%2F..%2Fetc/link", headers=AUTH))
            statuses.append(client.post("/api/participants/" + "p" * 200 + "/link", headers=AUTH))
            statuses.append(client.get("/api/participants", headers={"Authorization": "Bearer " + "x" * 10_000}))
            statuses.append(client.get("/api/nothing-here", headers=AUTH))
    codes = [r.status_code for r in statuses]
    assert len(codes) == 450
    assert all(400 <= c < 500 for c in codes), sorted(set(codes))
    assert {413, 422, 404}.issubset(set(codes))
    assert len(client.app.state.study.store.participants("mindmeld-calibration")) == 0
    assert sqlite3.connect(tmp_path / "study.db").execute("PRAGMA integrity_check").fetchone() == ("ok",)


MALFORMED_MESSAGES = [
    ("{", 1007),
    ("[]", 1007),
    ("null", 1007),
    ('{"type": "wheel"}', 1007),
    ('{"type": "wheel", "wheel": "10"}', 1007),
    ('{"type": "wheel", "wheel": NaN}', 1007),
    ('{"type": "wheel", "wheel": Infinity}', 1007),
    ('{"type": "wheel", "wheel": -Infinity}', 1007),
    ('{"type": "wheel", "wheel": 1e400}', 1007),
    ('{"type": "wheel", "wheel": 541}', 1007),
    ('{"type": "wheel", "wheel": -1000}', 1007),
    ('{"type": "wheel", "wheel": true}', 1007),
    ('{"type": "wheel", "wheel": 1, "tick": -1}', 1007),
    ('{"type": "wheel", "wheel": 1, "tick": 1.5}', 1007),
    ('{"type": "wheel", "wheel": 1, "label": 3}', 1007),
    ('{"type": "steer", "wheel": 1}', 1007),
    ('{"type": "start", "now": true}', 1007),
    ('{"type": "wheel", "wheel": 1, "tick": 50}', 1008),  # a tick not shown yet
    ('{"type": "wheel", "wheel": ' + "1" * 2000 + "}", 1009),
]


def test_malformed_socket_messages_close_with_a_reason_and_write_nothing(make_client, tmp_path):
    client = make_client()
    link = create(client)[0]
    seen = []
    for i in range(2 * len(MALFORMED_MESSAGES)):  # bounded: each message on a fresh connection, twice over
        text, code = MALFORMED_MESSAGES[i % len(MALFORMED_MESSAGES)]
        with client.websocket_connect(f"/ws?token={link['token']}") as ws:
            assert json.loads(ws.receive_text())["type"] == "hello"
            assert json.loads(ws.receive_text())["type"] == "trial"
            ws.send_text('{"type": "start"}')
            assert json.loads(ws.receive_text())["type"] == "countdown"
            assert json.loads(ws.receive_text())["tick"] == 0
            ws.send_text(text)
            close = ws.receive()
        assert close["type"] == "websocket.close", text
        seen.append((close["code"], text))
        assert close["code"] == code and close["reason"], (text, close)
    assert len(seen) == 38 and not any(c == 1011 for c, _ in seen)
    store = client.app.state.study.store
    assert len(store.trials("mindmeld-calibration")) == 0
    assert sqlite3.connect(tmp_path / "study.db").execute("PRAGMA integrity_check").fetchone() == ("ok",)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error: ") and err.count("\n") == 1, err
    return err


def test_a_request_the_server_refuses_is_one_line_naming_the_address(live_server, task_dir, capsys, monkeypatch):
    """``bot`` at a wrong address of a running server (404), and the experimenter API's refusals (409, 404) and
    failures (500): one readable line each with the address and what the server said; nobody is created."""
    from mindmeld_lfd.cli import main
    from mindmeld_lfd.errors import ConfigError, MindMeldError
    from mindmeld_lfd.web.bot import Experimenter

    url, state = live_server
    status = main(["bot", "--url", f"{url}/nonexist", "--token", EXPERIMENTER, "--tasks", str(task_dir)])
    err = _one_error_line(capsys)
    assert status == 2 and f"GET {url}/nonexist/api/study was refused: 404 Not Found" in err and "--url" in err
    assert state.store.participants(state.study).empty
    experimenter = Experimenter(url, EXPERIMENTER)
    try:
        with pytest.raises(ConfigError, match=r"POST .*/api/participants was refused: 409 Conflict \(the mindmeld-"):
            experimenter.create_participants(1, "test")  # the calibration protocol has no test group
        with pytest.raises(ConfigError, match=r"404 Not Found \(no participant 'p999'"):
            experimenter.new_link("p999")
        monkeypatch.setattr(state.protocol, "totals", lambda: 1 / 0)  # a bug of the server's
        with pytest.raises(MindMeldError, match=r"GET .*/api/participants failed on the server: 500 Internal"):
            experimenter.progress()
    finally:
        experimenter.close()
    assert state.store.participants(state.study).empty


@pytest.mark.parametrize(
    "options",
    [
        ("--timeout", "-1"),
        ("--timeout", "nan"),
        ("--reconnect-for", "-1"),
        ("--reconnect-for", "inf"),
        ("--participants", "0"),
        ("--protocol", "mindmeld-study", "--calibration-participants", "-1"),
    ],
)
def test_bad_bot_options_stop_it_before_it_creates_anyone(live_server, task_dir, options, capsys):
    from mindmeld_lfd.cli import main

    url, state = live_server
    status = main(["bot", "--url", url, "--token", EXPERIMENTER, "--tasks", str(task_dir), "--timeout", "60",
                   *options])  # fmt: skip
    err = _one_error_line(capsys)
    assert status == 2 and f"{options[-2]} must be" in err and options[-1] in err
    assert state.store.participants(state.study).empty


def test_serve_on_an_address_in_use_is_one_line_status_2_and_makes_no_database(task_dir, tmp_path, monkeypatch, capsys):
    """Another server on the port: one line naming the address, status 2, no database; the port free again, the
    socket serve bound is the one the app is served on (no gap for another process to take it)."""
    import socket

    from mindmeld_lfd.cli import main

    db = tmp_path / "new" / "study.db"
    capsys.readouterr()
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        status = main(["serve", "--db", str(db), "--tasks", str(task_dir), "--port", str(port),
                       "--experimenter-token", EXPERIMENTER])  # fmt: skip
        err = capsys.readouterr().err
    assert status == 2 and not db.parent.exists()
    assert err == f"mindmeld-lfd: error: 127.0.0.1:{port} is in use (another server runs there?); give another --port\n"
    status, served = serve_in_process(monkeypatch, "--db", db, "--tasks", task_dir, port=port)
    assert status == 0 and len(served) == 1 and served[0].listened == ("127.0.0.1", port)
    assert f"study app on http://127.0.0.1:{port}/" in capsys.readouterr().err and db.exists()


def test_an_overlong_authorization_header_is_a_401_like_any_wrong_token(make_client):
    client = make_client()
    for length in (257, 300, 10_000):
        headers = {"Authorization": "Bearer " + "x" * (length - 7)}
        response = client.get("/api/participants", headers=headers)
        assert response.status_code == 401 and response.headers["www-authenticate"] == "Bearer", length
        assert client.post("/api/participants", json={"count": 1}, headers=headers).status_code == 401
    padded = {"Authorization": "Bearer " + EXPERIMENTER + " " * 250}  # the right token, but over 256 characters
    assert client.get("/api/participants", headers=padded).status_code == 401
    assert client.get("/api/participants", headers=AUTH).status_code == 200
    assert len(client.app.state.study.store.participants("mindmeld-calibration")) == 0


def test_every_page_names_an_icon_the_server_serves(make_client):
    client = make_client()
    for page in ("/", "/gamepad.html", "/experimenter.html"):
        html = client.get(page).text
        assert '<link rel="icon" href="favicon.ico">' in html, page
    icon = client.get("/favicon.ico")  # also what a browser asks for by itself
    assert icon.status_code == 200 and icon.content[:4] == b"\x00\x00\x01\x00" and len(icon.content) > 100


def test_the_listing_reads_status_and_trials_done_in_one_snapshot(make_client, monkeypatch):
    """A trial recorded while the listing reads (after its participants, before its totals) is in neither."""
    client = make_client()
    create(client, 2)
    state = client.app.state.study
    seeds = state.store.population_seeds
    now = datetime(2026, 1, 1, tzinfo=UTC)
    trial = TrialRecord("p001", "calibration", "none", 0, "task_01", True, False, 0.5, 10, 1.0, now, now)

    def write_meanwhile():  # another session's write, from its own thread, between the listing's reads
        state.store.begin_participant(state.study, "p001")
        state.store.record_trial(state.study, trial)

    def seeds_then_a_write(study):
        found = seeds(study)
        writer = threading.Thread(target=write_meanwhile)
        writer.start()
        writer.join(timeout=30)
        return found

    monkeypatch.setattr(state.store, "population_seeds", seeds_then_a_write)
    rows = {p["participant"]: p for p in client.get("/api/participants", headers=AUTH).json()["participants"]}
    assert (rows["p001"]["status"], rows["p001"]["done"]) == ("pending", 0)  # as it was when the listing began
    monkeypatch.setattr(state.store, "population_seeds", seeds)
    rows = {p["participant"]: p for p in client.get("/api/participants", headers=AUTH).json()["participants"]}
    assert (rows["p001"]["status"], rows["p001"]["done"], rows["p002"]["done"]) == ("in_progress", 1, 0)


def test_the_listing_reads_a_sessions_task_and_tick_together(make_client, monkeypatch):
    """While the protocol thread is between setting the task and the tick, the listing waits for both."""
    client = make_client()
    create(client, 1)
    state = client.app.state.study
    channel = Channel(lambda message: None)
    channel.show("task_03", 5)
    monkeypatch.setattr(state.hub, "live", lambda: {"p001": SimpleNamespace(channel=channel)})
    listed = []
    listing = threading.Thread(target=lambda: listed.append(client.get("/api/participants", headers=AUTH).json()))
    with channel._cond:  # show(None, None) half done: the task is cleared, the tick not yet
        channel.task = None
        listing.start()
        listing.join(timeout=0.5)
        channel.tick = None
    listing.join(timeout=30)
    row = listed[0]["participants"][0]
    assert (row["connected"], row["task"], row["tick"]) == (True, None, None)
    channel.show("task_04", 7)
    row = client.get("/api/participants", headers=AUTH).json()["participants"][0]
    assert (row["task"], row["tick"]) == ("task_04", 7)
    assert channel.shown() == ("task_04", 7)
