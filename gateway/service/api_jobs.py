"""Files, uploads, video jobs, jobs and recordings."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.encoders import jsonable_encoder
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, Field

from gateway.app import audit, jobs, products
from gateway.app.dissemination import (
    banner,
    check_release,
    classification_json,
)
from gateway.errors import ValidationError
from gateway.store.base import StoreSession

from .common import JobId, engine, inside, principal, read_body, safe_name

router = APIRouter(tags=["jobs"])

_FILE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary"}},
                    "required": ["file"],
                }
            },
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
        },
    }
}


@router.get("/files", summary="Input files (videos, telemetry) held by the service")
def list_files(request: Request) -> JSONResponse:
    """Each file with its SHA-256 and marking (``declared`` false: stored before markings
    were kept; it cannot be published or used until declared); ``X-Classification`` the
    highest of the declared files' markings."""
    from gateway.app.dissemination import response_marking

    items = products.list_files(engine(request), request.app.state.files_dir)
    return JSONResponse(
        jsonable_encoder(items),
        headers={"X-Classification": response_marking([d["classification"] for d in items])},
    )


@router.post("/files", openapi_extra=_FILE_BODY, status_code=201, summary="Store an input file")
async def put_file(
    request: Request,
    name: str | None = Query(None, max_length=200, description="file name"),
    classification: str | None = Query(
        None,
        max_length=200,
        description="its marking (required): SECRET, NATO SECRET, SECRET//REL TO GBR, USA ...",
    ),
) -> JSONResponse:
    """A file must be declared with a marking. Its marking is the highest of the declared one,
    the ST 0102 marking embedded in a transport stream, and that of a known product (a job
    output, a recording, an export) or stored file with the same bytes. A name already stored
    is refused (409): files are never overwritten."""
    from starlette.concurrency import run_in_threadpool

    from gateway.app.dissemination import parse_marking

    data, filename, ctype = await read_body(request)
    if ctype not in ("multipart/form-data", "application/octet-stream"):
        from .common import unsupported

        raise unsupported(ctype, ("multipart/form-data", "application/octet-stream"))
    fname = name or filename
    if not fname:
        raise ValidationError("a file name is needed (?name=)", field="name", rule="file name")
    path = inside(request.app.state.files_dir, fname)
    if not classification:
        raise ValidationError(
            "a file must be declared with its marking (?classification=)",
            field="classification",
            rule="every file put into the service is declared with a marking",
        )
    declared = parse_marking(classification)
    d = await run_in_threadpool(
        products.store_file,
        engine(request),
        request.app.state.files_dir,
        path,
        data,
        declared,
        by=principal(request).name,
    )
    return JSONResponse(
        jsonable_encoder(d), status_code=201, headers={"X-Classification": d["banner"]}
    )


class UploadBody(BaseModel):
    plan_id: int = Field(ge=1, le=2**62)
    vehicle: str | None = Field(
        None,
        min_length=1,
        max_length=128,
        description="the registered, enabled vehicle link to upload to (GET /vehicles)",
    )
    vsm: str | None = Field(
        None,
        min_length=8,
        max_length=200,
        description="test ranges only (admin, with test_range_reason): udp://HOST:PORT of a "
        "VSM that is no registered link",
    )
    test_range_reason: str | None = Field(
        None,
        min_length=3,
        max_length=500,
        description="why an admin uploads to an unregistered address (audited)",
    )
    verify: bool = True
    timeout_s: float = Field(120.0, gt=0, le=3600)


def _counted(request: Request, kind: str) -> None:
    request.app.state.metrics.inc("gateway_jobs_started_total", kind=kind)
    if kind == "upload":
        request.app.state.metrics.inc("gateway_uploads_started_total")


