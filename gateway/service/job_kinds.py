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
from gateway.store.base import StoreSession

from .common import inside

FILES_DIR: dict[str, Path] = {}
#: the approval-seal key of the service ("key"), set by create_app
APPROVAL_KEY: dict[str, bytes] = {}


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


def _check_sha(path: Path, expected: Any, what: str) -> None:
    """The bytes a job uses are those checked when it was asked (their SHA-256)."""
    if not expected:
        return
    from gateway.app.products import sha256_file

    if sha256_file(path) != expected:
        raise ValidationError(
            f"{what} {path.name!r} is no longer the file checked when the job was asked",
            field=what,
            rule="a job uses exactly the bytes whose marking was checked",
            expected=str(expected),
        )


def _marking_metadata(c: Any) -> dict[str, str]:
    from gateway.model.classification import banner

    return {
        "banner": banner(c),
        "level": c.level.name,
        "releasable_to": ", ".join(c.releasable_to),
        "not_releasable": "true" if c.not_releasable else "false",
        "caveats": "//".join(c.caveats),
    }


def upload_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:

    from gateway.app.plans import approved_release
    from gateway.app.vehicles import check_still_usable
    from gateway.dli_upload.protocol import ClientConfig, UploadClient, UploadStatus, result_json
    from gateway.dli_upload.recorder import Recorder
    from gateway.dli_upload.transport import parse_udp_url, run_client

    plan_id = int(params["plan_id"])
    # the vehicle link it was accepted for: still registered, enabled, at the same address
    check_still_usable(ctx.engine, params)
    vsm = parse_udp_url(str(params["vsm"]))
    from gateway.app.dissemination import version_marking
    from gateway.app.products import register_product_file

    pinned = params.get("plan_version")
    with StoreSession(ctx.engine) as s:
        # the version pinned when the upload was accepted, its seal checked again now: its
        # stored bytes are what is recorded and sent, under the marking of that one read
        row, plan, _data = approved_release(
            s, plan_id, int(pinned) if pinned else None, key=APPROVAL_KEY.get("key")
        )
        version, sha, text = row.version, row.content_sha256, row.content
        marking = version_marking(s, row, plan)
    want = params.get("content_sha256")
    if want and want != sha:
        raise ValidationError(
            f"plan {plan_id} version {version} content changed since the upload was accepted",
            field="content_sha256",
            rule="the upload sends the content that was approved",
            expected=want,
            got=sha,
        )
    ids = {k: int(params[k]) for k in ("vsm_id", "cucs_id") if params.get(k) is not None}
    cfg = ClientConfig(verify=bool(params.get("verify", True)), **ids)
    state = {"done": 0, "total": 1, "phase": "start"}

    def on_progress(done: int, total: int, phase: str) -> None:
        state.update(done=done, total=max(1, total), phase=phase)

    client = UploadClient(plan, cfg, on_progress=on_progress)
    rec_path = ctx.workdir / "recording.mcap"
    rec = Recorder(rec_path, plan_crd=text, role="cucs")
    rec.add_metadata("classification", _marking_metadata(marking))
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
        register_product_file(
            ctx.engine, rec_path, "recording", f"job:{ctx.job_id}/{rec_path.name}", marking
        )
    if result.status == UploadStatus.CANCELLED or ctx.cancelled.is_set():
        raise JobCancelled()
    doc = result_json(result)
    doc["recording"] = rec_path.name
    doc["plan_version"], doc["content_sha256"] = version, sha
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
    from gateway.app.products import register_product_file
    from gateway.store.convert import classification_from_json

    inputs = params.get("_inputs") or {}
    _check_sha(src, inputs.get("video"), "video")
    _check_sha(tel, inputs.get("telemetry"), "telemetry")
    c = classification_from_json(params.get("_classification"))
    if tel.suffix.lower() == ".mcap":
        from gateway.klv.dli_mapping import MappingOptions, telemetry_packet_source

        terrain = None
        if FILES_DIR.get("terrain") is not None:  # the terrain_dir setting (docs/terrain.md)
            from gateway.terrain import open_terrain

            terrain = open_terrain(FILES_DIR["terrain"])
        pff, _summary = telemetry_packet_source(
            tel, options=MappingOptions(terrain=terrain, classification=c)
        )
    else:
        pff = csv_packet_source(read_telemetry_csv(tel), classification=c)
    total = max(1, src.stat().st_size)
    done = {"n": 0}

    def progress(n: int) -> None:
        done["n"] += n
        ctx.progress(done["n"] / total, f"{done['n']} of {total} bytes")

    rep = insert_klv(src, out, pff, progress=progress)
    if c is not None:  # the output is known by its bytes: it keeps its marking under any name
        register_product_file(ctx.engine, out, "job-output", f"job:{ctx.job_id}/{out.name}", c)
    d = rep.to_dict()
    d["output"] = out.name
    return d


