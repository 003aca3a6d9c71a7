"""The gateway service: ``create_app(settings) -> FastAPI``.

One application per instance holds the database engine, the job runner, the metrics and (when
configured) the inbox watcher in ``app.state``. Routers per area live in ``api_*.py``; the
role rule of every route is in :data:`gateway.service.auth.ROLE_RULES` and checked by one
dependency on every route. The project's own errors become 4xx JSON bodies
(``{"error": ..., "message": ..., "field": ..., "rule": ...}``), never 5xx.
"""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from gateway import __version__
from gateway.errors import GatewayError, LimitError, StoreError, ValidationError

from .auth import authorize, routes_without_rule
from .metrics import Metrics
from .settings import Settings

_NOT_FOUND_RULES = {
    "plan exists",
    "version exists",
    "job exists",
    "user exists",
    "consumer registered",
    "mission present",
    "mission exists (gateway ingest an ATO first)",
    "file exists",
}


def error_status(exc: GatewayError) -> int:
    """HTTP status of one of the project's errors."""
    from gateway.app.dissemination import DisseminationRefused

    explicit = getattr(exc, "http_status", None)
    if isinstance(explicit, int):
        return explicit
    if isinstance(exc, DisseminationRefused):
        return 403
    if isinstance(exc, LimitError):
        return 413
    rule = exc.rule or ""
    if rule in _NOT_FOUND_RULES:
        return 404
    if isinstance(exc, StoreError):
        if rule.startswith("the approver must not be"):
            return 403
        if exc.field in ("status", "exclusive_key", "name") or "->" in rule:
            return 409
        if rule.startswith("only an approved version"):
            return 409
        return 409 if "unique" in rule else 400
    if isinstance(exc, ValidationError):
        return 422
    return 400


class _BodyLimit:
    """Refuse request bodies over ``limit`` bytes with 413, before and while reading them."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for k, v in scope.get("headers", ()):
            if k == b"content-length":
                try:
                    n = int(v)
                except ValueError:
                    n = -1
                if n < 0 or n > self.limit:
                    await _send_json(
                        send,
                        413 if n > self.limit else 400,
                        {
                            "error": "LimitError",
                            "message": f"request body over the limit of {self.limit} bytes"
                            if n > self.limit
                            else "bad Content-Length",
                            "rule": "GATEWAY_MAX_BODY_BYTES",
                        },
                    )
                    return
        seen = 0
        too_big = False

        async def limited() -> dict[str, Any]:
            nonlocal seen, too_big
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.limit:
                    too_big = True
                    raise _TooBig()
            return msg

        try:
            await self.app(scope, limited, send)
        except _TooBig:
            await _send_json(
                send,
                413,
                {
                    "error": "LimitError",
                    "message": f"request body over the limit of {self.limit} bytes",
                    "rule": "GATEWAY_MAX_BODY_BYTES",
                },
            )


class _TooBig(Exception):
    pass


async def _send_json(send: Any, status: int, body: dict[str, Any]) -> None:
    data = json.dumps(body).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", b"%d" % len(data)),
            ],
        }
    )
    await send({"type": "http.response.body", "body": data})


class _Timing:
    """Count requests and observe their latency per route template."""

    def __init__(self, app: Any, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = {"code": 500}

        async def watch(msg: dict[str, Any]) -> None:
            if msg["type"] == "http.response.start":
                status["code"] = msg["status"]
            await send(msg)

        try:
            await self.app(scope, receive, watch)
        finally:
            route = scope.get("route")
            path = getattr(route, "path", None) or "unmatched"
            dt = time.perf_counter() - t0
            self.metrics.observe(path, scope["method"], dt)
            self.metrics.inc(
                "gateway_http_requests_total",
                method=scope["method"],
                route=path,
                code=str(status["code"]),
            )


def create_app(settings: Settings | None = None, *, engine: Any = None) -> FastAPI:
    """The FastAPI application of one service instance (see the module docstring)."""
    from gateway.app.jobs import JobRunner, fail_interrupted
    from gateway.store import open_database

    from . import api_admin, api_jobs, api_plans, api_tasking, job_kinds

    settings = settings or Settings.load()
    metrics = Metrics()
    own_engine = engine is None

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        eng = app.state.engine
        fail_interrupted(eng)
        watcher = None
        if settings.inbox is not None:
            from .inbox import InboxWatcher

            watcher = InboxWatcher(
                eng,
                settings.inbox,
                poll_s=settings.inbox_poll_s,
                metrics=metrics,
                strict=settings.strict_ingest,
            )
            watcher.start()
            app.state.inbox = watcher
        try:
            yield
        finally:
            if watcher is not None:
                watcher.stop()
            app.state.runner.shutdown(wait=False)
            if own_engine:
                eng.dispose()

    app = FastAPI(
        title="STANAG 4586 gateway (CCISM) service",
        version=__version__,
        description="ADatP-3 tasking intake, mission plans, DLI uploads, video jobs, "
        "users and roles, audit trail, classification-aware dissemination.",
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
        dependencies=[Depends(authorize)],
    )
    app.state.settings = settings
    app.state.engine = engine if engine is not None else open_database(settings.url)
    app.state.metrics = metrics
    data = settings.data_dir
    (data / "files").mkdir(parents=True, exist_ok=True)
    app.state.files_dir = data / "files"
    app.state.runner = JobRunner(app.state.engine, data / "jobs", workers=settings.job_workers)
    app.state.inbox = None
    import contextlib

    from .locks import named_lock

    eng_ = app.state.engine
    # SQLite has one writer: ingest queues on a lock shared by threads and processes
    app.state.write_lock = (
        (lambda: named_lock(eng_, "sqlite-writer"))
        if eng_.dialect.name == "sqlite"
        else contextlib.nullcontext
    )
    import threading

    # whole-table listings (missions, airspaces) run one at a time per process, so that under
    # load they leave the interpreter to ingest and to the cheap look-ups
    app.state.list_gate = threading.Semaphore(1)
    job_kinds.register_all()
    job_kinds.FILES_DIR["files"] = app.state.files_dir

    for module in (api_admin, api_tasking, api_plans, api_jobs):
        app.include_router(module.router)

    @app.exception_handler(GatewayError)
    async def _gateway_error(request: Request, exc: GatewayError) -> JSONResponse:
        return JSONResponse(exc.to_dict(), status_code=error_status(exc))

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errs = []
        for e in exc.errors():
            errs.append(
                {
                    "field": ".".join(str(x) for x in e.get("loc", ())),
                    "message": str(e.get("msg")),
                    "rule": str(e.get("type")),
                }
            )
        return JSONResponse(
            {"error": "ValidationError", "message": "bad request", "problems": errs},
            status_code=422,
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, dict) else {"message": str(exc.detail)}
        return JSONResponse(
            {"error": "HTTPError", **detail},
            status_code=exc.status_code,
            headers=getattr(exc, "headers", None),
        )

    missing = routes_without_rule(app)
    if missing:
        raise RuntimeError(f"routes without a role rule: {missing}")
    app.add_middleware(_BodyLimit, limit=settings.max_body_bytes)
    app.add_middleware(_Timing, metrics=metrics)
    return app


def app_from_env() -> FastAPI:
    """Application factory for uvicorn worker processes (``gateway serve --processes N``):
    settings from the environment ``gateway serve`` prepared."""
    import os

    home = os.environ.get("GATEWAY_SERVICE_HOME")
    return create_app(Settings.load(home=home))