def _upload_target(request: Request, body: UploadBody) -> dict[str, Any]:
    """Where the upload goes, as the job's parameters keep it: the registered, enabled link
    ``vehicle`` (404 unknown, 409 disabled, audited), or, for an admin only, a raw ``vsm``
    address with a reason (the test-range override of docs/decisions.md: audited; any other
    role is refused, 403, audited)."""
    from gateway.app import vehicles
    from gateway.errors import StoreError

    p = principal(request)
    eng = engine(request)
    if (body.vehicle is None) == (body.vsm is None):
        raise ValidationError(
            "name the vehicle link to upload to (vehicle), or, an admin on a test range, a "
            "VSM address (vsm) with test_range_reason; not both",
            field="vehicle",
            rule="an upload goes to one registered vehicle link",
            expected="vehicle: NAME (GET /vehicles)",
        )
    target = f"plan:{body.plan_id}"
    if body.vehicle is not None:
        if body.test_range_reason is not None:
            raise ValidationError(
                "test_range_reason goes with vsm (a registered link needs no override)",
                field="test_range_reason",
                rule="the test-range override is for unregistered addresses",
            )
        try:
            return vehicles.upload_params(vehicles.usable_link(eng, body.vehicle))
        except StoreError as exc:
            if exc.rule == vehicles.NOT_REGISTERED:
                raise
            audit.append(
                eng,
                p.name,
                "upload.refused",
                target=target,
                outcome="refused",
                details={"vehicle": body.vehicle, "reason": exc.message},
            )
            raise
    address = vehicles.check_address(body.vsm)
    if p.role != "admin" or not body.test_range_reason:
        reason = (
            "an upload goes to a registered vehicle link; a raw address is an admin's "
            "test-range override, with test_range_reason"
        )
        audit.append(
            eng,
            p.name,
            "upload.refused",
            target=target,
            outcome="refused",
            details={"vsm": address, "role": p.role, "reason": reason},
        )
        raise vehicles.UploadTargetRefused(
            f"{p.role} {p.name} may not upload to the unregistered address {address}: {reason}",
            field="vsm",
            rule="uploads go to registered vehicle links (docs/decisions.md)",
            expected="vehicle: NAME (GET /vehicles)",
            got=address,
        )
    audit.append(
        eng,
        p.name,
        "upload.test_range_override",
        target=target,
        details={"vsm": address, "reason": body.test_range_reason},
    )
    return {"vehicle": None, "vsm": address, "test_range_reason": body.test_range_reason}


@router.post("/uploads", status_code=202, summary="Start a DLI mission upload")
def start_upload(request: Request, body: UploadBody) -> dict[str, Any]:
    """Uploads the approved version of a plan to a registered, enabled vehicle link
    (``vehicle``) as a background job; the job's parameters (and its audit record
    ``job.upload.started``) name the link with its address and DLI IDs. A raw ``vsm`` address
    is an admin's audited test-range override (with ``test_range_reason``), refused to every
    other role (403). At most one upload of a plan, and one to a vehicle (its VSM address),
    runs at a time, across every service instance of the database (409 else)."""

    from gateway.app.plans import get_approved_version
    from gateway.store.plans import require_plan

    with StoreSession(engine(request)) as s:
        require_plan(s, body.plan_id)  # 404 when there is no such plan
        # 409 when it has no approved version, or its seal does not hold
        row = get_approved_version(s, body.plan_id, key=request.app.state.approval_key)
        pinned = {"plan_version": row.version, "content_sha256": row.content_sha256}
    where = _upload_target(request, body)
    params = body.model_dump(exclude={"vehicle", "vsm", "test_range_reason"}) | where | pinned
    job_id = request.app.state.runner.submit(
        "upload",
        params,
        owner=principal(request).name,
        # one upload at a time per plan, and per vehicle: two missions sent to one VSM at once
        # would interleave their #13001-#13006 sequences (keyed by the address, so that two
        # links naming one VSM, or a test-range address, are the same vehicle)
        exclusive_key=[f"upload:plan:{body.plan_id}", f"upload:vsm:{where['vsm']}"],
    )
    _counted(request, "upload")
    return jobs.get_job(engine(request), job_id)


@router.get("/uploads/{job_id}", summary="Progress and result of an upload")
def get_upload(request: Request, job_id: JobId) -> dict[str, Any]:
    return _job_of_kind(request, job_id, "upload")


def _job_of_kind(request: Request, job_id: JobId, kind: str) -> dict[str, Any]:
    d = jobs.get_job(engine(request), job_id)
    if d["kind"] != kind:
        from gateway.errors import StoreError

        raise StoreError(f"job {job_id} is not an {kind}", rule="job exists", got=d["kind"])
    return d


