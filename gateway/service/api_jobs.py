"""Files, uploads, video jobs, jobs and recordings."""

from __future__ import annotations

import hashlib
import os
from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field

from gateway.app import audit, jobs
from gateway.app.dissemination import (
    banner,
    check_release,
    classification_json,
    version_classification,
)
from gateway.errors import ValidationError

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
def list_files(request: Request) -> list[dict[str, Any]]:
    folder = request.app.state.files_dir
    return [
        {"name": p.name, "bytes": p.stat().st_size}
        for p in sorted(folder.iterdir())
        if p.is_file() and not p.name.startswith(".")
    ]


@router.post("/files", openapi_extra=_FILE_BODY, status_code=201, summary="Store an input file")
async def put_file(
    request: Request, name: str | None = Query(None, max_length=200, description="file name")
) -> dict[str, Any]:
    data, filename, ctype = await read_body(request)
    if ctype not in ("multipart/form-data", "application/octet-stream"):
        from .common import unsupported

        raise unsupported(ctype, ("multipart/form-data", "application/octet-stream"))
    fname = name or filename
    if not fname:
        raise ValidationError("a file name is needed (?name=)", field="name", rule="file name")
    path = inside(request.app.state.files_dir, fname)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    sha = hashlib.sha256(data).hexdigest()
    audit.append(
        engine(request),
        principal(request).name,
        "file.stored",
        target=f"file:{path.name}",
        details={"bytes": len(data), "sha256": sha},
    )
    return {"name": path.name, "bytes": len(data), "sha256": sha}


class UploadBody(BaseModel):
    plan_id: int = Field(ge=1, le=2**62)
    vsm: str = Field(min_length=8, max_length=200, description="udp://HOST:PORT of the VSM")
    verify: bool = True
    timeout_s: float = Field(120.0, gt=0, le=3600)


def _counted(request: Request, kind: str) -> None:
    request.app.state.metrics.inc("gateway_jobs_started_total", kind=kind)
    if kind == "upload":
        request.app.state.metrics.inc("gateway_uploads_started_total")


@router.post("/uploads", status_code=202, summary="Start a DLI mission upload")
def start_upload(request: Request, body: UploadBody) -> dict[str, Any]:
    """Uploads the approved version of a plan to a VSM as a background job. At most one upload
    of a plan runs at a time, across every service instance of the database (409 else)."""
    from sqlalchemy.orm import Session

    from gateway.app.plans import get_approved_version
    from gateway.store.plans import require_plan

    with Session(engine(request)) as s:
        require_plan(s, body.plan_id)  # 404 when there is no such plan
        get_approved_version(s, body.plan_id)  # 409 when it has no approved version
    job_id = request.app.state.runner.submit(
        "upload",
        body.model_dump(),
        owner=principal(request).name,
        exclusive_key=f"upload:plan:{body.plan_id}",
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
    from gateway.model.classification import Classification, Level

    if not text:
        return None
    try:
        return Classification(level=Level.parse(text), marking=text)
    except ValueError:
        raise ValidationError(
            f"unknown classification {text!r}", field="classification", got=text
        ) from None


@router.post("/video/klv-insert", status_code=202, summary="Insert KLV into a video (job)")
def klv_insert(request: Request, body: KlvInsertBody) -> dict[str, Any]:
    """The video product carries the highest classification of the telemetry's marking and
    the plan it serves; it goes into the ST 0102 security set (tag 48) of every packet."""
    from gateway.model.classification import highest

    safe_name(body.video)
    safe_name(body.telemetry)
    if body.output:
        safe_name(body.output)
    sources = [_marking(body.classification)]
    if body.plan_id is not None:
        sources.append(version_classification(engine(request), body.plan_id))
    c = highest(*sources)
    params = body.model_dump() | {"_classification": classification_json(c)}
    job_id = request.app.state.runner.submit("klv-insert", params, owner=principal(request).name)
    _counted(request, "klv-insert")
    return jobs.get_job(engine(request), job_id)


class PublishBody(BaseModel):
    video: str = Field(
        min_length=1, max_length=200, description="a file name, or job:ID/NAME (a job output)"
    )
    to: str = Field(min_length=8, max_length=200, description="udp://HOST:PORT")
    consumer: str = Field(min_length=1, max_length=128, description="registered consumer")
    pace: bool = True
    speed: float = Field(1.0, gt=0, le=100)


@router.post("/video/publish", status_code=202, summary="Publish a video to a consumer (job)")
def publish(request: Request, body: PublishBody) -> dict[str, Any]:
    """Refused (403, audited) when the consumer is cleared below the video's classification:
    the classification recorded by the KLV insertion job that made it, else UNCLASSIFIED."""
    from gateway.model.classification import Classification, Level

    c = Classification(level=Level.UNCLASSIFIED, marking="UNCLASSIFIED")
    if body.video.startswith("job:"):
        jid = body.video[4:].partition("/")[0]
        if not jid.isdigit():
            raise ValidationError(
                f"bad job output {body.video!r}", field="video", rule="job:ID/NAME"
            )
        src = jobs.get_job(engine(request), int(jid))
        mk = (src.get("params") or {}).get("_classification")
        if mk:
            c = Classification(
                level=Level[mk["level"]],
                marking=mk.get("marking", ""),
                releasable_to=list(mk.get("releasable_to", [])),
            )
    else:
        safe_name(body.video)
    p = principal(request)
    check_release(
        engine(request), c, body.consumer, actor=p.name, action="video.published", target=body.video
    )
    job_id = request.app.state.runner.submit(
        "publish", body.model_dump() | {"classification": banner(c)}, owner=p.name
    )
    _counted(request, "publish")
    return jobs.get_job(engine(request), job_id)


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
def job_outputs(request: Request, job_id: JobId) -> list[dict[str, Any]]:
    jobs.get_job(engine(request), job_id)
    folder = request.app.state.runner.workroot / str(job_id)
    if not folder.is_dir():
        return []
    return [
        {"name": p.name, "bytes": p.stat().st_size}
        for p in sorted(folder.iterdir())
        if p.is_file() and not p.name.startswith(".")
    ]


def _output(request: Request, job_id: JobId, name: str) -> FileResponse:
    from gateway.errors import StoreError

    folder = request.app.state.runner.workroot / str(job_id)
    path = inside(folder, name) if folder.is_dir() else None
    if path is None or not path.is_file():
        raise StoreError(f"job {job_id} has no output {name!r}", rule="file exists", got=name)
    media = "video/mp2t" if path.suffix == ".ts" else "application/octet-stream"
    return FileResponse(path, media_type=media, filename=path.name)


@router.get("/jobs/{job_id}/outputs/{name}", summary="Download an output of a job")
def job_output(request: Request, job_id: JobId, name: str) -> FileResponse:
    jobs.get_job(engine(request), job_id)
    return _output(request, job_id, name)


@router.get("/recordings", summary="MCAP recordings of uploads")
def recordings(request: Request) -> list[dict[str, Any]]:
    out = []
    for j in jobs.list_jobs(engine(request), kind="upload", limit=5000):
        p = request.app.state.runner.workroot / str(j["id"]) / "recording.mcap"
        if p.is_file():
            out.append(
                {
                    "job_id": j["id"],
                    "plan_id": (j["params"] or {}).get("plan_id"),
                    "name": p.name,
                    "bytes": p.stat().st_size,
                    "url": f"/uploads/{j['id']}/recording",
                }
            )
    return out
