"""The study app: ``create_app(config)`` builds the FastAPI application (routers, limits, static client)."""

from __future__ import annotations

import contextlib
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from mindmeld_lfd.errors import MindMeldError
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.web import api, socket
from mindmeld_lfd.web.messages import MAX_BODY_BYTES
from mindmeld_lfd.web.state import AppState, ServerConfig

STATIC = Path(__file__).parent / "static"


def create_app(config: ServerConfig, task_set: CalibrationTaskSet | None = None) -> FastAPI:
    """The app over the store at ``config.db`` (created if new) with the calibration study in it."""
    state = AppState.open(config, task_set)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        for session in state.hub.live().values():
            session.channel.close("the server is shutting down")
        state.store.close()

    app = FastAPI(title="mindmeld-lfd study app", lifespan=lifespan, docs_url=None, redoc_url=None, openapi_url=None)
    app.state.study = state

    @app.middleware("http")
    async def limit_body(request: Request, call_next):
        if request.method in ("POST", "PUT", "PATCH"):
            length = request.headers.get("content-length")
            if length is None and "transfer-encoding" not in request.headers:
                length = "0"  # no Content-Length and no Transfer-Encoding: HTTP/1.1 says no body (curl -X POST)
            if length is None:
                return JSONResponse({"detail": "a request body needs a Content-Length header"}, status_code=411)
            if not length.isdigit() or int(length) > MAX_BODY_BYTES:
                return JSONResponse({"detail": f"request body over {MAX_BODY_BYTES} bytes"}, status_code=413)
        return await call_next(request)

    @app.exception_handler(MindMeldError)
    async def user_error(request: Request, error: MindMeldError):
        return JSONResponse({"detail": " ".join(str(error).split())}, status_code=409)

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, error: RequestValidationError):
        problems = [
            {"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg", ""))} for e in error.errors()[:10]
        ]
        return JSONResponse({"detail": problems}, status_code=422)

    app.include_router(api.health)
    app.include_router(api.experimenter)
    app.include_router(socket.router)
    app.mount("/", StaticFiles(directory=STATIC, html=True), name="client")
    return app