@router.post("/uploads/{job_id}/cancel", summary="Cancel an upload")
def cancel_upload(request: Request, job_id: JobId) -> dict[str, Any]:
    _job_of_kind(request, job_id, "upload")
    return request.app.state.runner.cancel(job_id, by=principal(request).name)


@router.get("/uploads/{job_id}/recording", summary="The MCAP recording of an upload")
def upload_recording(request: Request, job_id: JobId) -> FileResponse:
    _job_of_kind(request, job_id, "upload")
    return _output(request, job_id, "recording.mcap")


class KlvInsertBody(BaseModel):
    video: str = Field(min_length=1, max_length=200, description="input MPEG-TS (files/)")
    telemetry: str = Field(min_length=1, max_length=200, description="telemetry CSV or MCAP")
    output: str | None = Field(None, max_length=200)
    plan_id: int | None = Field(None, ge=1, le=2**62, description="plan the video serves")
    classification: str | None = Field(
        None, max_length=64, description="marking of the telemetry (else UNCLASSIFIED)"
    )


def _marking(text: str | None) -> Any:
    from gateway.app.dissemination import parse_marking

    if not text:
        return None
    return parse_marking(text)


@router.post("/video/klv-insert", status_code=202, summary="Insert KLV into a video (job)")
def klv_insert(request: Request, body: KlvInsertBody) -> dict[str, Any]:
    """The video product carries the highest classification of its input video's and
    telemetry's markings (as stored: declared files only, 403 else), the given telemetry
    marking and the plan it serves; it goes into the ST 0102 security set (tag 48) of every
    packet, and the output is registered with it (its downloads and republications keep it)."""
    from gateway.model.classification import highest

    p = principal(request)
    eng = engine(request)
    folder = request.app.state.files_dir
    video_c, video_sha = products.file_marking(
        eng, inside(folder, body.video), actor=p.name, action="video.klv-insert"
    )
    tel_c, tel_sha = products.file_marking(
        eng, inside(folder, body.telemetry), actor=p.name, action="video.klv-insert"
    )
    if body.output:
        safe_name(body.output)
    sources = [video_c, tel_c, _marking(body.classification)]
    pinned: dict[str, Any] = {}
    if body.plan_id is not None:
        pinned, plan_c = _approved_plan_marking(request, body.plan_id)
        sources.append(plan_c)
    c = highest(*sources)
    params = (
        body.model_dump()
        | pinned
        | {
            "_classification": classification_json(c),
            "_inputs": {"video": video_sha, "telemetry": tel_sha},
        }
    )
    job_id = request.app.state.runner.submit("klv-insert", params, owner=p.name)
    _counted(request, "klv-insert")
    return jobs.get_job(eng, job_id)


class StillBody(BaseModel):
    video: str = Field(
        min_length=1, max_length=200, description="a file name, or job:ID/NAME (a job output)"
    )
    frame: int | None = Field(None, ge=0, le=10_000_000, description="frame index")
    at: float | None = Field(None, ge=0, le=1e7, description="seconds after the first frame")
    every: float | None = Field(None, gt=0, le=86400, description="batch: one still every s")
    plan_id: int | None = Field(None, ge=1, le=2**62, description="plan the video serves")
    classification: str | None = Field(None, max_length=64, description="marking of the product")


@router.post("/video/still", status_code=202, summary="NSIF 2.1 stills of a video (job)")
def still(request: Request, body: StillBody) -> dict[str, Any]:
    """The still carries the highest of the input video's marking (as stored: a declared
    file or a marked job output, 403 else), the marking given and the plan's
    (docs/terrain.md); its outputs are registered with it."""
    from gateway.model.classification import highest

    if sum(v is not None for v in (body.frame, body.at, body.every)) > 1:
        raise ValidationError("give one of frame, at, every", field="frame/at/every")
    p = principal(request)
    video_c, sha = _video_marking(request, body.video, actor=p.name, action="video.still")
    sources = [video_c, _marking(body.classification)]
    if body.plan_id is not None:
        sources.append(_approved_plan_marking(request, body.plan_id)[1])
    c = highest(*sources)
    params = body.model_dump() | {
        "_marking": c.level.name.replace("_", " "),
        "_classification": classification_json(c),
        "sha256": sha,
    }
    job_id = request.app.state.runner.submit("klv-still", params, owner=p.name)
    _counted(request, "klv-still")
    return jobs.get_job(engine(request), job_id)