def _video_input(ctx: JobContext, name: str) -> Path:
    """A file of files/, or ``job:ID/NAME``: an output of another job."""
    if name.startswith("job:"):  # an output of another job: job:ID/NAME
        from .common import parse_job_ref

        jid, fname = parse_job_ref(name)
        src = inside(ctx.workdir.parent / str(jid), fname)
        if not src.is_file():
            raise ValidationError(f"no output {name!r}", field="video", rule="file exists")
        return src
    return _input(name)


def still_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    """NSIF 2.1 stills (docs/terrain.md): one frame (``frame`` / ``at``) or one every
    ``every`` seconds, marked with the job's classification (else the KLV's tag 48)."""
    from gateway.app.products import register_product_file
    from gateway.klv.still import write_still, write_stills
    from gateway.store.convert import classification_from_json

    src = _video_input(ctx, str(params["video"]))
    _check_sha(src, params.get("sha256"), "video")
    marking = params.get("_marking")
    skipped: list[dict[str, Any]] = []
    if params.get("every") is not None:
        reps = write_stills(
            src, ctx.workdir, every_s=float(params["every"]), classification=marking,
            skipped=skipped,
        )  # fmt: skip
    else:
        out = inside(ctx.workdir, f"{src.stem}_still.ntf")
        f = params.get("frame")
        a = params.get("at")
        reps = [
            write_still(
                src,
                out,
                frame=int(f) if f is not None else None,
                at=float(a) if a is not None else (None if f is not None else 0.0),
                classification=marking,
            )
        ]
    c = classification_from_json(params.get("_classification"))
    if c is not None:  # known by their bytes: the stills keep their marking under any name
        for r in reps:
            register_product_file(
                ctx.engine, Path(r.path), "job-output", f"job:{ctx.job_id}/{Path(r.path).name}", c
            )
    ctx.progress(1.0, f"{len(reps)} still(s)")
    return {"stills": [r.json() | {"path": Path(r.path).name} for r in reps], "skipped": skipped}


def publish_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    import threading

    from gateway.klv.publish import publish

    name = str(params["video"])
    src = _video_input(ctx, name)
    _check_sha(src, params.get("sha256"), "video")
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


def tak_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    """A TAK output inside the service (:func:`gateway.app.tak.build_output`): CoT to one of
    a registered consumer's endpoints, nothing above that consumer's clearance. It runs until
    ``duration`` s have passed (none: until cancelled); its progress says the telemetry port
    and how many events went out."""
    import threading
    import time

    from gateway.app import tak
    from gateway.model.classification import Level
    from gateway.store.convert import classification_from_json

    # params: the request as validated by POST /tak (every field present) and what it added
    settings = tak.TakSettings(
        telemetry=params["telemetry"],
        to=[params["to"]],
        uid=params["uid"],
        callsign=params["callsign"],
        video_url=params["video"],
        plan_id=params["plan"],
        airspaces=params["airspaces"],
        classification=classification_from_json(params["_classification"]),
        max_level=Level[params["_max_level"]],
        rate_hz=params["rate"],
        shapes_every_s=params["shapes_every"],
        events_every_s=params["events_every"],
        geoid_offset_m=params["geoid_offset"],
        terrain_m=params["terrain"],
    )
    out = tak.build_output(settings, ctx.engine)
    duration = params["duration"]
    stop = threading.Event()
    t0 = time.monotonic()

    def note() -> str:
        return f"DLI on udp port {out.telemetry_port}, {out.report.sent} CoT events sent"

    def watch() -> None:
        while not stop.wait(0.5):
            frac = (time.monotonic() - t0) / duration if duration else 0.0
            try:
                ctx.progress(frac, note())
            except JobCancelled:
                stop.set()

    ctx.progress(0.0, note(), force=True)
    watcher = threading.Thread(target=watch, name=f"tak-job-{ctx.job_id}", daemon=True)
    watcher.start()
    try:
        rep = out.run(duration=duration, stop=stop)
    finally:
        cancelled = ctx.cancelled.is_set()
        stop.set()
        watcher.join()
    if cancelled:
        raise JobCancelled()
    return rep.to_dict() | {"telemetry_port": out.telemetry_port}


def register_all() -> None:
    register_kind("upload", upload_job, "DLI mission upload of an approved plan to a VSM")
    register_kind("klv-insert", klv_insert_job, "KLV insertion (ST 1402) from telemetry")
    register_kind("publish", publish_job, "publish an MPEG-TS over UDP")
    register_kind("klv-still", still_job, "NSIF 2.1 stills of a video with KLV")
    register_kind("tak", tak_job, "Cursor-on-Target to a TAK consumer from live DLI telemetry")
