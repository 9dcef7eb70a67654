import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

import mindmeld_lfd
from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
from mindmeld_lfd.tasks.io import write_task_set
from mindmeld_lfd.web.app import create_app
from mindmeld_lfd.web.bot import BotClient, BotResult
from mindmeld_lfd.web.state import ServerConfig

EXPERIMENTER = "experimenter-token-for-tests"
AUTH = {"Authorization": f"Bearer {EXPERIMENTER}"}
SRC = str(Path(mindmeld_lfd.__file__).resolve().parents[1])


@pytest.fixture(scope="session")
def task_set(tmp_path_factory):
    return build_task_set(CalibrationConfig(seed=0), cache_dir=tmp_path_factory.mktemp("oracle_cache"))


@pytest.fixture(scope="session")
def task_dir(task_set, tmp_path_factory):
    folder = tmp_path_factory.mktemp("tasks")
    write_task_set(task_set, folder)
    return folder


@pytest.fixture
def make_client(tmp_path, task_set):
    """A TestClient over a fresh store; options go to ServerConfig (lock-step at 1000x, no countdown by default)."""
    clients = []

    def make(**options):
        config = dict(db=str(tmp_path / "study.db"), experimenter_token=EXPERIMENTER, time_scale=1000.0, countdown=0.0)
        config.update(options)
        client = TestClient(create_app(ServerConfig(**config), task_set))
        client.__enter__()
        clients.append(client)
        return client

    yield make
    for client in clients:
        client.__exit__(None, None, None)


@pytest.fixture
def live_server(tmp_path, task_set):
    """A real uvicorn server in a thread of this process on 127.0.0.1 (the calibration protocol, lock-step at
    1000x; no process to start): yields (url, AppState). Its start and its stop are waited for at most 30 s."""
    with serving(tmp_path / "live.db", task_set) as live:
        yield live


@contextlib.contextmanager
def serving(db, task_set, **options):
    """A real uvicorn server of a fresh app on ``db`` in a thread of this process on 127.0.0.1 (lock-step at 1000x,
    no countdown; ``options`` go to ServerConfig): (url, AppState) while the block runs. Its start and its stop are
    waited for at most 30 s."""
    import threading

    import uvicorn

    config = dict(db=str(db), experimenter_token=EXPERIMENTER, time_scale=1000.0, countdown=0.0)
    config.update(options)
    app = create_app(ServerConfig(**config), task_set)
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    end = time.monotonic() + 30.0
    while not server.started:
        assert thread.is_alive() and time.monotonic() < end, "the in-process server did not start within 30 s"
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{port}", app.state.study
    finally:
        server.should_exit = True
        thread.join(timeout=30.0)


def serve_in_process(monkeypatch, *args, port=None) -> tuple[int, list]:
    """``mindmeld-lfd serve ARGS`` in this process with its ``run_server`` replaced (nothing is served, nothing
    waits): (exit status, the apps it would have served). Each app's ``listened`` is the address of the socket it
    was handed."""
    from mindmeld_lfd.cli import main
    from mindmeld_lfd.cli import serve as serve_command

    served = []

    def run_server(app, sock):
        app.listened = sock.getsockname()
        served.append(app)

    monkeypatch.setattr(serve_command, "run_server", run_server)
    port = free_port() if port is None else port
    status = main(["serve", "--experimenter-token", EXPERIMENTER, "--port", str(port), *map(str, args)])
    for app in served:
        app.state.study.store.close()
    return status, served


def create(client, count=1):
    response = client.post("/api/participants", json={"count": count}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()["participants"]


def run_over_socket(client, token, teacher, max_messages=50_000, stop_after_ticks=None):
    """A synthetic teacher takes part through the TestClient's socket; returns (result, close message)."""
    result = BotResult("test")
    bot = BotClient(teacher, result)
    with client.websocket_connect(f"/ws?token={token}") as ws:
        bot.connected()
        for _ in range(max_messages):
            message = ws.receive()
            if message["type"] == "websocket.close":
                return result, message
            for reply in bot.on_message(json.loads(message["text"])):
                ws.send_text(reply)
            if stop_after_ticks is not None and result.ticks >= stop_after_ticks:
                return result, None
    raise AssertionError(f"no close after {max_messages} messages")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def command(*args) -> list[str]:
    return [sys.executable, "-m", "mindmeld_lfd.cli", *map(str, args)]


def environment() -> dict:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


class Server:
    def __init__(self, db, tasks, time_scale):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.args = ("serve", "--db", db, "--tasks", tasks, "--port", self.port, "--experimenter-token", EXPERIMENTER,
                     "--time-scale", time_scale, "--countdown", 0)  # fmt: skip
        self.process = None

    def start(self, timeout=60.0):
        self.process = subprocess.Popen(command(*self.args), env=environment(), stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert self.process.poll() is None, self.process.stderr.read()
            try:
                if httpx.get(self.url + "/api/health", timeout=1.0, trust_env=False).json() == {"status": "ok"}:
                    return
            except httpx.HTTPError:
                time.sleep(0.1)
        raise AssertionError(f"the server did not answer within {timeout} s")

    def kill(self):
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=30)

    def stop(self):
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=20)


async def next_message(ws, timeout=10.0) -> dict:
    """The next message of a ``websockets`` client connection, or ``{"type": "close", "code", "reason"}`` once it
    is closed, or ``{"type": "silence"}`` when nothing came within ``timeout`` s."""
    import asyncio

    import websockets

    try:
        return json.loads(await asyncio.wait_for(ws.recv(), timeout))
    except websockets.ConnectionClosed as closed:
        code = closed.rcvd.code if closed.rcvd is not None else None
        return {"type": "close", "code": code, "reason": closed.rcvd.reason if closed.rcvd is not None else ""}
    except TimeoutError:
        return {"type": "silence"}


def socket_address(url: str, token: str) -> str:
    return url.replace("http://", "ws://") + f"/ws?token={token}"