def _consumer_to() -> Any:
    """The ``to`` of a product sent to a consumer (checked by :func:`_consumer_endpoint`)."""
    return Field(
        None,
        min_length=8,
        max_length=200,
        description="udp://HOST:PORT: one of the consumer's registered endpoints (default: its "
        "only one)",
    )


class PublishBody(BaseModel):
    video: str = Field(
        min_length=1, max_length=200, description="a file name, or job:ID/NAME (a job output)"
    )
    to: str | None = _consumer_to()
    consumer: str = Field(min_length=1, max_length=128, description="registered consumer")
    pace: bool = True
    speed: float = Field(1.0, gt=0, le=100)


def _job_output_path(request: Request, video: str) -> tuple[int, Any]:
    from .common import parse_job_ref

    jid, fname = parse_job_ref(video)
    folder = request.app.state.runner.workroot / str(jid)
    return jid, inside(folder, fname)


def _approved_plan_marking(request: Request, plan_id: int) -> tuple[dict[str, Any], Any]:
    """The version a video product serves (only an approved, sealed one: 409 else) as
    ``{plan_version, content_sha256}``, and its marking, from one read."""

    from gateway.app.dissemination import version_marking
    from gateway.app.plans import approved_release

    with StoreSession(engine(request)) as s:
        row, plan, _ = approved_release(s, plan_id, key=request.app.state.approval_key)
        pinned = {"plan_version": row.version, "content_sha256": row.content_sha256}
        return pinned, version_marking(s, row, plan)


def _video_marking(
    request: Request, video: str, *, actor: str, action: str, consumer: str | None = None
) -> tuple[Any, str]:
    """(marking, SHA-256) of a video a job will read: a job output (``job:ID/NAME``) as
    registered, or a stored file as declared; an unmarked output or an undeclared file is
    refused (403, audited)."""
    from gateway.app.dissemination import DisseminationRefused
    from gateway.errors import StoreError

    eng = engine(request)
    if not video.startswith("job:"):
        path = inside(request.app.state.files_dir, video)
        return products.file_marking(eng, path, actor=actor, action=action)
    jid, path = _job_output_path(request, video)
    jobs.get_job(eng, jid)  # 404 for no such job
    if not path.is_file():
        raise StoreError(f"no output {video!r}", rule="file exists", got=video)
    c = output_marking(request, jid, path.name)
    if c is None:
        audit.append(
            eng,
            actor,
            action,
            target=video,
            outcome="refused",
            details={"consumer": consumer, "reason": "the output has no marking"},
        )
        raise DisseminationRefused(
            f"{video} has no recorded marking: nothing is made or sent from it",
            field="video",
            rule="only a marked product is used or published",
            got=video,
        )
    return c, products.sha256_file(path)


def output_marking(request: Request, job_id: int, name: str) -> Any:
    """The marking of a job's output: as registered when the job made it; for outputs made
    before the registry, the marking the job recorded (KLV insertion) or its plan's (upload
    recording); None when nothing says it."""
    from gateway.app.dissemination import version_classification
    from gateway.store.convert import classification_from_json

    c = products.origin_marking(engine(request), f"job:{job_id}/{name}")
    if c is not None:
        return c
    d = jobs.get_job(engine(request), job_id)
    params = d.get("params") or {}
    mk = classification_from_json(params.get("_classification"))
    if mk is not None:
        return mk
    if d["kind"] == "upload" and params.get("plan_id"):
        pinned = params.get("plan_version")
        return version_classification(
            engine(request), int(params["plan_id"]), int(pinned) if pinned else None
        )
    return None


