"""The event feed: one CloudEvent per state change, written in the change's own transaction.

:func:`emit` adds a row to the transactional outbox (``event_outbox``) inside the caller's
session, so an event exists if and only if its change was committed. The relay
(:mod:`gateway.app.relay`) then publishes the rows, in order, to NATS JetStream.

Events are CloudEvents 1.0 in the JSON format: ``specversion``, ``id`` (a UUID, also the
``Nats-Msg-Id`` header, so JetStream drops a second copy), ``source``, ``type``
(``gateway.plan.approved`` ...), ``time``, ``subject`` (``plan/3``), ``datacontenttype``,
``dataschema``, ``data``, and two extension attributes: ``classification`` (the level,
``SECRET``) and ``releasability`` (``GBR,USA``, only when restricted). The data of each type
has a JSON Schema (:data:`TYPES`; ``gateway events schema``). The NATS subject carries the level
(``gateway.nato-secret.plan.approved``) so that NATS permissions can give each consumer only
the levels it is cleared for (docs/events.md).
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
import uuid
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import event as sa_event
from sqlalchemy.orm import Session

from gateway.app.event_types import TYPE_PREFIX as TYPE_PREFIX
from gateway.app.event_types import TYPES as TYPES
from gateway.app.event_types import EventType as EventType
from gateway.app.event_types import short_type as short_type
from gateway.app.outcomes import IngestStatus
from gateway.app.service_lists import FeedRow as FeedRow  # the feed's reading, without the ORM
from gateway.app.service_lists import read_feed as read_feed
from gateway.errors import GatewayError
from gateway.model.classification import Classification, Level
from gateway.store.base import StoreSession, require_store_session

SPECVERSION = "1.0"
SOURCE = "/stanag4586-gateway"
SUBJECT_PREFIX = "gateway"
SCHEMA_BASE = "https://stanag4586-gateway.invalid/schemas/events/"

#: The subject token of each level: NATO names, as ``gateway.nato-secret.plan.approved``.
LEVEL_TOKENS: dict[Level, str] = {
    Level.UNCLASSIFIED: "nato-unclassified",
    Level.RESTRICTED: "nato-restricted",
    Level.CONFIDENTIAL: "nato-confidential",
    Level.SECRET: "nato-secret",
    Level.TOP_SECRET: "cosmic-top-secret",
}


def level_of(c: Classification | Level | int | str | None) -> Level:
    if c is None:
        return Level.UNCLASSIFIED
    if isinstance(c, Classification):
        return c.level
    if isinstance(c, Level):
        return c
    if isinstance(c, int):
        return Level(c)
    return Level.parse(c) if c not in Level.__members__ else Level[c]


def nats_subject(level: Level, type_name: str, prefix: str = SUBJECT_PREFIX) -> str:
    """``gateway.nato-secret.plan.approved``."""
    return f"{prefix}.{LEVEL_TOKENS[level]}.{type_name}"


def cloudevent(
    type_name: str,
    subject: str | None,
    data: dict[str, Any],
    classification: Classification | Level | None = None,
    *,
    event_id: str | None = None,
    at: datetime | None = None,
    source: str = SOURCE,
) -> dict[str, Any]:
    """The CloudEvent (JSON format, a dict) of one event."""
    et = TYPES.get(type_name)
    if et is None:
        raise ValueError(f"unknown event type {type_name!r}")
    level = level_of(classification)
    when = at or datetime.now(UTC)
    if when.tzinfo is not UTC:
        when = when.astimezone(UTC)
    ev: dict[str, Any] = {
        "specversion": SPECVERSION,
        "id": event_id or str(uuid.uuid4()),
        "source": source,
        "type": et.ce_type,
        "time": when.isoformat(timespec="microseconds").replace("+00:00", "Z"),
        "datacontenttype": "application/json",
        "dataschema": SCHEMA_BASE + type_name + ".json",
        "classification": level.name,
        "data": data,
    }
    if subject is not None:
        ev["subject"] = subject
    if isinstance(classification, Classification) and classification.releasable_to:
        ev["releasability"] = ",".join(classification.releasable_to)
    return ev


# --------------------------------------------------------------------------- the outbox

#: PostgreSQL ``NOTIFY`` channel of a commit that wrote events; the payload is
#: ``SCHEMA PROCESS`` (the outbox's schema, and which process committed: a relay there was
#: woken in-process already).
PG_CHANNEL = "gateway_outbox"
_HOST = socket.gethostname()


def process_token() -> str:
    """This process in the payload of :data:`PG_CHANNEL` (``hostname:pid``)."""
    return f"{_HOST}:{os.getpid()}"


_WAKERS: dict[Any, list[Callable[[], None]]] = {}
_WAKERS_LOCK = threading.Lock()


def on_commit(engine: Any, fn: Callable[[], None]) -> Callable[[], None]:
    """Call ``fn`` (in the committing thread; it must be quick and not raise) after every
    commit in this process that wrote events into the outbox of ``engine``'s database;
    returns the function that unregisters it. The relay registers its wake-up here."""
    key = engine.url
    with _WAKERS_LOCK:
        _WAKERS.setdefault(key, []).append(fn)

    def remove() -> None:
        with _WAKERS_LOCK:
            fns = _WAKERS.get(key, [])
            if fn in fns:
                fns.remove(fn)
            if not fns:
                _WAKERS.pop(key, None)

    return remove


#: Column order of the rows :func:`emit` collects (and :func:`flush_events` inserts).
_COLUMNS = ("event_id", "type", "subject", "level", "nats_subject", "at", "event")
_SQLITE_INSERT = (
    f"INSERT INTO event_outbox ({', '.join(_COLUMNS)}) VALUES ({', '.join('?' * len(_COLUMNS))})"
)
#: PostgreSQL: the whole batch as one statement (arrays, unnested in ``emit`` order, so the
#: ``seq`` values follow it), and the NOTIFY that wakes the relays of other instances
#: (delivered by the server at the commit, not before, and not at all on a rollback).
_PG_INSERT = (
    "WITH ins AS (INSERT INTO event_outbox (event_id, type, subject, level, nats_subject, "
    "at, event) SELECT i, t, s, l, n, a, e::json FROM unnest(%b::text[], %b::text[], "
    "%b::text[], %b::int[], %b::text[], %b::timestamptz[], %b::text[]) WITH ORDINALITY "
    "AS u(i, t, s, l, n, a, e, o) ORDER BY o) "
    f"SELECT pg_notify('{PG_CHANNEL}', current_schema() || ' ' || %s)"
)


def flush_events(session: Session) -> None:
    """Write the events emitted in ``session`` so far: one statement at the driver level (no
    ORM, no per-row type processing: the CloudEvent JSON was serialised once by
    :func:`emit`); done anyway just before the commit."""
    rows = session.info.pop("_outbox", None)
    if not rows:
        return
    conn = session.connection()
    if conn.dialect.name == "postgresql":
        cols = list(zip(*rows, strict=True))
        conn.exec_driver_sql(_PG_INSERT, (*(list(c) for c in cols), process_token()))
    else:
        at = _at_processor(conn.dialect)
        if at is not None:
            rows = [(*r[:5], at(r[5]), r[6]) for r in rows]
        conn.exec_driver_sql(_SQLITE_INSERT, rows)
    session.info["_events"] = conn.engine


_AT_PROCESSORS: dict[str, Any] = {}


def _at_processor(dialect: Any) -> Any:
    """The bind processor of ``event_outbox.at`` for ``dialect`` (so the stored timestamp
    text is the one the ORM would write)."""
    name = dialect.name
    if name not in _AT_PROCESSORS:
        from gateway.store.outbox import OutboxRow

        _AT_PROCESSORS[name] = OutboxRow.__table__.c.at.type.bind_processor(dialect)
    return _AT_PROCESSORS[name]


def _after_commit(session: Session) -> None:
    engine = session.info.pop("_events", None)
    if engine is None:
        return
    fns = _WAKERS.get(engine.url)
    if fns:
        for fn in list(fns):
            fn()


def _after_rollback(session: Session) -> None:
    session.info.pop("_events", None)
    session.info.pop("_outbox", None)


# on the store's session class only (a plain SQLAlchemy Session runs no hook of the gateway)
sa_event.listen(StoreSession, "before_commit", flush_events)
sa_event.listen(StoreSession, "after_commit", _after_commit)
sa_event.listen(StoreSession, "after_rollback", _after_rollback)


def emit(
    session: Session,
    type_name: str,
    subject: str | None,
    data: dict[str, Any],
    classification: Classification | Level | None = None,
    *,
    prefix: str = SUBJECT_PREFIX,
) -> dict[str, Any]:
    """Write one event into the outbox inside ``session``'s transaction; returns the event.
    The event is committed (and later published) with the caller's change, or not at all: the
    session's events go in as one statement just before its commit (sequence numbers in the
    order of the ``emit`` calls). The CloudEvent is serialised here, once: the relay
    publishes the stored text as it is."""
    rows = session.info.get("_outbox")
    if rows is None:
        require_store_session(session, "events.emit")
    now = datetime.now(UTC)
    ev = cloudevent(type_name, subject, data, classification, at=now)
    level = level_of(classification)
    if rows is None:
        rows = session.info["_outbox"] = []
    rows.append(
        (
            ev["id"],
            type_name,
            subject,
            int(level),
            nats_subject(level, type_name, prefix),
            now,
            json.dumps(ev, separators=(",", ":"), ensure_ascii=False),
        )
    )
    return ev


def encode(ev: dict[str, Any]) -> bytes:
    """The bytes published for an event (compact JSON, UTF-8)."""
    return json.dumps(ev, separators=(",", ":"), ensure_ascii=False).encode("utf-8")


# --------------------------------------------------------------------------- helpers for emitters


def classification_of_plan(session: Session, plan: Any) -> Classification:
    """The marking of a plan's content (:func:`gateway.app.dissemination.content_marking`)."""
    from gateway.app.dissemination import content_marking

    return content_marking(session, plan)


