"""HTTP routers: health (public), the study's description and the experimenter's pages (token-gated)."""

from __future__ import annotations

import logging
import shutil
import tempfile
from pathlib import Path

from fastapi import APIRouter, Depends, Header, HTTPException, Request
from fastapi import Path as PathParam
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store.export_process import ExportFailed, export_zip_in_process
from mindmeld_lfd.web.messages import (
    PSEUDONYM_PATTERN,
    CreateParticipants,
    Health,
    NewLink,
    ParticipantLink,
    ParticipantLinks,
    ParticipantProgress,
    StudyInfo,
    StudyProgress,
)
from mindmeld_lfd.web.state import AppState
from mindmeld_lfd.web.tokens import same_secret

logger = logging.getLogger(__name__)
health = APIRouter()
experimenter = APIRouter(prefix="/api")


def app_state(request: Request) -> AppState:
    return request.app.state.study


MAX_AUTHORIZATION = 256
"""The longest ``Authorization`` header compared with the token; a longer one is refused like a wrong token (401)."""


def require_experimenter(
    state: AppState = Depends(app_state), authorization: str | None = Header(default=None)
) -> AppState:
    """The experimenter's token, as ``Authorization: Bearer TOKEN``; 401 without it (or with a wrong one)."""
    authorization = authorization or ""
    scheme, _, token = authorization.partition(" ")
    if (
        len(authorization) > MAX_AUTHORIZATION
        or scheme.lower() != "bearer"
        or not same_secret(token.strip(), state.config.experimenter_token)
    ):
        raise HTTPException(
            401, "experimenter token required: Authorization: Bearer TOKEN", {"WWW-Authenticate": "Bearer"}
        )
    return state


@health.get("/api/health", response_model=Health)
def get_health() -> Health:
    return Health()


@experimenter.get("/study", response_model=StudyInfo)
def get_study(state: AppState = Depends(require_experimenter)) -> StudyInfo:
    tasks = state.task_set.tasks
    return StudyInfo(
        study=state.study,
        protocol=state.protocol.name,
        task_seed=state.task_set.config.seed,
        seed=state.seed,
        tasks=[t.name for t in tasks],
        dt=float(tasks[0].rollout.dt),
        time_scale=state.pacing.time_scale,
        lock_step=state.pacing.lock_step,
    )


@experimenter.post("/participants", response_model=ParticipantLinks, status_code=201)
def create_participants(body: CreateParticipants, state: AppState = Depends(require_experimenter)) -> ParticipantLinks:
    """New pseudonymous participants (``p001``, ...) and the link of each, its token shown only here.

    The names are taken and the participants added in one write transaction (``StudyStore.enrol``), so two
    requests at once -- to this server or to another one on the same database -- never get the same name.
    ``"synthetic": true`` (``mindmeld-lfd bot``) marks them as synthetic teachers, in the same transaction, with
    the bots' ``population_seed`` (``bot --seed``) when given."""
    names = state.store.enrol(
        state.study,
        body.count,
        lambda names: state.protocol.add(names, body.group),
        synthetic=body.synthetic,
        population_seed=body.population_seed,
    )
    links = []
    for name in names:
        token = state.registry.issue(name)
        links.append(ParticipantLink(participant=name, token=token, link=f"/?token={token}"))
    return ParticipantLinks(participants=links)


@experimenter.post("/participants/{participant}/link", response_model=ParticipantLink)
def new_link(
    participant: str = PathParam(pattern=PSEUDONYM_PATTERN),
    body: NewLink | None = None,
    state: AppState = Depends(require_experimenter),
) -> ParticipantLink:
    """A new link for a participant (to resume on another device); the old link stops working: a session open on
    it is closed (4401, the trial in progress not saved). ``{"synthetic": true}``: a bot takes the participant over
    (``mindmeld-lfd bot --resume``), so a person not yet begun is stored as a bot first; one who has begun is a 409.
    ``"population_seed": S`` (the bot's ``--seed``): a bot recorded with another seed is a 409 naming it; none
    recorded, S is. The take-over and the new link are one transaction (``StudyStore.hand_to_bot``): a refusal
    changes nothing."""
    if participant not in set(state.store.participants(state.study)["participant"]):
        raise HTTPException(404, f"no participant {participant!r} in study {state.study!r}")
    if body is not None and body.synthetic:
        try:
            token = state.store.hand_to_bot(
                state.study,
                participant,
                lambda: state.registry.issue(participant),
                population_seed=body.population_seed,
            )
        except StoreError as error:
            raise HTTPException(409, str(error)) from None
    else:
        token = state.registry.issue(participant)
    state.hub.revoke(participant)
    return ParticipantLink(participant=participant, token=token, link=f"/?token={token}")


@experimenter.get("/participants", response_model=StudyProgress)
def get_progress(state: AppState = Depends(require_experimenter)) -> StudyProgress:
    """Every participant's condition order, status, trials done, whether a bot (and its recorded population seed),
    and (when connected) the task and tick shown now."""
    with state.store.snapshot():  # one read: the listing's participants, seeds, statuses and trials done agree
        people = state.store.participants(state.study)
        seeds = state.store.population_seeds(state.study)
        totals = state.protocol.totals()
    live = state.hub.live()
    rows = []
    for row in people.itertuples():
        session = live.get(row.participant)
        task, tick = session.channel.shown() if session else (None, None)
        rows.append(
            ParticipantProgress(
                participant=row.participant,
                group=row.group,
                condition_order=row.condition_order,
                synthetic=bool(row.synthetic),
                population_seed=seeds.get(row.participant),
                status=row.status,
                done=totals[row.participant][0],
                total=totals[row.participant][1],
                connected=session is not None,
                task=task,
                tick=tick,
            )
        )
    return StudyProgress(study=state.study, protocol=state.protocol.name, participants=rows)


EXPORT_TIMEOUT_S = 1800.0
"""The longest an export may take before its process is stopped (a 504)."""


@experimenter.get("/export")
def get_export(state: AppState = Depends(require_experimenter)) -> FileResponse:
    """The study exported (``export_study``: Parquet tables and study.json) as one zip file.

    Built in a process of its own (``store.export_process``), so the participants' ticks in this one go on at
    their pace; one export at a time (a second request meanwhile is a 429). The zip is a temporary file, deleted
    once sent."""
    if not state.export_lock.acquire(blocking=False):
        raise HTTPException(429, "an export is being built; ask again when it is done", {"Retry-After": "10"})
    folder = Path(tempfile.mkdtemp(prefix="mindmeld-lfd-export-"))
    try:
        path = export_zip_in_process(state.config.db, state.study, folder / "export.zip", timeout=EXPORT_TIMEOUT_S)
    except ExportFailed as error:
        shutil.rmtree(folder, ignore_errors=True)
        logger.error("%s", error)
        raise HTTPException(504 if "took over" in str(error) else 500, str(error).splitlines()[0]) from None
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    finally:
        state.export_lock.release()
    return FileResponse(
        path,
        media_type="application/zip",
        filename=f"{state.study}-export.zip",
        background=BackgroundTask(shutil.rmtree, folder, ignore_errors=True),
    )
