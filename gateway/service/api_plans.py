"""Plans: create (CRD, QGroundControl, Mission Planner), from an ATO mission, check, submit,
approve, reject, versions, export in every format (marked with their classification)."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from pydantic_core import to_jsonable_python

from gateway.app import audit, plans
from gateway.app.dissemination import banner, classification_json, export_product
from gateway.errors import GatewayError, ValidationError
from gateway.store.base import StoreSession

from .common import PlanId, VersionNo, engine, principal, read_body, unsupported
from .locks import named_lock

router = APIRouter(prefix="/plans", tags=["plans"])

PLAN_TYPES = ("application/xml", "text/xml", "multipart/form-data")
_SUFFIXES = {".xml": ".xml", ".crd": ".crd", ".plan": ".plan", ".waypoints": ".waypoints"}
_PLAN_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/xml": {"schema": {"type": "string"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary"}},
                    "required": ["file"],
                }
            },
        },
    }
}


def _terrain(request: Request) -> Any:
    """The ``terrain_dir`` setting's terrain source (None: no terrain, docs/terrain.md)."""
    d = request.app.state.settings.terrain_dir
    if d is None:
        return None
    from gateway.terrain import open_terrain

    return open_terrain(d)


def _ref(ref: plans.VersionRef) -> dict[str, Any]:
    return {
        "plan_id": ref.plan_id,
        "version": ref.version,
        "status": ref.status,
        "content_sha256": ref.content_sha256,
        "notes": ref.notes,
    }


def _audit(request: Request, action: str, ref: plans.VersionRef, **details: Any) -> None:
    audit.append(
        engine(request),
        principal(request).name,
        action,
        target=f"plan:{ref.plan_id}",
        details={"version": ref.version, "status": ref.status, "sha256": ref.content_sha256}
        | details,
    )


async def _import(request: Request, plan_id: int | None) -> dict[str, Any]:
    from starlette.concurrency import run_in_threadpool

    p = principal(request)
    data, filename, ctype = await read_body(request)
    if ctype not in PLAN_TYPES:
        raise unsupported(ctype, PLAN_TYPES)
    if not data:
        raise ValidationError("empty body", field="body", rule="a plan file")
    suffix = Path(filename or "plan.xml").suffix.lower()
    if suffix not in _SUFFIXES:
        raise ValidationError(
            f"unknown plan file type {suffix!r}",
            field="file",
            expected="|".join(_SUFFIXES),
            got=suffix,
        )

    # issue 12: ?accept_loss=1 stores a lossy QGC/WPL import, ?force=1 a repeated file
    flags = {
        k: request.query_params.get(k, "").lower() in ("1", "true", "yes")
        for k in ("accept_loss", "force")
    }

    def work() -> plans.VersionRef:
        with tempfile.TemporaryDirectory(prefix="gw-plan-") as tmp:
            path = Path(tmp) / f"upload{_SUFFIXES[suffix]}"
            path.write_bytes(data)
            return plans.import_file(engine(request), path, user=p.name, plan_id=plan_id, **flags)

    with plans.issued_by(p.issued_by):  # an admin-minted token: the admin is an author too
        ref = await run_in_threadpool(work)
    _audit(request, "plan.created" if plan_id is None else "plan.version_added", ref)
    return _ref(ref)


def _json(body: Any) -> JSONResponse:
    """``body`` as the declared ``response_model`` of ``dict``/``list`` of ``Any`` would
    render it: FastAPI validates (an identity for ``Any`` values, walked all the same) and
    serializes with pydantic in JSON mode, then JSONResponse encodes. The values are plain
    but for datetimes, so only the serialization is kept: the same serializer, the same
    bytes (datetimes as pydantic writes them, NaN/inf as null)."""
    return JSONResponse(to_jsonable_python(body))


def _marked(body: Any, *markings: Any) -> JSONResponse:
    """:func:`_json` with ``X-Classification``: the highest of ``markings``."""
    from gateway.model.classification import highest

    return JSONResponse(
        to_jsonable_python(body), headers={"X-Classification": banner(highest(*markings))}
    )


