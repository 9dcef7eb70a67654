"""The participant socket: ``/ws?token=TOKEN``, one per session, the scene out and the wheel in at every tick.

Close codes (with a reason): 1000 protocol complete; 1003 a binary message; 1007 a message that is no
valid :data:`~mindmeld_lfd.web.messages.ClientMessage`; 1008 a protocol violation (too many messages,
a wheel for a tick not shown, answers to a form not shown, no answer in lock-step); 1009 a message over the size limit; 1011 a
server error; 1013 not yet (no MIND MELD model, an earlier connection of the participant still finishing, the
database locked by another program, or the participant running elsewhere -- another server on the database:
try again); 4401 an unknown or revoked participant token (also closing a session whose link was replaced, at once on
this server, within :data:`LINK_CHECK` s on another one on the database); 4409 replaced by a newer connection.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import random
import time

from fastapi import APIRouter, WebSocket
from pydantic import BaseModel, ValidationError
from starlette.websockets import WebSocketDisconnect, WebSocketDisconnected, WebSocketState

from mindmeld_lfd.web.channel import Close
from mindmeld_lfd.web.messages import (
    MAX_MESSAGE_BYTES,
    AnswersMessage,
    CompleteMessage,
    ConsentMessage,
    HelloMessage,
    NoticeMessage,
    Progress,
    StartMessage,
    client_message,
)
from mindmeld_lfd.web.session import ParticipantSession
from mindmeld_lfd.web.state import REVOKED, AppState, Turn

router = APIRouter()
log = logging.getLogger("mindmeld_lfd.web")

LINK_CHECK = 2.0
"""Wall seconds between the checks that an open session's token is still its participant's link: a new link issued
by another server on the database ends the session within about this long (4401), as one issued here does at once.
One store query per open session per check, off the ticks' thread."""


class RateLimit:
    """A token bucket: ``rate`` messages per second, bursts up to ``rate`` (one second's worth)."""

    def __init__(self, rate: float):
        self.rate, self.tokens, self.last = rate, rate, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.rate, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens < 1:
            return False
        self.tokens -= 1
        return True


def _reason(error: ValidationError) -> str:
    first = error.errors()[0]
    where = ".".join(str(p) for p in first.get("loc", ())) or "message"
    return f"invalid message: {where}: {first.get('msg', 'invalid')}"[:120]


async def _writer(websocket: WebSocket, outbox: asyncio.Queue) -> None:
    while True:
        item = await outbox.get()
        if isinstance(item, Close):
            await websocket.close(item.code, item.reason[:120])
            return
        await websocket.send_text(item.model_dump_json())


async def _reader(websocket: WebSocket, session, outbox: asyncio.Queue, limit: RateLimit) -> bool:
    """Feed the client's messages to the session; True when the client went away, False when it broke the
    protocol and a close for it is in the outbox."""
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return True
        text = message.get("text")
        if text is None:
            outbox.put_nowait(Close(1003, "send JSON text messages, not binary"))
            return False
        if len(text.encode("utf-8")) > MAX_MESSAGE_BYTES:
            outbox.put_nowait(Close(1009, f"message over {MAX_MESSAGE_BYTES} bytes"))
            return False
        if not limit.take():
            outbox.put_nowait(Close(1008, f"more than {limit.rate:g} messages per second"))
            return False
        try:
            parsed = client_message.validate_json(text)
        except ValidationError as error:
            outbox.put_nowait(Close(1007, _reason(error)))
            return False
        if isinstance(parsed, StartMessage):
            session.channel.on_start()
            continue
        if isinstance(parsed, AnswersMessage | ConsentMessage):
            problem = session.channel.on_form(parsed)
        else:
            problem = session.channel.on_wheel(parsed)
        if problem is not None:
            outbox.put_nowait(Close(1008, problem[:120]))
            return False


async def _client_gone(error: Exception, websocket: WebSocket) -> bool:
    """Whether ``error`` only says that the client went away (no error of ours, nothing to log)."""
    if isinstance(error, WebSocketDisconnect | WebSocketDisconnected):  # starlette's: a send or receive too late
        return True
    if not isinstance(error, RuntimeError):
        return False
    # uvicorn refuses a send after the client's close frame with a plain RuntimeError; its disconnect is queued
    if websocket.client_state != WebSocketState.DISCONNECTED:
        with contextlib.suppress(TimeoutError, RuntimeError, WebSocketDisconnect, OSError):
            async with asyncio.timeout(1.0):
                for _ in range(1000):  # messages the client sent before it closed, then its disconnect
                    if (await websocket.receive())["type"] == "websocket.disconnect":
                        break
    return websocket.client_state == WebSocketState.DISCONNECTED


WAITING = "This session is still open in another window, finishing its last step; it continues here in a moment."


@router.websocket("/ws")
async def participant_socket(websocket: WebSocket) -> None:
    """One participant's connection. A client that goes away (a reload, a closed tab, the server stopping) is
    no error: nothing of it is logged; an error of ours still is (uvicorn logs it)."""
    try:
        await _participant_socket(websocket)
    except (RuntimeError, WebSocketDisconnect) as error:
        if not await _client_gone(error, websocket):
            raise