def emit_plan(
    session: Session,
    type_name: str,
    row: Any,
    *,
    plan: Any = None,
    by: str | None = None,
    reason: str | None = None,
) -> None:
    """One plan event (``plan.version.created`` / ``submitted`` / ``approved`` / ``rejected``)
    for version row ``row``; ``plan`` is the parsed version when the caller has it."""
    if plan is None:
        from gateway.crd import load_string

        try:
            plan = load_string(row.content, source=f"plan {row.plan_id} v{row.version}")
        except GatewayError:  # an unparsable draft: marked by nothing of its own
            plan = None
    c = classification_of_plan(session, plan) if plan is not None else None
    stored = getattr(row, "classification", None)
    if stored:  # the version's stored marking (raised to its sources and earlier versions)
        from gateway.model.classification import highest
        from gateway.store.convert import classification_from_json

        c = highest(c, classification_from_json(stored))
    data: dict[str, Any] = {
        "plan_id": row.plan_id,
        "version": row.version,
        "status": row.status,
        "content_sha256": row.content_sha256,
    }
    if by is not None:
        data["by"] = by
    if reason is not None:
        data["reason"] = reason
    emit(session, type_name, f"plan/{row.plan_id}", data, c)


def emit_job(
    session: Session,
    row: Any,
    *,
    note: str | None = None,
    error: str | None = None,
    progress: bool = False,
) -> None:
    """The event of job ``row``'s state (an upload: ``upload.*``; a video job:
    ``video.job``; other kinds emit nothing). The level is that of the job's plan, when it
    names one, else the ``classification`` of its parameters, else UNCLASSIFIED."""
    from gateway.store.service import JobState  # (not at import: `plan list` starts without it)

    kind = row.kind
    if kind == "upload":
        if progress:
            t = "upload.progress"
        elif row.state in (JobState.QUEUED, JobState.RUNNING):
            if row.state == JobState.RUNNING:
                return  # upload.started was sent when it was queued
            t = "upload.started"
        elif row.state == JobState.SUCCEEDED:
            t = "upload.verified"
        else:
            t = "upload.failed"
    elif kind in ("klv-insert", "publish"):
        if progress:
            return
        t = "video.job"
    else:
        return
    params = row.params or {}
    plan_id = params.get("plan_id") if isinstance(params.get("plan_id"), int) else None
    c: Classification | Level | None = None
    if plan_id is not None:
        from gateway.store import plans as plan_store

        try:
            v = plan_store.get_version(session, plan_id)
            from gateway.crd import load_string

            c = classification_of_plan(session, load_string(v.content, source="plan"))
        except GatewayError:  # no such plan (StoreError), or an unparsable draft
            c = None
    if c is None and isinstance(params.get("classification"), str):
        try:
            c = level_of(params["classification"])
        except ValueError:
            c = None
    data: dict[str, Any] = {"job_id": row.id, "kind": kind, "state": row.state}
    if row.progress is not None:
        data["progress"] = float(row.progress)
    if note is not None:
        data["note"] = note
    if plan_id is not None:
        data["plan_id"] = plan_id
    data["owner"] = row.owner
    if error is not None:
        data["error"] = error
    emit(session, t, f"job/{row.id}", data, c)


