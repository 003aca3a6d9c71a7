"""Health, readiness, metrics, users, consumers, vehicle links, audit trail, inbox."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse, PlainTextResponse
from pydantic import BaseModel, Field
from sqlalchemy.exc import SQLAlchemyError

from gateway.app import audit, users, vehicles
from gateway.store.base import StoreSession
from gateway.values import parse_time

from .common import engine, principal

router = APIRouter(tags=["service"])


@router.get("/health", summary="Liveness (no token)")
def health() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/ready", summary="Readiness: the database answers at the expected revision")
def ready(request: Request) -> JSONResponse:
    from gateway.store import current_revision, head_revision

    try:
        rev = current_revision(engine(request))
    except (SQLAlchemyError, OSError) as exc:
        return JSONResponse({"ready": False, "reason": type(exc).__name__}, status_code=503)
    ok = rev == head_revision()
    return JSONResponse(
        {"ready": ok, "revision": rev, "expected": head_revision()},
        status_code=200 if ok else 503,
    )


@router.get("/metrics", response_class=PlainTextResponse, summary="Prometheus metrics")
def metrics(request: Request) -> PlainTextResponse:
    st = request.app.state
    gauges = {"gateway_jobs_running": float(st.runner.running())}
    for state, n in sorted(st.runner.counts.items()):
        gauges[f"gateway_jobs_finished_{state}"] = float(n)
    if st.inbox is not None:
        gauges["gateway_inbox_files_processed"] = float(st.inbox.processed)
        gauges["gateway_inbox_files_failed"] = float(st.inbox.failed)
    return PlainTextResponse(
        st.metrics.render(gauges), media_type="text/plain; version=0.0.4; charset=utf-8"
    )


@router.get("/whoami", summary="The caller's user name, role and clearance")
def whoami(request: Request) -> dict[str, Any]:
    from .api_console import clearance_json

    p = principal(request)
    return {"name": p.name, "role": p.role, "clearance": clearance_json(engine(request), p.name)}


class NewUser(BaseModel):
    name: str = Field(min_length=1, max_length=128)
    role: str = Field(pattern="^(viewer|planner|approver|operator|admin)$")


@router.get("/users", summary="Users")
def list_users(request: Request) -> list[dict[str, Any]]:
    return users.list_users(engine(request))


@router.post("/users", status_code=201, summary="Add a user; its token is returned once")
def add_user(request: Request, body: NewUser) -> dict[str, Any]:
    token = users.add_user(engine(request), body.name, body.role, by=principal(request).name)
    return {"name": body.name, "role": body.role, "token": token}


@router.post("/users/{name}/revoke", summary="Revoke every token of a user and disable it")
def revoke(request: Request, name: str) -> dict[str, Any]:
    n = users.revoke(engine(request), name, by=principal(request).name)
    return {"name": name, "revoked_tokens": n, "active": False}


@router.post("/users/{name}/tokens", status_code=201, summary="Issue another token")
def new_token(request: Request, name: str) -> dict[str, Any]:
    return {
        "name": name,
        "token": users.issue_token(engine(request), name, by=principal(request).name),
    }


class NewConsumer(BaseModel):
    name: str = Field(min_length=1, max_length=128)
    clearance: str = Field(min_length=1, max_length=32)
    releasability: list[str] = Field(default_factory=list, max_length=64)
    endpoint: str | None = Field(None, max_length=500, description="udp://HOST:PORT")
    endpoints: list[str] = Field(
        default_factory=list,
        max_length=64,
        description="udp://HOST:PORT addresses its products may be published to (only these)",
    )


@router.get("/consumers", summary="Registered consumers and their clearance")
def list_consumers(request: Request) -> list[dict[str, Any]]:
    return users.list_consumers(engine(request))


@router.post("/consumers", status_code=201, summary="Register a consumer")
def add_consumer(request: Request, body: NewConsumer) -> dict[str, Any]:
    return users.add_consumer(
        engine(request),
        body.name,
        body.clearance,
        releasability=body.releasability,
        endpoint=body.endpoint,
        endpoints=body.endpoints,
        by=principal(request).name,
    )


class NewVehicleLink(BaseModel):
    name: str = Field(min_length=1, max_length=128, description="link name (unique)")
    vsm: str = Field(min_length=8, max_length=500, description="udp://HOST:PORT of the VSM")
    vsm_id: int | str | None = Field(
        None, description="the VSM's DLI ID (decimal or 0x hex; default 0x1B000001)"
    )
    cucs_id: int | str | None = Field(
        None, description="our DLI ID towards it (decimal or 0x hex; default 0x1B200001)"
    )
    description: str | None = Field(None, max_length=500, description="what it is, for people")


@router.get("/vehicles", summary="Registered vehicle links (where an upload may go)")
def list_vehicles(
    request: Request,
    enabled: bool | None = Query(
        None,
        description="true: only the enabled links (those an upload may use); false: only the "
        "disabled ones; absent: all",
    ),
) -> list[dict[str, Any]]:
    return vehicles.list_links(engine(request), enabled=enabled)


@router.get("/vehicles/{name}", summary="One vehicle link")
def get_vehicle(request: Request, name: str) -> dict[str, Any]:
    return vehicles.get_link(engine(request), name)


@router.post("/vehicles", status_code=201, summary="Register a vehicle link (admin)")
def add_vehicle(request: Request, body: NewVehicleLink) -> dict[str, Any]:
    """A name already registered, even disabled, is refused (409); audited
    ``vehicle.added``."""
    return vehicles.add_link(
        engine(request),
        body.name,
        body.vsm,
        vsm_id=body.vsm_id,
        cucs_id=body.cucs_id,
        description=body.description,
        by=principal(request).name,
    )


@router.delete("/vehicles/{name}", summary="Disable (or, with purge, delete) a vehicle link")
def remove_vehicle(
    request: Request,
    name: str,
    purge: bool = Query(False, description="delete the row instead of disabling the link"),
) -> dict[str, Any]:
    """Disabled (default): no upload goes to it any more, a queued one is refused when it
    starts, and it stays on record under its name (audited ``vehicle.disabled``). With
    ``purge`` the row is deleted (``vehicle.deleted``)."""
    by = principal(request).name
    if purge:
        return vehicles.delete_link(engine(request), name, by=by)
    return vehicles.disable_link(engine(request), name, by=by)


@router.get("/audit", summary="Audit records (filters)")
def audit_list(
    request: Request,
    actor: str | None = Query(None, max_length=128),
    action: str | None = Query(None, max_length=64, description="exact, or a prefix ending in *"),
    target: str | None = Query(None, max_length=200),
    outcome: str | None = Query(None, pattern="^(ok|refused|failed)$"),
    since: str | None = Query(None),
    until: str | None = Query(None),
    after_seq: int | None = Query(None, ge=0, le=2**62),
    limit: int = Query(1000, ge=1, le=100_000),
) -> list[dict[str, Any]]:
    return audit.list_records(
        engine(request),
        actor=actor,
        action=action,
        target=target,
        outcome=outcome,
        since=parse_time(since, "since"),
        until=parse_time(until, "until"),
        after_seq=after_seq,
        limit=limit,
    )


@router.get("/audit/verify", summary="Verify the audit hash chain")
def audit_verify(request: Request) -> dict[str, Any]:
    return audit.verify(engine(request), key=request.app.state.approval_key).to_dict()


@router.get("/audit/head", summary="The audit head as an anchor (seq, hash) to keep elsewhere")
def audit_head(request: Request) -> dict[str, Any]:
    """For a system outside the database's reach to pull and keep: `gateway audit verify
    --anchor FILE` later shows a chain rewritten since."""
    return audit.anchor(engine(request))


@router.get("/inbox", summary="Inbox watcher state and recent receipts")
def inbox(request: Request, limit: int = Query(100, ge=1, le=5000)) -> dict[str, Any]:
    from sqlalchemy import select

    from gateway.store.service import InboxReceiptRow

    w = request.app.state.inbox
    with StoreSession(engine(request)) as s:
        rows = s.scalars(
            select(InboxReceiptRow).order_by(InboxReceiptRow.id.desc()).limit(limit)
        ).all()
        receipts = [
            {
                "file_name": r.file_name,
                "sha256": r.sha256,
                "bytes": r.size_bytes,
                "outcome": r.outcome,
                "moved_to": r.moved_to,
                "received_at": r.received_at,
                "messages": len(r.results or []),
            }
            for r in rows
        ]
    return {
        "watching": str(w.folder) if w is not None else None,
        "processed": w.processed if w is not None else 0,
        "failed": w.failed if w is not None else 0,
        "receipts": receipts,
    }