async def _participant_socket(websocket: WebSocket) -> None:
    state: AppState = websocket.app.state.study
    await websocket.accept()
    token = websocket.query_params.get("token")
    loop = asyncio.get_running_loop()
    participant = await loop.run_in_executor(None, state.registry.participant, token)
    if participant is None:
        await websocket.close(4401, "unknown or revoked participant token")
        return

    done, total, status = await loop.run_in_executor(None, state.protocol.progress, participant)
    pacing = state.pacing
    await websocket.send_text(
        HelloMessage(
            participant=participant,
            study=state.study,
            protocol=state.protocol.name,
            progress=Progress(done=done, total=total),
            dt=float(state.task_set.tasks[0].rollout.dt),
            time_scale=pacing.time_scale,
            lock_step=pacing.lock_step,
            countdown=pacing.wall(pacing.countdown),
        ).model_dump_json()
    )
    if status == "complete":
        await websocket.send_text(CompleteMessage(progress=Progress(done=done, total=total)).model_dump_json())
        await websocket.close(1000, "the protocol is complete")
        return

    async def waiting() -> None:
        await websocket.send_text(NoticeMessage(step="waiting", text=WAITING).model_dump_json())

    # the newest connection wins; it starts only once the participant's older session (if any) has ended
    turn = await state.hub.acquire(participant, on_wait=waiting)
    if isinstance(turn, Close):
        await websocket.close(turn.code, turn.reason[:120])
        return
    # the link was replaced while this one waited its turn (here or on another server)
    if await loop.run_in_executor(None, state.registry.participant, token) != participant:
        state.hub.release(turn)
        await websocket.close(REVOKED.code, REVOKED.reason[:120])
        return
    try:
        await _run_session(websocket, state, turn, token)
    finally:
        state.hub.release(turn)


async def _watch_link(state: AppState, turn: Turn, token: str) -> None:
    """Every :data:`LINK_CHECK` s, ask the registry (the store) whether ``token`` is still the link of the turn's
    participant; once it is not -- a new link was issued, maybe by another server on the database -- stop the
    turn's session as a local revocation does (4401, the trial in progress not saved). A check the store fails is
    logged (once) and tried again at the next one: the session's own writes meet such a store too. The first check
    comes after a random part of the period, so the sessions' checks (a few ms of the GIL each) do not fall on one
    moment and delay a tick together."""
    loop = asyncio.get_running_loop()
    told = False
    wait = random.uniform(0.0, LINK_CHECK)
    while True:
        await asyncio.sleep(wait)
        wait = LINK_CHECK
        try:
            participant = await loop.run_in_executor(None, state.registry.participant, token)
        except Exception as error:
            if not told:
                log.warning("checking the link of %s failed (checked again every %g s): %s", turn.participant,
                            LINK_CHECK, error)  # fmt: skip
                told = True
            continue
        if participant != turn.participant:
            state.hub.revoke_turn(turn)
            return


def _sender(loop: asyncio.AbstractEventLoop, outbox: asyncio.Queue):
    """``send(item)`` for a session's thread: puts ``item`` in the event loop's ``outbox``. Once the loop is closed
    (the server shut down while the thread went on, training a policy, say) there is no one to send to: the item is
    dropped, where the thread used to end in a "session failed" traceback."""

    def send(item: BaseModel | Close) -> None:
        try:
            loop.call_soon_threadsafe(outbox.put_nowait, item)
        except RuntimeError:
            if not loop.is_closed():
                raise

    return send


async def _run_session(websocket: WebSocket, state: AppState, turn: Turn, token: str) -> None:
    participant = turn.participant
    outbox: asyncio.Queue[BaseModel | Close] = asyncio.Queue()
    send = _sender(asyncio.get_running_loop(), outbox)
    session = ParticipantSession(state, participant, send)
    refused = state.hub.start(turn, session)
    if refused is not None:  # a newer connection came meanwhile, or the link was replaced
        await websocket.close(refused.code, refused.reason[:120])
        return
    writer = asyncio.create_task(_writer(websocket, outbox))
    reader = asyncio.create_task(_reader(websocket, session, outbox, RateLimit(state.config.messages_per_second())))
    watcher = asyncio.create_task(_watch_link(state, turn, token))
    try:
        await asyncio.wait({writer, reader}, return_when=asyncio.FIRST_COMPLETED)
        if reader.done() and not reader.cancelled() and reader.exception() is None:
            if reader.result():  # the client went away: nothing more to send
                session.channel.close("disconnected")
            elif not writer.done():  # the client broke the protocol: let the writer send the close it asked for
                await asyncio.wait({writer}, timeout=2.0)
    finally:
        session.channel.close("disconnected")
        for task in (reader, writer, watcher):
            task.cancel()
        # asyncio.wait, not gather: a cancellation of this handler (the server stopping) stays its own
        await asyncio.wait({reader, writer, watcher})
    for task in (reader, writer):
        if not task.cancelled() and task.exception() is not None:
            raise task.exception()  # participant_socket tells a client gone from an error of ours