@router.get("", summary="List plans", response_model=list[dict[str, Any]])
def list_plans(request: Request) -> JSONResponse:
    """Each plan with the marking of its newest version; ``X-Classification`` the highest."""
    items, marks = plans.list_plans_marked(engine(request))
    return _marked(items, *marks)


@router.post("", openapi_extra=_PLAN_BODY, status_code=201, summary="Create a plan from a file")
async def create_plan(request: Request) -> dict[str, Any]:
    """CRD XML as the body (``application/xml``), or a multipart ``file`` (``.xml``/``.crd``
    CRD, ``.plan`` QGroundControl, ``.waypoints`` Mission Planner)."""
    return await _import(request, None)


class FromMission(BaseModel):
    mission_number: str = Field(min_length=1, max_length=64)
    places: dict[str, tuple[float, float]] = Field(
        default_factory=dict, description="positions of DEPLOC/ARRLOC places: NAME: [lat, lon]"
    )
    plan_id: int | None = Field(None, ge=1, le=2**62, description="add a version to this plan")


@router.post("/from-mission", status_code=201, summary="Draft a plan for an ATO mission")
def from_mission(request: Request, body: FromMission) -> dict[str, Any]:
    from gateway.model import GeoPoint
    from gateway.planning.from_tasking import PlanningDefaults

    try:
        places = {k.upper(): GeoPoint(lat=v[0], lon=v[1]) for k, v in body.places.items()}
    except ValueError as exc:
        raise ValidationError(f"bad place: {exc}", field="places") from None
    from gateway.app.dissemination import from_mission_marked

    with plans.issued_by(principal(request).issued_by):
        ref = from_mission_marked(
            engine(request),
            body.mission_number,
            user=principal(request).name,
            defaults=PlanningDefaults(places=places),
            plan_id=body.plan_id,
        )
    _audit(request, "plan.created", ref, mission=body.mission_number)
    return _ref(ref)


@router.get(
    "/{plan_id}",
    summary="A plan, its versions and one version's content",
    response_model=dict[str, Any],
)
def show_plan(
    request: Request, plan_id: PlanId, version: int | None = Query(None, ge=1, le=2**31)
) -> JSONResponse:
    from gateway.app.dissemination import version_marking
    from gateway.app.plan_show import plan_view

    # what plans.show_plan gives, with the version's plan loaded (hash verified, CRD parsed)
    # once: its classification is taken from the same object, not from a second load
    eng = engine(request)
    with StoreSession(eng) as s:
        d, v, plan = plan_view(s.connection(), plan_id, version)
        c = version_marking(s, v, plan)
    terrain = _terrain(request)
    if terrain is not None:  # ground height and clearance per waypoint, as `plan show`
        from gateway.planning.terrain_check import waypoint_ground

        cl = request.app.state.settings.terrain_clearance_m
        frame = plans.terrain_frame(None, terrain, plan)
        d["ground"] = waypoint_ground(plan, terrain, clearance_m=cl, frame=frame)
        d["clearance_m"] = cl
    d["product_classification"] = classification_json(c)
    return _marked(d, c)


@router.get("/{plan_id}/versions", summary="Versions of a plan")
def versions(request: Request, plan_id: PlanId) -> JSONResponse:
    """Each version with its marking; ``X-Classification`` the highest of them."""
    items, marks = plans.versions_marked(engine(request), plan_id)
    return _marked(items, *marks)


@router.get("/{plan_id}/versions/{version}", summary="One version's CRD text")
def version_content(request: Request, plan_id: PlanId, version: VersionNo) -> Response:
    """The CRD text as stored (its ``CLASSIFICATION`` element carries the version's marking for
    every version stored since markings are kept), marked in ``X-Classification``, with its
    SHA-256 in ``X-Content-SHA256`` (what an approval names)."""
    from gateway.app.dissemination import version_marking
    from gateway.store import plans as store

    with StoreSession(engine(request)) as s:
        row = store.get_version(s, plan_id, version)
        text, sha = row.content, row.content_sha256
        c = version_marking(s, row, plans.parse_content(row))
    return Response(
        text,
        media_type="application/xml",
        headers={"X-Classification": banner(c), "X-Content-SHA256": sha},
    )