def _consumer_endpoint(
    request: Request,
    info: dict[str, Any],
    consumer: str,
    to: str | None,
    *,
    actor: str,
    action: str,
    target: str,
) -> str:
    """The endpoint a product goes to: ``to`` (normalised) when it is one of the consumer's
    registered endpoints, or its only one when ``to`` is not given; anything else is refused
    (403, audited; 400 when there is no single default)."""
    from gateway.app.dissemination import DisseminationRefused
    from gateway.app.users import normalise_endpoint

    registered: list[str] = list(info.get("endpoints") or [])
    if to is None:
        if len(registered) != 1:
            raise ValidationError(
                f"consumer {consumer} has {len(registered)} registered endpoints: name one in 'to'",
                field="to",
                rule="a product goes to one of the consumer's registered endpoints",
                expected="|".join(registered) or "(register one: consumers add --endpoint)",
            )
        return registered[0]
    norm = normalise_endpoint(to, field="to")
    if norm not in registered:
        reason = (
            f"{norm} is not a registered endpoint of consumer {consumer} "
            f"({', '.join(registered) or 'none registered'})"
        )
        audit.append(
            engine(request),
            actor,
            action,
            target=target,
            outcome="refused",
            details={"consumer": consumer, "to": to, "reason": reason},
        )
        raise DisseminationRefused(
            f"{target} may not go to {to}: {reason}",
            field="to",
            rule="a product goes to one of the consumer's registered endpoints only",
            expected="|".join(registered) or None,
            got=to,
        )
    return norm


@router.post("/video/publish", status_code=202, summary="Publish a video to a consumer (job)")
def publish(request: Request, body: PublishBody) -> dict[str, Any]:
    """Refused (403, audited) when the consumer may not receive the video (its level or REL TO
    list: the marking of the job output as registered, or of the stored file; an undeclared
    file is never published), or when ``to`` is not one of the consumer's registered
    endpoints. The job sends exactly the bytes checked (their SHA-256 is checked again)."""
    p = principal(request)
    eng = engine(request)
    c, sha = _video_marking(
        request, body.video, actor=p.name, action="video.published", consumer=body.consumer
    )
    info = check_release(
        eng, c, body.consumer, actor=p.name, action="video.published", target=body.video
    )
    to = _consumer_endpoint(
        request,
        info,
        body.consumer,
        body.to,
        actor=p.name,
        action="video.published",
        target=body.video,
    )
    target = body.to if body.to is not None else to
    params = body.model_dump() | {
        "to": target,
        "classification": banner(c),
        "_classification": classification_json(c),
        "sha256": sha,
    }
    job_id = request.app.state.runner.submit("publish", params, owner=p.name)
    _counted(request, "publish")
    return jobs.get_job(eng, job_id)


@router.get("/jobs", summary="Background jobs")
def list_jobs(
    request: Request,
    state: str | None = Query(None, pattern="^(queued|running|succeeded|failed|cancelled)$"),
    kind: str | None = Query(None, max_length=32),
    limit: int = Query(200, ge=1, le=5000),
) -> list[dict[str, Any]]:
    return jobs.list_jobs(engine(request), state=state, kind=kind, limit=limit)


class JobBody(BaseModel):
    kind: str = Field(pattern="^sleep$", description="diagnostic kinds only")
    params: dict[str, float] = Field(default_factory=dict)


@router.post("/jobs", status_code=202, summary="Start a diagnostic job (admin)")
def start_job(request: Request, body: JobBody) -> dict[str, Any]:
    job_id = request.app.state.runner.submit(
        body.kind, dict(body.params), owner=principal(request).name
    )
    _counted(request, body.kind)
    return jobs.get_job(engine(request), job_id)


@router.get("/jobs/{job_id}", summary="One job: state, progress, result")
def get_job(request: Request, job_id: JobId) -> dict[str, Any]:
    return jobs.get_job(engine(request), job_id)


@router.post("/jobs/{job_id}/cancel", summary="Cancel a job")
def cancel_job(request: Request, job_id: JobId) -> dict[str, Any]:
    return request.app.state.runner.cancel(job_id, by=principal(request).name)