class TelemetryEvents:
    """``vehicle.position`` and ``sensor.spi`` events from live telemetry, at most one of each
    per ``min_interval_s`` (each in a transaction of its own)."""

    def __init__(
        self,
        engine: Any,
        *,
        vehicle: str,
        min_interval_s: float = 1.0,
        classification: Classification | Level | None = None,
    ) -> None:
        self.engine = engine
        self.vehicle = vehicle
        self.min_interval_s = float(min_interval_s)
        self.classification = classification
        self._last: dict[str, float] = {}
        self.sent = 0

    def _due(self, key: str) -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -1e18) < self.min_interval_s:
            return False
        self._last[key] = now
        return True

    def observe(
        self,
        *,
        lat: float,
        lon: float,
        alt_m: float | None = None,
        alt_ref: str | None = None,
        course_deg: float | None = None,
        speed_mps: float | None = None,
        spi: tuple[float, float, float | None] | None = None,
        at: datetime | None = None,
    ) -> int:
        """Emit what is due; returns the number of events written."""
        todo: list[tuple[str, dict[str, Any]]] = []
        stamp = at.astimezone(UTC).isoformat().replace("+00:00", "Z") if at else None
        if self._due("pos"):
            todo.append(
                (
                    "vehicle.position",
                    {
                        "vehicle": self.vehicle,
                        "lat": lat,
                        "lon": lon,
                        "alt_m": alt_m,
                        "alt_ref": alt_ref,
                        "course_deg": course_deg,
                        "speed_mps": speed_mps,
                        "at": stamp,
                    },
                )
            )
        if spi is not None and self._due("spi"):
            todo.append(
                (
                    "sensor.spi",
                    {
                        "vehicle": self.vehicle,
                        "lat": spi[0],
                        "lon": spi[1],
                        "alt_m": spi[2],
                        "at": stamp,
                    },
                )
            )
        if not todo:
            return 0
        with StoreSession(self.engine) as s, s.begin():
            for t, d in todo:
                emit(s, t, f"vehicle/{self.vehicle}", d, self.classification)
        self.sent += len(todo)
        return len(todo)


