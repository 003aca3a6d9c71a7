"""Tasking: ingest ADatP-3 (raw text or a file upload), messages, missions and airspaces."""

from __future__ import annotations

import contextlib
import threading
import weakref
from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse
from sqlalchemy.orm import Session

from gateway.app.intake import ingest_bytes
from gateway.errors import ValidationError

from .common import engine, parse_bbox, parse_time, principal, read_body, unsupported

router = APIRouter(tags=["tasking"])
_NO_GATE = contextlib.nullcontext()

INGEST_TYPES = ("text/plain", "application/octet-stream", "multipart/form-data")

_INGEST_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "text/plain": {"schema": {"type": "string"}},
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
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


def count_results(metrics: Any, results: list[Any]) -> None:
    for r in results:
        metrics.inc("gateway_messages_total", status=r.status)
        if r.status == "rejected":
            metrics.inc("gateway_messages_rejected_total")
        elif r.status != "duplicate":
            metrics.inc("gateway_messages_ingested_total")


@router.post("/ingest", openapi_extra=_INGEST_BODY, summary="Ingest ADatP-3 messages")
async def ingest(
    request: Request,
    strict: bool = Query(False, description="strict mode: the first departure rejects"),
    source: str | None = Query(None, max_length=200, description="name to report as source"),
) -> JSONResponse:
    """The same pipeline as ``gateway ingest``: one result per message (stored, duplicate,
    amended, cancelled or rejected). A message is acknowledged (its result returned) only
    once it is committed; sending it again is a no-op reported as ``duplicate``."""
    from starlette.concurrency import run_in_threadpool

    p = principal(request)
    data, filename, ctype = await read_body(request)
    if ctype not in INGEST_TYPES:
        raise unsupported(ctype, INGEST_TYPES)
    if not data:
        raise ValidationError("empty body", field="body", rule="a message text")
    src = source or (filename and filename.rsplit("/", 1)[-1]) or f"api:{p.name}"
    settings = request.app.state.settings
    eng = engine(request)

    def work() -> list[Any]:
        # Decoding runs outside any lock; each write transaction (a batch of messages with
        # their audit records) holds the writer lock. SQLite has one writer: queueing on a
        # lock (threads and processes) beats its busy-wait back-off (sleeps of up to 100 ms)
        # when several requests write at once. PostgreSQL writers run in parallel.
        return ingest_bytes(
            eng,
            data,
            source=src,
            strict=strict or settings.strict_ingest,
            audit_actor=p.name,
            write_lock=request.app.state.write_lock,
        )

    results = await run_in_threadpool(work)
    count_results(request.app.state.metrics, results)
    body = {
        "source": src,
        "messages": len(results),
        "taken": sum(1 for r in results if r.taken),
        "rejected": sum(1 for r in results if not r.taken),
        "results": [r.to_dict() for r in results],
    }
    return JSONResponse(body)


@router.get("/messages", summary="Messages in the database")
def messages(
    request: Request,
    identifier: str | None = Query(None, max_length=64),
    limit: int = Query(200, ge=1, le=5000),
) -> list[dict[str, Any]]:
    from gateway.store import list_messages

    with Session(engine(request)) as s:
        recs = list_messages(s, identifier=identifier, limit=limit)
    return [_msg_json(r) for r in recs]


def _msg_json(r: Any) -> dict[str, Any]:
    from gateway.commands._util import to_jsonable

    d = to_jsonable(r)
    return d if isinstance(d, dict) else {"message": str(d)}


def _mission_times(m: dict[str, Any]) -> list[str]:
    ts = [m["departure"]["time"], m["recovery"]["time"]]
    for loc in m["locations"]:
        ts += [loc["start"], loc["stop"]]
    for t in m["targets"]:
        ts += [t["tot"], t["net"], t["nlt"]]
    ts += [p["time"] for p in m["route"]]
    return sorted(t for t in ts if t)