@router.get("/jobs/{job_id}/outputs", summary="Output files of a job")
def job_outputs(request: Request, job_id: JobId) -> JSONResponse:
    """Each output with its marking; ``X-Classification`` the highest of them."""
    from gateway.model.classification import highest

    jobs.get_job(engine(request), job_id)
    folder = request.app.state.runner.workroot / str(job_id)
    out: list[dict[str, Any]] = []
    marks = []
    if folder.is_dir():
        for f in sorted(folder.iterdir()):
            if not f.is_file() or f.name.startswith("."):
                continue
            c = output_marking(request, job_id, f.name)
            marks.append(c)
            out.append(
                {
                    "name": f.name,
                    "bytes": f.stat().st_size,
                    "classification": classification_json(c) if c is not None else None,
                }
            )
    return JSONResponse(out, headers={"X-Classification": banner(highest(*marks))})


def _marked_output(request: Request, job_id: JobId, name: str) -> tuple[Path, Any]:
    """A job output's path and its recorded marking: 404 when there is no such output, 409
    when it has no recorded marking (it is not served, nor is anything read from it)."""
    from gateway.errors import StoreError

    folder = request.app.state.runner.workroot / str(job_id)
    path = inside(folder, name) if folder.is_dir() else None
    if path is None or not path.is_file():
        raise StoreError(f"job {job_id} has no output {name!r}", rule="file exists", got=name)
    c = output_marking(request, job_id, path.name)
    if c is None:
        raise StoreError(
            f"job {job_id}'s output {name!r} has no recorded marking",
            field="status",
            rule="every read carries the marking",
            got=name,
        )
    return path, c


def _output(request: Request, job_id: JobId, name: str) -> FileResponse:
    """A job output with its marking (``X-Classification``); one without a recorded marking
    is not served (409)."""
    path, c = _marked_output(request, job_id, name)
    media = "video/mp2t" if path.suffix == ".ts" else "application/octet-stream"
    return FileResponse(
        path, media_type=media, filename=path.name, headers={"X-Classification": banner(c)}
    )


@router.get("/jobs/{job_id}/outputs/{name}", summary="Download an output of a job")
def job_output(request: Request, job_id: JobId, name: str) -> FileResponse:
    jobs.get_job(engine(request), job_id)
    return _output(request, job_id, name)


@router.get(
    "/jobs/{job_id}/outputs/{name}/track",
    summary="Platform track and sensor footprints of a KLV video output",
)
def job_output_track(
    request: Request,
    job_id: JobId,
    name: str,
    max_samples: int = Query(2000, ge=2, le=2000, description="at most this many samples"),
) -> JSONResponse:
    """The ST 0601 track of a job's transport-stream output (gateway/app/video_track.py),
    decimated evenly in time, with the output's marking (``X-Classification`` and the
    ``classification`` field) and the same refusals as its download (404, 409 when the
    output has no recorded marking); 422 when it is not a TS or has no KLV track."""
    from gateway.app.video_track import read_track

    jobs.get_job(engine(request), job_id)
    path, c = _marked_output(request, job_id, name)
    track = read_track(path, source=f"job:{job_id}/{path.name}", max_samples=max_samples)
    body = {"classification": classification_json(c)} | track
    return JSONResponse(jsonable_encoder(body), headers={"X-Classification": banner(c)})


@router.get("/recordings", summary="MCAP recordings of uploads")
def recordings(request: Request) -> JSONResponse:
    """Each recording with its marking; ``X-Classification`` the highest of them."""
    from gateway.model.classification import highest

    out = []
    marks = []
    for j in jobs.list_jobs(engine(request), kind="upload", limit=5000):
        p = request.app.state.runner.workroot / str(j["id"]) / "recording.mcap"
        if p.is_file():
            c = output_marking(request, j["id"], p.name)
            marks.append(c)
            out.append(
                {
                    "classification": classification_json(c) if c is not None else None,
                    "job_id": j["id"],
                    "plan_id": (j["params"] or {}).get("plan_id"),
                    "name": p.name,
                    "bytes": p.stat().st_size,
                    "url": f"/uploads/{j['id']}/recording",
                }
            )
    return JSONResponse(
        jsonable_encoder(out), headers={"X-Classification": banner(highest(*marks))}
    )