def _limit_text(v: Any) -> str | None:
    if v is None:
        return None
    parts = [str(getattr(v, a)) for a in ("value", "unit", "reference") if getattr(v, a, None)]
    return " ".join(parts) if parts else str(v)


def emit_message(session: Session, result: Any, header: Any, decoded: Any = None) -> None:
    """The events of one ingest result: ``message.stored`` / ``amended`` / ``cancelled`` /
    ``rejected``, and for an ACO one ``airspace.*`` per ACM (ADD, CHANGE, DELETE by its
    ACMSTAT; an ACM without one is added, or changed by an amending ACO). A message whose
    marking could not be read counts as TOP SECRET (nobody uncleared sees it)."""
    c = getattr(header, "classification", None) if header is not None else None
    if result.status == IngestStatus.REJECTED:
        first = result.errors[0].get("message") if result.errors else None
        emit(
            session,
            "message.rejected",
            f"rejection/{result.rejection_id}",
            {
                "rejection_id": result.rejection_id,
                "identifier": result.identifier,
                "originator": result.originator,
                "errors": len(result.errors),
                "first_error": first,
                "source": result.source,
                "sha256": result.sha256,
            },
            c if c is not None else Level.TOP_SECRET,
        )
        return
    if result.status not in (IngestStatus.STORED, IngestStatus.AMENDED, IngestStatus.CANCELLED):
        return
    emit(
        session,
        f"message.{result.status}",
        f"message/{result.message_id}",
        {
            "message_id": result.message_id,
            "identifier": result.identifier,
            "originator": result.originator,
            "serial": result.serial,
            "qualifier": result.qualifier,
            "affected_message_id": result.affected_message_id,
            "missions": result.missions,
            "airspaces": result.airspaces,
            "source": result.source,
            "sha256": result.sha256,
        },
        c,
    )
    spaces = getattr(decoded, "airspaces", None) if decoded is not None else None
    if not spaces:
        return
    amending = result.status == IngestStatus.AMENDED
    for a in spaces:
        st = (a.status or "").upper()
        if st.startswith("DEL"):
            t = "airspace.deleted"
        elif st.startswith("CH") or (not st and amending):
            t = "airspace.changed"
        else:
            t = "airspace.added"
        emit(
            session,
            t,
            f"airspace/{a.name}",
            {
                "name": a.name,
                "acm_type": a.acm_type,
                "message_id": result.message_id,
                "usages": list(a.usages),
                "lower": _limit_text(a.lower),
                "upper": _limit_text(a.upper),
            },
            c,
        )