@router.get(
    "/{plan_id}/versions/{version}/checks",
    summary="Every deconfliction check of one version (the version's own result is frozen once "
    "submitted; later checks are kept here beside it)",
)
def version_checks(request: Request, plan_id: PlanId, version: VersionNo) -> list[dict[str, Any]]:
    return plans.list_checks(engine(request), plan_id, version)


@router.get(
    "/{plan_id}/versions/{version}/profile",
    summary="The version's vertical profile: distance against altitude, ground, airspace bands",
    response_model=dict[str, Any],
)
def version_profile(
    request: Request,
    plan_id: PlanId,
    version: VersionNo,
    consumer: str | None = Query(
        None, max_length=128, description="release to this consumer (refused if cleared below)"
    ),
) -> JSONResponse:
    """docs/terrain.md "Vertical profile": the samples along the flown path (ground heights
    from ``terrain_dir`` when it is set, else null), the waypoints, the airspace bands crossed
    and the conflicts of a fresh check (not stored), marked with the version's classification
    (``classification`` and ``X-Classification``)."""
    from gateway.app.profile import plan_profile

    st = request.app.state.settings
    terrain = _terrain(request)
    d, c = plan_profile(
        engine(request),
        plan_id,
        version,
        terrain=terrain,
        clearance_m=st.terrain_clearance_m,
        consumer=consumer,
        actor=principal(request).name,
    )
    return _marked(d, c)


@router.post(
    "/{plan_id}/versions", openapi_extra=_PLAN_BODY, status_code=201, summary="Add a version"
)
async def add_version(request: Request, plan_id: PlanId) -> dict[str, Any]:
    return await _import(request, plan_id)


@router.post("/{plan_id}/revise", status_code=201, summary="New draft from the newest version")
def revise(request: Request, plan_id: PlanId) -> dict[str, Any]:
    with plans.issued_by(principal(request).issued_by):
        ref = plans.revise(engine(request), plan_id, user=principal(request).name)
    _audit(request, "plan.revised", ref)
    return _ref(ref)


class CheckBody(BaseModel):
    version: int | None = Field(None, ge=1, le=2**31)
    uav_usage: str = Field("UAV", min_length=1, max_length=16)
    buffer_m: float = Field(0.0, ge=0, le=100_000)


@router.post("/{plan_id}/check", summary="Deconflict against the airspaces in force")
def check(request: Request, plan_id: PlanId, body: CheckBody | None = Body(None)) -> dict[str, Any]:
    b = body or CheckBody()
    st = request.app.state.settings
    terrain = _terrain(request)
    ref, rep = plans.check(
        engine(request),
        plan_id,
        version=b.version,
        uav_usage=b.uav_usage,
        buffer_m=b.buffer_m,
        user=principal(request).name,
        terrain=terrain,
        clearance_m=st.terrain_clearance_m,
    )
    out = plans.report_json(rep)
    out["terrain"] = (
        {"terrain_dir": str(st.terrain_dir), "clearance_m": st.terrain_clearance_m}
        if terrain is not None
        else {"terrain_dir": None, "note": "no terrain_dir: no terrain clearance check"}
    )
    _audit(request, "plan.checked", ref, blocking=out["blocking"])
    return {**_ref(ref), "report": out}


class StepBody(BaseModel):
    version: int | None = Field(None, ge=1, le=2**31)
    reason: str | None = Field(None, max_length=2000)


class DecisionBody(BaseModel):
    """An approval or rejection names exactly what was reviewed."""

    version: int = Field(ge=1, le=2**31, description="the version reviewed")
    sha256: str = Field(
        min_length=64,
        max_length=64,
        pattern=r"^[0-9a-fA-F]{64}$",
        description="SHA-256 of the content reviewed",
    )
    reason: str | None = Field(None, max_length=2000)


