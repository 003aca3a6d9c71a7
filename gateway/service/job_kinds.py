"""The job kinds of the service: DLI mission upload, KLV insertion, publishing.

Each assembles the format packages (only the service and the commands may): an upload runs
:class:`gateway.dli_upload.protocol.UploadClient` over UDP with an MCAP recording; KLV
insertion runs :func:`gateway.klv.st1402.insert_klv` with telemetry from a CSV (or MCAP) file;
publishing runs :func:`gateway.klv.publish.publish` to a UDP target. Every input file is a
name in the service's ``files/`` folder (no paths); every output goes to the job's folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gateway.app.jobs import JobCancelled, JobContext, register_kind
from gateway.errors import ValidationError

from .common import inside

FILES_DIR: dict[str, Path] = {}


def _input(name: Any) -> Path:
    folder = FILES_DIR.get("files")
    if folder is None:  # pragma: no cover - set by create_app
        raise ValidationError("no files folder configured", rule="service settings")
    p = inside(folder, str(name))
    if not p.is_file():
        raise ValidationError(
            f"no file {name!r} (POST /files first)", field="name", rule="file exists"
        )
    return p


def upload_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    from sqlalchemy.orm import Session

    from gateway import crd
    from gateway.app.plans import get_approved_plan
    from gateway.dli_upload.protocol import ClientConfig, UploadClient, result_json
    from gateway.dli_upload.recorder import Recorder
    from gateway.dli_upload.transport import parse_udp_url, run_client

    plan_id = int(params["plan_id"])
    vsm = parse_udp_url(str(params["vsm"]))
    with Session(ctx.engine) as s:
        plan = get_approved_plan(s, plan_id)
    text = crd.dump_string(plan)
    cfg = ClientConfig(verify=bool(params.get("verify", True)))
    state = {"done": 0, "total": 1, "phase": "start"}

    def on_progress(done: int, total: int, phase: str) -> None:
        state.update(done=done, total=max(1, total), phase=phase)

    client = UploadClient(plan, cfg, on_progress=on_progress)
    rec_path = ctx.workdir / "recording.mcap"
    rec = Recorder(rec_path, plan_crd=text, role="cucs")
    import time

    def on_tick() -> None:
        try:
            ctx.progress(state["done"] / state["total"], str(state["phase"]))
        except JobCancelled:
            client.cancel(time.monotonic())

    try:
        result = run_client(
            client, vsm, recorder=rec, timeout=float(params.get("timeout_s", 120)), on_tick=on_tick
        )
    finally:
        rec.close()
    if result.status == "cancelled" or ctx.cancelled.is_set():
        raise JobCancelled()
    doc = result_json(result)
    doc["recording"] = rec_path.name
    if not result.ok:
        raise ValidationError(
            f"upload failed: {result.message}",
            field="upload",
            rule="DLI mission upload",
            got=result.status,
        )
    return doc


def klv_insert_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    from gateway.klv.csv_source import csv_packet_source, read_telemetry_csv
    from gateway.klv.st1402 import insert_klv

    src = _input(params["video"])
    tel = _input(params["telemetry"])
    out_name = str(params.get("output") or f"{src.stem}_klv.ts")
    out = inside(ctx.workdir, out_name)
    classification = params.get("_classification")
    from gateway.model.classification import Classification, Level

    c = None
    if classification:
        c = Classification(
            level=Level[classification["level"]],
            marking=classification.get("marking", ""),
            releasable_to=list(classification.get("releasable_to", [])),
        )
    if tel.suffix.lower() == ".mcap":
        from gateway.klv.dli_mapping import telemetry_packet_source

        pff, _summary = telemetry_packet_source(tel)
    else:
        pff = csv_packet_source(read_telemetry_csv(tel), classification=c)
    total = max(1, src.stat().st_size)
    done = {"n": 0}

    def progress(n: int) -> None:
        done["n"] += n
        ctx.progress(done["n"] / total, f"{done['n']} of {total} bytes")

    rep = insert_klv(src, out, pff, progress=progress)
    d = rep.to_dict()
    d["output"] = out.name
    return d


def publish_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    import threading

    from gateway.klv.publish import publish

    name = str(params["video"])
    if name.startswith("job:"):  # an output of another job: job:ID/NAME
        from .common import safe_name

        jid, _, fname = name[4:].partition("/")
        if not jid.isdigit():
            raise ValidationError(f"bad job output {name!r}", field="video", rule="job:ID/NAME")
        src = inside(ctx.workdir.parent / jid, safe_name(fname))
        if not src.is_file():
            raise ValidationError(f"no output {name!r}", field="video", rule="file exists")
    else:
        src = _input(name)
    total = max(1, src.stat().st_size)
    done = {"n": 0}
    stop = threading.Event()

    def progress(n: int) -> None:
        done["n"] += n
        try:
            ctx.progress(done["n"] / total, f"{done['n']} bytes sent")
        except JobCancelled:
            stop.set()

    rep = publish(
        src,
        str(params["to"]),
        pace=bool(params.get("pace", True)),
        speed=float(params.get("speed", 1.0)),
        progress=progress,
        stop=stop,
    )
    if stop.is_set():
        raise JobCancelled()
    to_dict = getattr(rep, "to_dict", None)
    return to_dict() if callable(to_dict) else {"target": str(params["to"])}


def register_all() -> None:
    register_kind("upload", upload_job, "DLI mission upload of an approved plan to a VSM")
    register_kind("klv-insert", klv_insert_job, "KLV insertion (ST 1402) from telemetry")
    register_kind("publish", publish_job, "publish an MPEG-TS over UDP")
