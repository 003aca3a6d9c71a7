"""The listings of the service's own tables in SQLAlchemy Core: users, consumers, background
jobs, the audit trail, vehicle links and the event feed (``gateway users list``, ``consumers
list``, ``jobs list``, ``audit list``, ``vehicles list``, ``events list``; ``GET /users``,
``/consumers``, ``/jobs``, ``/audit``, ``/vehicles``, ``/events``).

Each listing is one implementation, called by the command line and by the HTTP service (through
the modules that hold the rest of each workflow: :mod:`gateway.app.users`, :mod:`.jobs`,
:mod:`.audit`, :mod:`.vehicles`, :mod:`.events` import them from here). This module reads the
Core tables of :mod:`gateway.store.service_tables` and :mod:`gateway.store.outbox_tables` and
imports neither ``sqlalchemy.orm`` nor the model package: a command that only lists starts
without them (start-up time, issue 12 §6). The ``*_json`` functions take a row with the
columns' names as attributes: a Core row, or the ORM class mapped onto the same table.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy import select
from sqlalchemy.engine import Connection, Engine

from gateway.app.event_types import short_type
from gateway.errors import ValidationError
from gateway.store.outbox_tables import outbox_table
from gateway.store.service_tables import (
    JOB_STATES,
    audit_table,
    consumer_endpoint_table,
    consumer_table,
    job_table,
    token_table,
    user_table,
    vehicle_link_table,
)

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

# --------------------------------------------------------------------------- users


def list_users(engine: Engine) -> list[dict[str, Any]]:
    """Every user in order of id, with the number of its live and revoked tokens."""
    u, t = user_table, token_table
    with engine.connect() as conn:
        users = conn.execute(select(u).order_by(u.c.id)).all()
        live: dict[int, int] = {r.id: 0 for r in users}
        revoked = dict(live)
        for user_id, revoked_at in conn.execute(select(t.c.user_id, t.c.revoked_at)):
            if user_id in live:  # a user added after the first query is left out
                if revoked_at is None:
                    live[user_id] += 1
                else:
                    revoked[user_id] += 1
    return [
        {
            "name": r.name,
            "role": r.role,
            "active": r.active,
            "created_at": r.created_at,
            "created_by": r.created_by,
            "tokens": live[r.id],
            "revoked_tokens": revoked[r.id],
        }
        for r in users
    ]


# --------------------------------------------------------------------------- consumers


def consumer_endpoints(
    conn: Connection | Session, consumer_ids: Sequence[int]
) -> dict[int, list[str]]:
    """The registered endpoints of each of ``consumer_ids``, in the order they were added
    (``conn`` a connection or an ORM session)."""
    e = consumer_endpoint_table
    out: dict[int, list[str]] = {i: [] for i in consumer_ids}
    if not out:
        return out
    stmt = select(e.c.consumer_id, e.c.url).order_by(e.c.id)
    if len(out) == 1:
        stmt = stmt.where(e.c.consumer_id == consumer_ids[0])
    for consumer_id, url in conn.execute(stmt):
        found = out.get(consumer_id)
        if found is not None:
            found.append(url)
    return out


def consumer_json(c: Any, endpoints: list[str] | None = None) -> dict[str, Any]:
    """A consumer (a ``consumer`` row) and its endpoints as plain JSON-able values."""
    urls = list(endpoints or [])
    return {
        "name": c.name,
        "clearance": c.clearance,
        "releasability": list(c.releasability or []),
        "endpoints": urls,
        "endpoint": urls[0] if urls else None,
        "created_at": c.created_at,
    }


def list_consumers(engine: Engine) -> list[dict[str, Any]]:
    """Every consumer in order of id, with its endpoints (two queries)."""
    c = consumer_table
    with engine.connect() as conn:
        rows = conn.execute(select(c).order_by(c.c.id)).all()
        urls = consumer_endpoints(conn, [r.id for r in rows])
    return [consumer_json(r, urls[r.id]) for r in rows]


# --------------------------------------------------------------------------- jobs

#: the keys a job error shown through the API may carry (a ``trace`` of old rows is not one)
_ERROR_KEYS = (
    "error",
    "code",
    "message",
    "source",
    "line",
    "column",
    "offset",
    "set_id",
    "field",
    "rule",
    "expected",
    "got",
)
#: an absolute POSIX path (``/srv/gw/jobs/3/in.csv``) or a ``file:`` URL of one
_ABS_PATH = re.compile(r"(?:file://)?(?<![\w.~-])/(?:[^\s'\"/:,;()<>]+/)+([^\s'\"/:,;()<>]*)")


def _code(name: str) -> str:
    """``ValidationError`` -> ``validation-error``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "-", name).lower()


def scrub_paths(text: str) -> str:
    """``text`` with every absolute path replaced by its last part (the file name)."""
    return _ABS_PATH.sub(lambda m: m.group(1) or "(path)", text)


def public_error(error: dict[str, Any] | None) -> dict[str, Any] | None:
    """A job error as the API shows it: a message and an error ``code`` (plus the project's
    usual fields: rule, line, ...), never a traceback or a path of the server (issue 10
    section 7). Tracebacks go to the server log (logger ``gateway.jobs``)."""
    if error is None:
        return None
    out: dict[str, Any] = {}
    for k in _ERROR_KEYS:
        v = error.get(k)
        if v is None:
            continue
        out[k] = scrub_paths(v)[:2000] if isinstance(v, str) else v
    out.setdefault("message", "the job failed")
    out.setdefault("code", _code(str(out.get("error") or "JobError")))
    return out


