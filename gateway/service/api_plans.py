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
from sqlalchemy.orm import Session

from gateway.app import audit, plans
from gateway.app.dissemination import banner, classification_json, export_product
from gateway.errors import ValidationError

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

    def work() -> plans.VersionRef:
        with tempfile.TemporaryDirectory(prefix="gw-plan-") as tmp:
            path = Path(tmp) / f"upload{_SUFFIXES[suffix]}"
            path.write_bytes(data)
            return plans.import_file(engine(request), path, user=p.name, plan_id=plan_id)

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


@router.get("", summary="List plans", response_model=list[dict[str, Any]])
def list_plans(request: Request) -> JSONResponse:
    return _json(plans.list_plans(engine(request)))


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
    from gateway.app.dissemination import plan_classification
    from gateway.commands._util import to_jsonable
    from gateway.store import plans as store

    # what plans.show_plan gives, with the version's plan loaded (hash verified, CRD parsed)
    # once: its classification is taken from the same object, not from a second load
    eng = engine(request)
    with Session(eng) as s:
        row = store.require_plan(s, plan_id)
        d = plans.plan_json(s, row)
        v, plan = plans.load_version(s, plan_id, version)
        d["shown_version"] = v.version
        d["plan"] = to_jsonable(plan)
    d["product_classification"] = classification_json(plan_classification(eng, plan))
    return _json(d)


@router.get("/{plan_id}/versions", summary="Versions of a plan")
def versions(request: Request, plan_id: PlanId) -> list[dict[str, Any]]:
    from gateway.store import plans as store

    with Session(engine(request)) as s:
        row = store.require_plan(s, plan_id)
        return [store.version_summary(v) for v in row.versions]


@router.get("/{plan_id}/versions/{version}", summary="One version's CRD text")
def version_content(request: Request, plan_id: PlanId, version: VersionNo) -> Response:
    text = plans.version_content(engine(request), plan_id, version)
    return Response(text, media_type="application/xml")


@router.post(
    "/{plan_id}/versions", openapi_extra=_PLAN_BODY, status_code=201, summary="Add a version"
)
async def add_version(request: Request, plan_id: PlanId) -> dict[str, Any]:
    return await _import(request, plan_id)


@router.post("/{plan_id}/revise", status_code=201, summary="New draft from the newest version")
def revise(request: Request, plan_id: PlanId) -> dict[str, Any]:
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
    ref, rep = plans.check(
        engine(request), plan_id, version=b.version, uav_usage=b.uav_usage, buffer_m=b.buffer_m
    )
    out = plans.report_json(rep)
    _audit(request, "plan.checked", ref, blocking=out["blocking"])
    return {**_ref(ref), "report": out}


class StepBody(BaseModel):
    version: int | None = Field(None, ge=1, le=2**31)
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


def _decide(request: Request, plan_id: PlanId, body: StepBody | None, approve: bool) -> Any:
    b = body or StepBody()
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
                    reason=b.reason,
                    allow_self_approval=request.app.state.settings.allow_self_approval,
                )
            else:
                ref = plans.reject(eng, plan_id, user=p.name, version=b.version, reason=b.reason)
        except Exception as exc:
            from gateway.errors import StoreError

            if isinstance(exc, StoreError) and exc.rule == "version exists" and b.version is None:
                exc.http_status = 409  # type: ignore[attr-defined]  # the plan exists: a conflict
            audit.append(
                eng,
                p.name,
                action,
                target=f"plan:{plan_id}",
                outcome="refused",
                details={"reason": str(exc)[:500], "version": b.version},
            )
            raise
        _audit(request, action, ref, reason=b.reason)
    return _ref(ref)


@router.post("/{plan_id}/approve", summary="Approve the submitted version (not its author)")
def approve(
    request: Request, plan_id: PlanId, body: StepBody | None = Body(None)
) -> dict[str, Any]:
    return _decide(request, plan_id, body, True)


@router.post("/{plan_id}/reject", summary="Reject the submitted version")
def reject(request: Request, plan_id: PlanId, body: StepBody | None = Body(None)) -> dict[str, Any]:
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
    prod = export_product(
        engine(request),
        plan_id,
        fmt,
        version=version,
        actor=principal(request).name,
        consumer=consumer,
    )
    return Response(
        prod.data,
        media_type=prod.content_type,
        headers={
            "X-Classification": banner(prod.classification),
            "Content-Disposition": f'attachment; filename="{prod.filename}"',
        },
    )