@router.post("/{plan_id}/submit", summary="Submit a draft for approval (freezes it)")
def submit(request: Request, plan_id: PlanId, body: StepBody | None = Body(None)) -> dict[str, Any]:
    b = body or StepBody()
    with named_lock(engine(request), f"plan:{plan_id}"):
        ref = plans.submit(
            engine(request), plan_id, user=principal(request).name, version=b.version
        )
    _audit(request, "plan.submitted", ref)
    return _ref(ref)


def _decide(request: Request, plan_id: PlanId, body: DecisionBody, approve: bool) -> Any:
    b = body
    p = principal(request)
    eng = engine(request)
    action = "plan.approved" if approve else "plan.rejected"
    # one decision per plan at a time, across every instance of the database
    with named_lock(eng, f"plan:{plan_id}"):
        try:
            if approve:
                ref = plans.approve(
                    eng,
                    plan_id,
                    user=p.name,
                    version=b.version,
                    sha256=b.sha256,
                    reason=b.reason,
                    allow_self_approval=request.app.state.settings.allow_self_approval,
                    issued_by=p.issued_by,
                    key=request.app.state.approval_key,
                )
            else:
                ref = plans.reject(
                    eng, plan_id, user=p.name, version=b.version, sha256=b.sha256, reason=b.reason
                )
        except GatewayError as exc:  # refused (a bug is not audited as a refusal: it raises)
            audit.append(
                eng,
                p.name,
                action,
                target=f"plan:{plan_id}",
                outcome="refused",
                details={
                    "reason": str(exc)[:500],
                    "version": b.version,
                    "sha256": b.sha256,
                    "token_issued_by": p.issued_by,
                },
            )
            raise
        _audit(request, action, ref, reason=b.reason, token_issued_by=p.issued_by)
    return _ref(ref)


@router.post(
    "/{plan_id}/approve", summary="Approve the version and content reviewed (not by an author)"
)
def approve(request: Request, plan_id: PlanId, body: DecisionBody) -> dict[str, Any]:
    """The body names the version and the SHA-256 of the content reviewed (422 without them,
    409 when they are not that version's). The approval is sealed (HMAC-SHA256)."""
    return _decide(request, plan_id, body, True)


@router.post("/{plan_id}/reject", summary="Reject the version and content reviewed")
def reject(request: Request, plan_id: PlanId, body: DecisionBody) -> dict[str, Any]:
    return _decide(request, plan_id, body, False)


@router.get("/{plan_id}/classification", summary="The classification a product of it carries")
def classification(
    request: Request, plan_id: PlanId, version: int | None = Query(None, ge=1, le=2**31)
) -> dict[str, Any]:
    from gateway.app.dissemination import version_classification

    return classification_json(version_classification(engine(request), plan_id, version))


@router.get("/{plan_id}/export/{fmt}", summary="Export: crd (approved only), kml, geojson, png")
def export(
    request: Request,
    plan_id: PlanId,
    fmt: str,
    version: int | None = Query(None, ge=1, le=2**31),
    consumer: str | None = Query(
        None, max_length=128, description="release to this consumer (refused if cleared below)"
    ),
) -> Response:
    st = request.app.state.settings
    prod = export_product(
        engine(request),
        plan_id,
        fmt,
        version=version,
        actor=principal(request).name,
        consumer=consumer,
        key=request.app.state.approval_key,
        terrain=_terrain(request),
        clearance_m=st.terrain_clearance_m,
    )
    return Response(
        prod.data,
        media_type=prod.content_type,
        headers={
            "X-Classification": banner(prod.classification),
            "X-Plan-Version": str(prod.version),
            "X-Content-SHA256": prod.content_sha256 or "",
            "Content-Disposition": f'attachment; filename="{prod.filename}"',
        },
    )