def job_json(r: Any) -> dict[str, Any]:
    """A job (a ``job`` row) as plain JSON-able values, its error as :func:`public_error`."""
    return {
        "id": r.id,
        "kind": r.kind,
        "state": r.state,
        "progress": r.progress,
        "message": r.message,
        "params": r.params,
        "result": r.result,
        "error": public_error(r.error),
        "cancel_requested": r.cancel_requested,
        "owner": r.owner,
        "instance": r.instance,
        "exclusive_key": r.exclusive_key,
        "created_at": r.created_at,
        "started_at": r.started_at,
        "finished_at": r.finished_at,
    }


def list_jobs(
    engine: Engine, *, state: str | None = None, kind: str | None = None, limit: int = 200
) -> list[dict[str, Any]]:
    """The newest ``limit`` jobs first, of ``state`` and ``kind`` when given."""
    if state is not None and state not in JOB_STATES:
        raise ValidationError(
            f"unknown job state {state!r}", field="state", expected="|".join(JOB_STATES), got=state
        )
    j = job_table
    q = select(j)
    if state:
        q = q.where(j.c.state == state)
    if kind:
        q = q.where(j.c.kind == kind)
    with engine.connect() as conn:
        return [job_json(r) for r in conn.execute(q.order_by(j.c.id.desc()).limit(limit))]


# --------------------------------------------------------------------------- audit trail


def record_json(r: Any) -> dict[str, Any]:
    """An audit record (an ``audit_record`` row) as plain JSON-able values."""
    return {
        "seq": r.seq,
        "at": r.at,
        "actor": r.actor,
        "action": r.action,
        "target": r.target,
        "outcome": r.outcome,
        "details": r.details,
        "prev_hash": r.prev_hash,
        "hash": r.hash,
    }


def list_records(
    engine: Engine,
    *,
    actor: str | None = None,
    action: str | None = None,
    target: str | None = None,
    outcome: str | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    limit: int | None = None,
    after_seq: int | None = None,
) -> list[dict[str, Any]]:
    """Records in sequence order; ``action`` ending in ``*`` is a prefix (``plan.*``)."""
    a = audit_table
    q = select(a)
    if actor:
        q = q.where(a.c.actor == actor)
    if action:
        if action.endswith("*"):
            q = q.where(a.c.action.startswith(action[:-1], autoescape=True))
        else:
            q = q.where(a.c.action == action)
    if target:
        q = q.where(a.c.target == target)
    if outcome:
        q = q.where(a.c.outcome == outcome)
    if since:
        q = q.where(a.c.at >= since)
    if until:
        q = q.where(a.c.at <= until)
    if after_seq is not None:
        q = q.where(a.c.seq > after_seq)
    q = q.order_by(a.c.seq)
    if limit:
        q = q.limit(limit)
    with engine.connect() as conn:
        return [record_json(r) for r in conn.execute(q)]


# --------------------------------------------------------------------------- vehicle links


def _hex(n: int | None) -> str | None:
    return None if n is None else f"0x{n:08X}"


def link_json(r: Any) -> dict[str, Any]:
    """A vehicle link (a ``vehicle_link`` row) as plain JSON-able values."""
    return {
        "name": r.name,
        "vsm": r.vsm,
        "vsm_id": r.vsm_id,
        "vsm_id_hex": _hex(r.vsm_id),
        "cucs_id": r.cucs_id,
        "cucs_id_hex": _hex(r.cucs_id),
        "description": r.description,
        "enabled": r.enabled,
        "created_at": r.created_at,
        "created_by": r.created_by,
        "disabled_at": r.disabled_at,
        "disabled_by": r.disabled_by,
    }


def list_links(engine: Engine, *, enabled: bool | None = None) -> list[dict[str, Any]]:
    """The links by name: every one (``enabled`` None), the enabled ones (True: those an
    upload may use) or the disabled ones (False)."""
    v = vehicle_link_table
    q = select(v).order_by(v.c.name)
    if enabled is not None:
        q = q.where(v.c.enabled.is_(enabled))
    with engine.connect() as conn:
        return [link_json(r) for r in conn.execute(q)]


# --------------------------------------------------------------------------- the event feed


@dataclass(frozen=True, slots=True)
class FeedRow:
    seq: int
    type: str
    level: int
    at: datetime
    published: bool
    event: dict[str, Any]


def read_feed(
    engine: Any,
    *,
    after: int = 0,
    limit: int = 500,
    types: list[str] | None = None,
    max_level: int | None = None,
    pending_only: bool = False,
    seqs: list[int] | None = None,
) -> list[FeedRow]:
    """Outbox rows after ``seq``, oldest first (what ``GET /events`` and ``gateway events tail``
    read without NATS); ``max_level`` a :class:`~gateway.model.classification.Level` (an int)."""
    o = outbox_table
    q = select(o.c.seq, o.c.type, o.c.level, o.c.at, o.c.published_at, o.c.event)
    q = q.where(o.c.seq.in_(seqs)) if seqs is not None else q.where(o.c.seq > after)
    if types:
        q = q.where(o.c.type.in_([short_type(t) for t in types]))
    if max_level is not None:
        q = q.where(o.c.level <= int(max_level))
    if pending_only:
        q = q.where(o.c.published_at.is_(None))
    q = q.order_by(o.c.seq).limit(limit)
    with engine.connect() as conn:
        return [FeedRow(r[0], r[1], r[2], r[3], r[4] is not None, r[5]) for r in conn.execute(q)]