def _mission_points(m: dict[str, Any]) -> list[dict[str, float]]:
    pts = [m["departure"]["position"], m["recovery"]["position"]]
    for loc in m["locations"]:
        pts += loc["points"]
    pts += [t["dmpi"] for t in m["targets"]]
    pts += [p["position"] for p in m["route"]]
    return [p for p in pts if p]


def _in_bbox(pts: list[dict[str, float]], bbox: tuple[float, float, float, float]) -> bool:
    a, b, c, d = bbox
    return any(a <= p["lon"] <= c and b <= p["lat"] <= d for p in pts)


def _overlaps(times: list[str], since: Any, until: Any) -> bool:
    from gateway.service.common import parse_time as pt

    if not times:
        return False
    lo, hi = pt(times[0], "time"), pt(times[-1], "time")
    assert lo is not None and hi is not None
    return not ((since and hi < since) or (until and lo > until))


@router.get("/missions", summary="Missions in force (JSON or GeoJSON)")
def missions(
    request: Request,
    mission: str | None = Query(None, max_length=64, description="mission number"),
    message: int | None = Query(None, ge=1, le=2**62, description="message id"),
    type: str | None = Query(None, max_length=32, description="mission type (primary/secondary)"),
    since: str | None = Query(None, description="ISO time: missions active at/after it"),
    until: str | None = Query(None, description="ISO time: missions active at/before it"),
    bbox: str | None = Query(None, description="min_lon,min_lat,max_lon,max_lat"),
    all: bool = Query(False, description="include superseded and cancelled versions"),
    format: str = Query("json", pattern="^(json|geojson)$"),
    raw_sets: bool = Query(False, description="include the verbatim ADatP-3 sets"),
) -> Any:
    from gateway.store import list_mission_records
    from gateway.store.views import mission_json

    t0, t1, box = parse_time(since, "since"), parse_time(until, "until"), parse_bbox(bbox)
    gate = request.app.state.list_gate if mission is None and message is None else _NO_GATE
    with gate, Session(engine(request)) as s:
        recs = list_mission_records(
            s,
            mission_number=mission,
            message_id=message,
            include_superseded=all,
            raw_sets=raw_sets,
            mission_type=type.upper() if type else None,
            bbox=box,
        )
    items = [mission_json(r) for r in recs]
    if type:
        t = type.upper()
        items = [m for m in items if t in {m["primary_mission_type"], m["secondary_mission_type"]}]
    if t0 or t1:
        items = [m for m in items if _overlaps(_mission_times(m), t0, t1)]
    if box:
        items = [m for m in items if _in_bbox(_mission_points(m), box)]
    if format == "geojson":
        feats = []
        for m in items:
            pts = _mission_points(m)
            props = {k: v for k, v in m.items() if k not in ("raw_sets",)}
            feats.append(
                {
                    "type": "Feature",
                    "id": m["mission_number"],
                    "geometry": {
                        "type": "MultiPoint",
                        "coordinates": [[p["lon"], p["lat"]] for p in pts],
                    }
                    if pts
                    else None,
                    "properties": props,
                }
            )
        return JSONResponse(
            {"type": "FeatureCollection", "features": feats}, media_type="application/geo+json"
        )
    return items


@router.get("/missions/{mission_number}", summary="One mission (its current version)")
def mission(request: Request, mission_number: str) -> dict[str, Any]:
    from gateway.errors import StoreError
    from gateway.store import get_mission_record
    from gateway.store.views import mission_json

    with Session(engine(request)) as s:
        rec = get_mission_record(s, mission_number)
    if rec is None:
        raise StoreError(
            f"no mission {mission_number!r} in force",
            field="mission_number",
            rule="mission present",
            got=mission_number,
        )
    return mission_json(rec)


