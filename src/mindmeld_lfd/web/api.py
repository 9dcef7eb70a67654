"""HTTP routers: health (public), the study's description and the experimenter's pages (token-gated)."""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path

from fastapi import APIRouter, Depends, Header, HTTPException, Request
from fastapi import Path as PathParam
from fastapi.responses import Response

from mindmeld_lfd.store import StudyStore, export_study
from mindmeld_lfd.web.messages import (
    PSEUDONYM_PATTERN,
    CreateParticipants,
    Health,
    ParticipantLink,
    ParticipantLinks,
    ParticipantProgress,
    StudyInfo,
    StudyProgress,
)
from mindmeld_lfd.web.state import AppState
from mindmeld_lfd.web.tokens import same_secret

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
    """New pseudonymous participants (``p001``, ...) and the link of each, its token shown only here."""
    with state.enrolment:
        existing = set(state.store.participants(state.study)["participant"])
        names, n = [], 1
        while len(names) < body.count:
            name = f"p{n:03d}"
            if name not in existing:
                names.append(name)
            n += 1
        state.protocol.add(names, body.group)
        links = []
        for name in names:
            token = state.registry.issue(name)
            links.append(ParticipantLink(participant=name, token=token, link=f"/?token={token}"))
    return ParticipantLinks(participants=links)


@experimenter.post("/participants/{participant}/link", response_model=ParticipantLink)
def new_link(
    participant: str = PathParam(pattern=PSEUDONYM_PATTERN), state: AppState = Depends(require_experimenter)
) -> ParticipantLink:
    """A new link for a participant (to resume on another device); the old link stops working."""
    if participant not in set(state.store.participants(state.study)["participant"]):
        raise HTTPException(404, f"no participant {participant!r} in study {state.study!r}")
    token = state.registry.issue(participant)
    return ParticipantLink(participant=participant, token=token, link=f"/?token={token}")


@experimenter.get("/participants", response_model=StudyProgress)
def get_progress(state: AppState = Depends(require_experimenter)) -> StudyProgress:
    """Every participant's status, trials done, and (when connected) the task and tick shown now."""
    people = state.store.participants(state.study)
    totals = state.protocol.totals()
    live = state.hub.live()
    rows = []
    for row in people.itertuples():
        session = live.get(row.participant)
        rows.append(
            ParticipantProgress(
                participant=row.participant,
                group=row.group,
                status=row.status,
                done=totals[row.participant][0],
                total=totals[row.participant][1],
                connected=session is not None,
                task=session.channel.task if session else None,
                tick=session.channel.tick if session else None,
            )
        )
    return StudyProgress(study=state.study, protocol=state.protocol.name, participants=rows)


@experimenter.get("/export")
def get_export(state: AppState = Depends(require_experimenter)) -> Response:
    """The study exported (``export_study``: Parquet tables and study.json) as one zip file."""
    # A store of its own: a snapshot pins its session for every reader of that store object.
    with tempfile.TemporaryDirectory() as folder:
        with StudyStore.open(state.config.db) as store:
            export_study(store, state.study, folder)
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(Path(folder).iterdir()):
                archive.write(path, path.name)
    return Response(
        buffer.getvalue(),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{state.study}-export.zip"'},
    )