class TakBody(BaseModel):
    consumer: str = Field(min_length=1, max_length=128, description="registered consumer (TAK)")
    to: str | None = _consumer_to()
    telemetry: str = Field(
        min_length=8,
        max_length=200,
        description="udp://HOST:PORT the service receives DLI telemetry on (port 1024..65535)",
    )
    classification: str | None = Field(
        None, max_length=64, description="marking of the telemetry (else UNCLASSIFIED)"
    )
    uid: str = Field("gateway.uav.1", min_length=1, max_length=100, pattern=r"^[A-Za-z0-9._:-]+$")
    callsign: str | None = Field(None, min_length=1, max_length=64)
    video: str | None = Field(
        None,
        max_length=200,
        pattern=r"^[a-z][a-z0-9+.-]*://[^\s<>\"'&]+$",
        description="the published KLV stream TAK opens (a __video link)",
    )
    plan: int | None = Field(None, ge=1, le=2**62, description="an approved plan: its route")
    airspaces: bool = Field(False, description="the airspaces of the ACO in force, as shapes")
    rate: float = Field(1.0, gt=0, le=50, description="vehicle events per second")
    shapes_every: float = Field(30.0, ge=1, le=3600, description="resend shapes every S s")
    events_every: float = Field(
        0.0, ge=0, le=3600, description="also write vehicle.position events to the feed (s)"
    )
    duration: float | None = Field(
        None, gt=0, le=7 * 86400, description="stop after S s (default: until cancelled)"
    )
    geoid_offset: float = Field(0.0, ge=-200, le=200, description="HAE - MSL, m")
    terrain: float = Field(0.0, ge=-500, le=9000, description="terrain height, m MSL")


@router.post("/tak", status_code=202, summary="Cursor-on-Target to a TAK consumer (job)")
def start_tak(request: Request, body: TakBody) -> dict[str, Any]:
    """A TAK output run by the service: CoT from live DLI telemetry (and the route of an
    approved plan, the airspaces of the ACO in force) to one of a registered consumer's
    endpoints. Refused (403, audited) when the consumer may not receive the telemetry's
    marking, the plan's or the ACO's, or when ``to`` is not one of its endpoints; once running,
    no event above the consumer's clearance is sent. Cancel it with ``POST /jobs/ID/cancel``."""
    from gateway.app.tak import aco_in_force
    from gateway.app.users import normalise_endpoint
    from gateway.model.classification import Classification, Level

    p = principal(request)
    eng = engine(request)
    telemetry = normalise_endpoint(body.telemetry, field="telemetry")
    port = int(telemetry.rsplit(":", 1)[1])
    if port < 1024:
        raise ValidationError(
            "the telemetry port must be an unprivileged one",
            field="telemetry",
            rule="port 1024..65535",
            got=body.telemetry,
        )
    tel_c = _marking(body.classification) or Classification(level=Level.UNCLASSIFIED)
    target = f"tak:{body.uid}"
    shown: list[tuple[str, Any]] = [("telemetry", tel_c)]
    pinned: dict[str, Any] = {}
    if body.plan is not None:
        pinned, plan_c = _approved_plan_marking(request, body.plan)
        shown.append((f"plan {body.plan}", plan_c))
    if body.airspaces:
        shown.append(("ACO", aco_in_force(eng)[1]))
    info: dict[str, Any] = {}
    for what, c in shown:
        info = check_release(
            eng, c, body.consumer, actor=p.name, action="tak.started", target=f"{target} {what}"
        )
    to = _consumer_endpoint(
        request, info, body.consumer, body.to, actor=p.name, action="tak.started", target=target
    )
    params = (
        body.model_dump()
        | pinned
        | {
            "to": to,
            "telemetry": telemetry,
            "classification": banner(tel_c),
            "_classification": classification_json(tel_c),
            "_max_level": info["clearance"],
        }
    )
    job_id = request.app.state.runner.submit("tak", params, owner=p.name)
    _counted(request, "tak")
    audit.append(
        eng, p.name, "tak.started", target=target, details={"consumer": body.consumer, "to": to}
    )
    return jobs.get_job(eng, job_id)