# --------------------------------------------------------------------------- reading the feed


def last_seq(engine: Any) -> int:
    from sqlalchemy import func, select

    from gateway.store.outbox_tables import outbox_table

    with engine.connect() as conn:
        return int(conn.execute(select(func.max(outbox_table.c.seq))).scalar() or 0)


def visible(ev: dict[str, Any], clearance: Classification) -> bool:
    """May a holder of ``clearance`` see event ``ev``? Level at or below the clearance and,
    for an event with a releasability list, a nation / organisation in common."""
    try:
        level = Level[ev.get("classification", "TOP_SECRET")]
    except KeyError:
        return False
    if level > clearance.level:
        return False
    rel = ev.get("releasability")
    if rel:
        return bool(set(rel.split(",")) & set(clearance.releasable_to))
    return True


def user_clearance(engine: Any, user_name: str) -> Classification:
    """What ``user_name`` may read of the feed (UNCLASSIFIED, no nation, when never set)."""
    from gateway.store.outbox import UserClearanceRow

    with StoreSession(engine) as s:
        row = s.get(UserClearanceRow, user_name)
        if row is None:
            return Classification(level=Level.UNCLASSIFIED, marking="UNCLASSIFIED")
        return Classification(
            level=Level(row.level),
            marking=Level(row.level).name.replace("_", " "),
            releasable_to=list(row.releasable_to or []),
        )


def set_user_clearance(
    engine: Any, user_name: str, level: str, releasable_to: list[str], *, by: str = "system"
) -> dict[str, Any]:
    """Set what ``user_name`` may read of the feed (audited ``user.clearance``)."""
    from gateway.app import audit
    from gateway.errors import StoreError, ValidationError
    from gateway.store.outbox import UserClearanceRow
    from gateway.store.service import UserRow

    try:
        lv = level_of(level)
    except ValueError:
        raise ValidationError(
            f"unknown clearance {level!r}",
            field="level",
            expected="|".join(Level.__members__),
            got=level,
        ) from None
    rel = sorted({r.strip().upper() for r in releasable_to if r.strip()})
    from sqlalchemy import select

    with StoreSession(engine) as s, s.begin():
        if s.scalar(select(UserRow.id).where(UserRow.name == user_name)) is None:
            raise StoreError(
                f"no user {user_name!r}", field="name", rule="user exists", got=user_name
            )
        row = s.get(UserClearanceRow, user_name)
        if row is None:
            row = UserClearanceRow(user_name=user_name)
            s.add(row)
        row.level = int(lv)
        row.releasable_to = rel
        row.set_at = datetime.now(UTC)
        row.set_by = by
        audit.append_in(
            s,
            by,
            "user.clearance",
            target=f"user:{user_name}",
            details={"level": lv.name, "releasable_to": ",".join(rel)},
        )
    return {"user": user_name, "level": lv.name, "releasable_to": rel}