@router.get("/airspaces", summary="Airspaces in force (JSON or GeoJSON)")
def airspaces(
    request: Request,
    active_at: str | None = Query(None, description="ISO time the airspace is active at"),
    name: str | None = Query(None, max_length=64),
    usage: str | None = Query(None, max_length=32),
    type: str | None = Query(None, max_length=32, description="ACM type (ROZ, ROA, ...)"),
    bbox: str | None = Query(None, description="min_lon,min_lat,max_lon,max_lat"),
    message: int | None = Query(None, ge=1, le=2**62),
    all: bool = Query(False),
    format: str = Query("json", pattern="^(json|geojson)$"),
) -> Any:
    from gateway.store.repository import airspace_records_by_id, list_airspace_keys
    from gateway.store.views import airspace_json

    t, box = parse_time(active_at, "active_at"), parse_bbox(bbox)
    gate = request.app.state.list_gate if name is None and message is None else _NO_GATE
    eng = engine(request)
    cache = _airspace_cache(eng)
    with gate, Session(eng) as s:
        keys = list_airspace_keys(
            s, active_at=t, message_id=message, name=name, include_superseded=all
        )
        missing = [a for a, m, _ in keys if (a, m) not in cache]
        if missing:
            if len(cache) + len(missing) > _AIRSPACE_CACHE_MAX:
                cache.clear()
            # airspace_json does not show the verbatim sets: they are not loaded
            for r in airspace_records_by_id(s, missing, raw_sets=False):
                cache[(r.airspace_id, r.message_id)] = airspace_json(r)
    items = []
    for a, m, st in keys:
        d = cache.get((a, m))
        if d is None:  # (cleared by another request meanwhile: rebuild just this one)
            with Session(eng) as s:
                [r] = airspace_records_by_id(s, [a], raw_sets=False)
            d = cache[(a, m)] = airspace_json(r)
        d = dict(d)
        d["status"] = st  # the only field that changes after insert (the message's status)
        items.append(d)
    if usage is not None:  # as Airspace.admits
        u = usage.upper()
        items = [a for a in items if u in (x.upper() for x in a["usages"])]
    if type:
        items = [a for a in items if (a["acm_type"] or "").upper() == type.upper()]
    if box:
        items = [a for a in items if _geom_in_bbox(a["geometry"], box)]
    if format == "geojson":
        feats = [
            {
                "type": "Feature",
                "id": a["name"],
                "geometry": a["geometry"],
                "properties": {k: v for k, v in a.items() if k != "geometry"},
            }
            for a in items
        ]
        return JSONResponse(
            {"type": "FeatureCollection", "features": feats}, media_type="application/geo+json"
        )
    return items


# Airspace JSON by (airspace id, message id), per engine: stored airspace rows (and their
# periods and control points) are never updated after insert, only their message's status
# changes, so a listing converts each airspace once and afterwards runs one id query.
_AIRSPACE_CACHE_MAX = 200_000
_AIRSPACE_JSON: weakref.WeakKeyDictionary[Any, dict[tuple[int, int], dict[str, Any]]] = (
    weakref.WeakKeyDictionary()
)
_AIRSPACE_LOCK = threading.Lock()


def _airspace_cache(eng: Any) -> dict[tuple[int, int], dict[str, Any]]:
    with _AIRSPACE_LOCK:
        found = _AIRSPACE_JSON.get(eng)
        if found is None:
            found = _AIRSPACE_JSON[eng] = {}
        return found


def _coords(g: Any) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []

    def walk(c: Any) -> None:
        if (
            isinstance(c, list | tuple)
            and len(c) >= 2
            and all(isinstance(x, int | float) for x in c[:2])
        ):
            out.append((float(c[0]), float(c[1])))
        elif isinstance(c, list | tuple):
            for x in c:
                walk(x)

    if isinstance(g, dict):
        if "coordinates" in g:
            walk(g["coordinates"])
        for sub in g.get("geometries", []) or []:
            out.extend(_coords(sub))
    return out


def _geom_in_bbox(g: Any, box: tuple[float, float, float, float]) -> bool:
    a, b, c, d = box
    return any(a <= x <= c and b <= y <= d for x, y in _coords(g))
