"""Repositories of the mission database. Every function takes a :class:`Session`; the caller
owns the transaction (``with Session(engine) as s, s.begin(): ...``).

Writes are bulk: one ``executemany`` INSERT per table and message (``session.execute(insert(
Row), rows)``), never one ORM flush per row, so a 10,000-mission ATO is stored in seconds.
Reads come back as domain model objects (:mod:`gateway.model`), converted in
:mod:`gateway.store.convert`.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    and_,
    bindparam,
    case,
    event,
    exists,
    false,
    func,
    insert,
    or_,
    select,
    update,
)
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, make_transient_to_detached, selectinload

from gateway.model import (
    AirspaceControlOrder,
    AirTask,
    AirTaskingOrder,
    MessageHeader,
    MessageReference,
    Mission,
    RawSet,
)
from gateway.model.airspace import Airspace

from . import convert
from .airspaces import AirspacePeriodRow, AirspaceRow, ControlPointRow
from .base import UtcDateTime
from .messages import (
    CURRENT_STATUSES,
    MessageReferenceRow,
    MessageRow,
    RawSetRow,
    RejectionRow,
)
from .tasking import (
    AircraftRow,
    MissionLocationRow,
    MissionRow,
    RoutePointRow,
    TargetRow,
    TaskingUnitRow,
)

#: Qualifiers that amend or replace the message with the same identifier, originator, serial.
AMENDING_QUALIFIERS: frozenset[str] = frozenset({"CHG", "UPD", "AMP"})


def now_utc() -> datetime:
    return datetime.now(UTC)


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


# --------------------------------------------------------------------------- records


@dataclass(slots=True, kw_only=True)
class MessageRecord:
    """A stored message as the repository reports it (header in model form)."""

    id: int
    kind: str
    status: str
    header: MessageHeader
    sha256: str
    source: str | None
    start_line: int | None
    received_at: datetime
    warnings: list[Any] = field(default_factory=list)
    supersedes_id: int | None = None
    superseded_by_id: int | None = None
    corrects_id: int | None = None
    referenced_message_ids: list[int | None] = field(default_factory=list)
    mission_count: int = 0
    airspace_count: int = 0
    raw_text: str | None = None
    area: str | None = None
    area_serial: str | None = None
    datum: str | None = None
    general_text: list[tuple[str, str]] = field(default_factory=list)
    raw_sets: list[RawSet] = field(default_factory=list)


@dataclass(slots=True, kw_only=True)
class MissionRecord:
    """A mission with where it is stored: its message and the message's status."""

    message_id: int
    mission_id: int
    status: str
    mission: Mission


@dataclass(slots=True, kw_only=True)
class AirspaceRecord:
    message_id: int
    airspace_id: int
    status: str
    airspace: Airspace


# --------------------------------------------------------------------------- writes


def message_kind(decoded: object) -> str:
    if isinstance(decoded, AirTaskingOrder):
        return "ato"
    if isinstance(decoded, AirspaceControlOrder):
        return "aco"
    if isinstance(decoded, AirTask):
        return "airtask"
    return "generic"


def bulk_insert(session: Session, table: type, rows: list[dict[str, Any]]) -> None:
    """Public name of :func:`_bulk` (for the service tables: the audit trail)."""
    _bulk(session, table, rows)


def _bulk(
    session: Session, table: type, rows: list[dict[str, Any]], *, ids: bool = False
) -> list[int] | None:
    """Insert ``rows`` (dicts keyed by column name, all with the same keys) into ``table``'s
    table inside the session's transaction, in one bulk operation: ``COPY ... FROM STDIN`` on
    PostgreSQL (psycopg), one DBAPI ``executemany`` on SQLite, a Core executemany INSERT
    elsewhere. Values go through the columns' own conversions (JSON text, UTC timestamps).

    On PostgreSQL a few rows (the usual case: the rows of one message, or of one batch) go in
    as one multi-row ``INSERT ... VALUES``: one round trip, where COPY takes several.

    ``ids=True`` returns the new rows' ids in order. SQLite: a table with an INTEGER PRIMARY
    KEY (no AUTOINCREMENT) gives each new row one more than the largest id in it, so one
    executemany makes consecutive ids ending at ``last_insert_rowid()``. PostgreSQL: up to 100
    rows go in as a pipelined one-row ``INSERT ... RETURNING id`` each, so the ids come in
    the rows' order. Otherwise it returns None and the caller queries them."""
    if not rows:
        return [] if ids else None
    tbl = table.__table__  # type: ignore[attr-defined]
    conn = session.connection()
    dialect = conn.dialect
    driver = dialect.name, dialect.driver
    if driver not in (("sqlite", "pysqlite"), ("postgresql", "psycopg")):
        conn.execute(insert(tbl), rows)
        return None
    names = list(rows[0])
    key = (tbl.name, dialect.name, tuple(names))
    plan = _BULK_SQL.get(key)
    if plan is None:
        prep = dialect.identifier_preparer
        cols_sql = ", ".join(prep.quote(n) for n in names)
        name = prep.format_table(tbl)
        if dialect.name == "postgresql":
            sql = f"COPY {name} ({cols_sql}) FROM STDIN"
        else:
            sql = f"INSERT INTO {name} ({cols_sql}) VALUES ({', '.join('?' for _ in names)})"
        plan = _BULK_SQL[key] = (sql, _converters(tbl, names, dialect))
    sql, convs = plan
    # PostgreSQL: COPY is the faster way in, even for 3 rows; only when the ids are wanted do a
    # few rows go in as a one-row INSERT ... RETURNING id run by executemany (psycopg pipelines
    # it: one round trip; the statement is short, so psycopg parses and prepares it once),
    # where COPY then a SELECT of the ids takes several round trips
    pg_values = ids and dialect.name == "postgresql" and len(rows) <= 100
    # column by column: one list per column, converted where the column type needs it, then
    # zipped into row tuples (C loops instead of a generator per row)
    cols: list[Any] = []
    for n, c in zip(names, convs, strict=True):
        col = [r[n] for r in rows]
        if c is not None:
            col = [None if v is None else c(v) for v in col]
        cols.append(col)
    data = list(zip(*cols, strict=True))
    raw = conn.connection.dbapi_connection
    assert raw is not None
    cur = raw.cursor()
    try:
        if pg_values:
            into = sql[len("COPY ") : -len(" FROM STDIN")]
            one = ", ".join("%s" for _ in names)
            cur.executemany(  # type: ignore[call-arg]
                f"INSERT INTO {into} VALUES ({one}) RETURNING id", data, returning=True
            )
            new_ids = []
            while True:  # one result set per row, in the order of the rows
                new_ids.append(cur.fetchone()[0])
                if not cur.nextset():
                    break
            return new_ids
        if dialect.name == "postgresql":
            with cur.copy(sql) as cp:  # type: ignore[attr-defined]
                for t in data:
                    cp.write_row(t)
            return None
        cur.executemany(sql, data)
        if not ids:
            return None
        last = cur.execute("SELECT last_insert_rowid()").fetchone()[0]
        if last >= (1 << 63) - 1:  # pragma: no cover - ids past the largest: SQLite picks at random
            return None
        return list(range(last - len(data) + 1, last + 1))
    finally:
        cur.close()


_BULK_SQL: dict[tuple[str, str, tuple[str, ...]], tuple[str, list[Any]]] = {}


# Deferred child rows. Within one write transaction the ingest of a batch of messages writes
# each message's parents (message, tasking units, missions, airspaces: their ids are needed)
# at once, and collects the rows under them (aircraft, locations, targets, route points,
# periods, control points, kept sets) per table, to write them with one bulk insert per table
# for the whole batch. Nothing in the ingest path reads those rows back before the commit
# except merge_airspace_changes, which writes them first; a before-commit hook writes what is
# left, and a rollback drops it with the rest.
_PENDING = "gateway.pending_rows"
#: message id -> its REF rows (id, type, originator, serial) just written by save_message
_NEW_REFS = "gateway.new_refs"


def defer_child_rows(session: Session) -> None:
    """From now until the commit, collect child rows in ``session`` instead of writing each
    message's at once (see above)."""
    session.info[_PENDING] = {}


def flush_pending(session: Session) -> None:
    """Write the child rows collected by :func:`defer_child_rows` (one bulk insert per table
    and column set)."""
    pending = session.info.get(_PENDING)
    if not pending:
        return
    items = list(pending.items())
    pending.clear()
    for (table, _), rows in items:
        _bulk(session, table, rows)


def _child_bulk(session: Session, table: type, rows: list[dict[str, Any]]) -> None:
    pending = session.info.get(_PENDING)
    if pending is None:
        _bulk(session, table, rows)
    elif rows:
        pending.setdefault((table, tuple(rows[0])), []).extend(rows)


@event.listens_for(Session, "before_commit")
def _write_pending(session: Session) -> None:
    flush_pending(session)
    session.info.pop(_PENDING, None)
    session.info.pop(_NEW_REFS, None)


@event.listens_for(Session, "after_rollback")
def _drop_pending(session: Session) -> None:
    session.info.pop(_PENDING, None)
    session.info.pop(_NEW_REFS, None)


def _insert_persistent(session: Session, row: Any) -> None:
    """INSERT one new ORM object's row straight through the DBAPI cursor and attach the
    object to the session as persistent (as if loaded): the same row and the same object as
    ``session.add(row); session.flush()`` give, without a unit-of-work flush. Every column is
    written (unset ones as their scalar default or NULL), so nothing is left to load later.
    Other drivers, and objects with pending relationships, go through the ORM flush."""
    tbl = type(row).__table__
    conn = session.connection()
    dialect = conn.dialect
    if (dialect.name, dialect.driver) not in (("sqlite", "pysqlite"), ("postgresql", "psycopg")):
        session.add(row)
        session.flush()
        return
    # Unset columns are filled straight into the instance dict (no attribute events): the
    # object has no history to keep, make_transient_to_detached below takes the dict as the
    # loaded state.
    state = row.__dict__
    values: dict[str, Any] = {}
    for c in tbl.columns:
        if c.primary_key:
            continue
        v = state.get(c.key)
        if v is None and c.default is not None:
            v = c.default.arg([]) if c.default.is_callable else c.default.arg
            if isinstance(v, list):  # default=list is called with a context: give a new list
                v = []
            state[c.key] = v
        elif c.key not in state:
            state[c.key] = None
        values[c.key] = v
    names = list(values)
    convs = _converters(tbl, names, dialect)
    params = tuple(
        v if (v := values[n]) is None or cv is None else cv(v)
        for n, cv in zip(names, convs, strict=True)
    )
    prep = dialect.identifier_preparer
    cols = ", ".join(prep.quote(n) for n in names)
    raw = conn.connection.dbapi_connection
    assert raw is not None
    cur = raw.cursor()
    try:
        if dialect.name == "postgresql":
            sql = (
                f"INSERT INTO {prep.format_table(tbl)} ({cols}) VALUES "
                f"({', '.join('%s' for _ in names)}) RETURNING id"
            )
        else:
            sql = (
                f"INSERT INTO {prep.format_table(tbl)} ({cols}) VALUES "
                f"({', '.join('?' for _ in names)})"
            )
        try:
            cur.execute(sql, params)
        except dialect.loaded_dbapi.IntegrityError as exc:
            raise IntegrityError(sql, params, exc) from exc
        new_id = cur.fetchone()[0] if dialect.name == "postgresql" else cur.lastrowid
    finally:
        cur.close()
    row.id = new_id
    make_transient_to_detached(row)
    session.add(row)


_json_any = json.JSONEncoder(ensure_ascii=False, separators=(",", ":")).encode
_json_str = json.encoder.encode_basestring  # type: ignore[attr-defined]


def _json_text(v: Any) -> str:
    """Compact JSON text of ``v`` (ensure_ascii off), as the JSON column would write it. A
    list of strings (the fields of a kept set, the commonest value) is joined directly."""
    if type(v) is list and all(type(x) is str for x in v):
        return "[" + ",".join(map(_json_str, v)) + "]"
    return _json_any(v)


_SQLITE_DT_FORMAT = (
    "%(year)04d-%(month)02d-%(day)02d %(hour)02d:%(minute)02d:%(second)02d.%(microsecond)06d"
)


def _sqlite_utc_text(v: Any) -> str:
    """A UtcDateTime value as SQLite stores it (SQLAlchemy's default DATETIME format, naive
    UTC): ``UtcDateTime.process_bind_param`` then the DATETIME bind processor, in one step."""
    if not isinstance(v, datetime):
        raise TypeError(f"expected a datetime, got {type(v).__name__}")
    if v.tzinfo is not None:
        v = v.astimezone(UTC).replace(tzinfo=None)
    return v.isoformat(" ", "microseconds")


_CONVERTERS: dict[tuple[str, str, tuple[str, ...]], list[Any]] = {}


def _converters(tbl: Any, names: list[str], dialect: Any) -> list[Any]:
    """Per column: None (value as is) or a function to the driver's value."""
    key = (tbl.name, dialect.name, tuple(names))
    found = _CONVERTERS.get(key)
    if found is not None:
        return found
    out: list[Any] = []
    for n in names:
        t = tbl.c[n].type
        if isinstance(t, JSON):
            out.append(_json_text)
        elif isinstance(t, UtcDateTime):
            if dialect.name == "sqlite":
                impl = t.dialect_impl(dialect)
                fmt = getattr(impl.impl_instance, "_storage_format", None)
                if fmt == _SQLITE_DT_FORMAT:
                    out.append(_sqlite_utc_text)
                else:  # pragma: no cover - a changed storage format: SQLAlchemy's own path
                    out.append(impl.bind_processor(dialect))
            else:
                out.append(lambda v, _t=t, _d=dialect: _t.process_bind_param(v, _d))
        else:
            out.append(None)
    _CONVERTERS[key] = out
    return out


def _core(session: Session) -> Any:
    """The session's connection for Core statements, after the autoflush an ORM query would
    have done (so pending changes, e.g. a superseded status, are visible to the query)."""
    if session.autoflush:
        session.flush()
    return session.connection()


# Statements of the per-message ingest path, built once with bound parameters: building a
# select() costs more CPU than running it on a small indexed table, and a built statement
# also hits SQLAlchemy's compiled cache straight away.
_STMTS: dict[Any, Any] = {}


def _stmt(key: Any, build: Any) -> Any:
    found = _STMTS.get(key)
    if found is None:
        found = _STMTS[key] = build()
    return found


# The same statements run straight on the DBAPI cursor (SQLite, psycopg): compiled once per
# dialect to SQL text, then executed with plain values. SQLAlchemy's execute costs about
# 100 us per statement in Python, several times what SQLite takes to answer these indexed
# look-ups, and the ingest path runs several per message. Values and results are plain
# strings and integers, which need no type processing either way.
def _in_force(col: Any) -> Any:
    """``col IN CURRENT_STATUSES`` as plain equalities (no expanding parameter), so the
    statement compiles once to SQL text for :func:`_raw`."""
    return or_(*(col == v for v in CURRENT_STATUSES))


_RAW: dict[tuple[Any, str], tuple[str, tuple[str, ...] | None, dict[str, Any]]] = {}


def _raw(
    session: Session, key: Any, build: Any, params: dict[str, Any], *, many: bool = False
) -> Any:
    """Run ``_stmt(key, build)`` with ``params`` (a dict, or with ``many`` a list of dicts).
    Returns the rows as tuples for a SELECT (or a statement with RETURNING), else the row
    count. Drivers other than pysqlite and psycopg go through SQLAlchemy."""
    conn = _core(session)
    dialect = conn.dialect
    if (dialect.name, dialect.driver) not in (("sqlite", "pysqlite"), ("postgresql", "psycopg")):
        res = conn.execute(_stmt(key, build), params)
        return list(res.tuples()) if res.returns_rows else res.rowcount
    plan = _RAW.get((key, dialect.name))
    if plan is None:
        compiled = _stmt(key, build).compile(
            dialect=dialect, compile_kwargs={"render_postcompile": True}
        )
        order = tuple(compiled.positiontup) if compiled.positional else None
        plan = _RAW[(key, dialect.name)] = (compiled.string, order, dict(compiled.params))
    sql, order, fixed = plan

    def bind(p: dict[str, Any]) -> Any:
        full = {**fixed, **p}
        return tuple(full[k] for k in order) if order is not None else full

    raw = conn.connection.dbapi_connection
    assert raw is not None
    cur = raw.cursor()
    try:
        if many:
            cur.executemany(sql, [bind(p) for p in params])
            return cur.rowcount
        cur.execute(sql, bind(params))
        if cur.description is not None:
            return cur.fetchall()
        return cur.rowcount
    finally:
        cur.close()


def _ids(session: Session, table: Any, message_id: int) -> list[int]:
    # Core on the session's connection: no ORM compile/row processing for a column of ints.
    stmt = _stmt(
        ("ids", table),
        lambda: select(table.id).where(table.message_id == bindparam("mid")).order_by(table.seq),
    )
    return list(_core(session).execute(stmt, {"mid": message_id}).scalars())


def save_message(
    session: Session,
    decoded: object,
    *,
    raw_text: str,
    sha256: str | None = None,
    source: str | None = None,
    start_line: int | None = None,
    warnings: Iterable[Any] = (),
    received_at: datetime | None = None,
    status: str = "stored",
) -> MessageRow:
    """Store one decoded message (``decoded.header`` a :class:`MessageHeader`; ATO, AIRTASK and
    FRAGO missions, ACO airspaces and raw sets when the object has them) with its raw text.

    Raises :class:`sqlalchemy.exc.IntegrityError` when a message with the same SHA-256 is
    already stored (the caller reports it as a duplicate).
    """
    header: MessageHeader = decoded.header  # type: ignore[attr-defined]
    cols = convert.header_columns(header)
    row = MessageRow(
        sha256=sha256 or sha256_text(raw_text),
        source=source,
        start_line=start_line,
        raw_text=raw_text,
        size_bytes=len(raw_text.encode("utf-8", "surrogatepass")),
        kind=message_kind(decoded),
        received_at=received_at or now_utc(),
        status=status,
        warnings=list(warnings),
        area=getattr(decoded, "area", None),
        area_serial=getattr(decoded, "aco_serial", None),
        datum=getattr(decoded, "datum", None),
        general_text=[list(p) for p in getattr(decoded, "general_text", None) or []] or None,
        **cols,
    )
    _insert_persistent(session, row)  # the id; a duplicate SHA-256 fails here
    mid = row.id

    ref_rows = convert.reference_rows(mid, header.references)
    ref_ids = _bulk(session, MessageReferenceRow, ref_rows, ids=True)
    if ref_ids is not None:  # resolve_references then needs no query for them
        session.info.setdefault(_NEW_REFS, {})[mid] = [
            (i, r["message_type"], r["originator"], r["serial"])
            for i, r in zip(ref_ids, ref_rows, strict=True)
        ]
    _child_bulk(
        session,
        RawSetRow,
        convert.raw_set_rows(mid, list(getattr(decoded, "raw_sets", None) or [])),
    )
    missions: list[Mission] = list(getattr(decoded, "missions", None) or [])
    if missions:
        _save_missions(session, mid, missions)
    spaces: list[Airspace] = list(getattr(decoded, "airspaces", None) or [])
    if spaces:
        _save_airspaces(session, mid, spaces)
    return row


def _save_missions(session: Session, mid: int, missions: list[Mission]) -> None:
    unit_seq: dict[tuple[Any, ...], int] = {}
    for m in missions:
        key = convert.unit_key(m)
        if key not in unit_seq and any(v is not None for v in key):
            unit_seq[key] = len(unit_seq)
    unit_ids = _bulk(
        session,
        TaskingUnitRow,
        [convert.unit_row(mid, s, k) for k, s in unit_seq.items()],
        ids=True,
    )
    if unit_ids is None:
        unit_ids = _ids(session, TaskingUnitRow, mid)
    rows = []
    for i, m in enumerate(missions):
        s = unit_seq.get(convert.unit_key(m))
        rows.append(convert.mission_row(mid, unit_ids[s] if s is not None else None, i, m))
    ids = _bulk(session, MissionRow, rows, ids=True)
    if ids is None:
        ids = _ids(session, MissionRow, mid)
    aircraft: list[dict[str, Any]] = []
    locations: list[dict[str, Any]] = []
    targets: list[dict[str, Any]] = []
    route: list[dict[str, Any]] = []
    raw: list[dict[str, Any]] = []
    for mission_id, m in zip(ids, missions, strict=True):
        aircraft += convert.aircraft_rows(mission_id, m.aircraft)
        locations += convert.location_rows(mission_id, m.locations)
        targets += convert.target_rows(mission_id, m.targets)
        route += convert.route_rows(mission_id, m.route)
        raw += convert.raw_set_rows(mid, m.raw_sets, mission_id=mission_id)
    _child_bulk(session, AircraftRow, aircraft)
    _child_bulk(session, MissionLocationRow, locations)
    _child_bulk(session, TargetRow, targets)
    _child_bulk(session, RoutePointRow, route)
    _child_bulk(session, RawSetRow, raw)


def _save_airspaces(session: Session, mid: int, spaces: list[Airspace]) -> None:
    ids = _bulk(
        session,
        AirspaceRow,
        [convert.airspace_row(mid, i, a) for i, a in enumerate(spaces)],
        ids=True,
    )
    if ids is None:
        ids = _ids(session, AirspaceRow, mid)
    periods: list[dict[str, Any]] = []
    points: list[dict[str, Any]] = []
    raw: list[dict[str, Any]] = []
    for airspace_id, a in zip(ids, spaces, strict=True):
        periods += convert.period_rows(airspace_id, a.periods)
        points += convert.control_point_rows(airspace_id, a.control_points)
        raw += convert.raw_set_rows(mid, a.raw_sets, airspace_id=airspace_id)
    _child_bulk(session, AirspacePeriodRow, periods)
    _child_bulk(session, ControlPointRow, points)
    _child_bulk(session, RawSetRow, raw)


def record_rejection(
    session: Session,
    *,
    raw_text: str,
    errors: Sequence[dict[str, Any]],
    source: str | None = None,
    start_line: int | None = None,
    sha256: str | None = None,
    size_bytes: int | None = None,
    truncated: bool = False,
    header: MessageHeader | None = None,
    received_at: datetime | None = None,
) -> RejectionRow:
    """Keep input that was not taken, with its errors (``GatewayError.to_dict()`` objects)."""
    row = RejectionRow(
        received_at=received_at or now_utc(),
        source=source,
        start_line=start_line,
        sha256=sha256 or sha256_text(raw_text),
        raw_text=raw_text,
        truncated=truncated,
        size_bytes=size_bytes
        if size_bytes is not None
        else len(raw_text.encode("utf-8", "surrogatepass")),
        identifier=header.identifier if header else None,
        originator=header.originator if header else None,
        serial=header.serial if header else None,
        errors=list(errors),
    )
    session.add(row)
    session.flush()
    return row


def find_by_sha256(session: Session, sha256: str) -> MessageRow | None:
    stmt = _stmt(
        "row_by_sha", lambda: select(MessageRow).where(MessageRow.sha256 == bindparam("sha"))
    )
    return session.execute(stmt, {"sha": sha256}).scalar()


def stored_headers_by_sha256(
    session: Session, shas: Sequence[str]
) -> dict[str, tuple[int, str | None, str | None, str | None, str | None]]:
    """``sha256 -> (id, identifier, originator, serial, qualifier)`` of the stored messages
    among ``shas``: one indexed query (Core, no ORM objects)."""
    if not shas:
        return {}
    M = MessageRow
    stmt = _stmt(
        "headers_by_sha",
        lambda: select(M.sha256, M.id, M.identifier, M.originator, M.serial, M.qualifier).where(
            M.sha256.in_(bindparam("shas", expanding=True))
        ),
    )
    out = {}
    for i in range(0, len(shas), 500):
        for sha, *rest in _core(session).execute(stmt, {"shas": list(shas[i : i + 500])}):
            out[sha] = tuple(rest)
    return out  # type: ignore[return-value]


def _lock(stmt: Any, session: Session) -> Any:
    if session.get_bind().dialect.name == "postgresql":
        return stmt.with_for_update()
    return stmt


def current_versions(
    session: Session, identifier: str, originator: str, serial: str | None, exclude: int
) -> list[MessageRow]:
    stmt = select(MessageRow).where(
        MessageRow.identifier == identifier,
        MessageRow.originator == originator,
        MessageRow.serial.is_(None) if serial is None else MessageRow.serial == serial,
        MessageRow.status.in_(CURRENT_STATUSES),
        MessageRow.id != exclude,
    )
    return list(session.execute(_lock(stmt.order_by(MessageRow.id), session)).scalars())


def current_version_ids(
    session: Session, identifier: str, originator: str, serial: str | None, exclude: int
) -> list[int]:
    """The ids :func:`current_versions` would return (same locking), without ORM objects."""
    if identifier is None or originator is None:  # (= NULL would differ from IS NULL)
        stmt = select(MessageRow.id).where(
            MessageRow.identifier == identifier,
            MessageRow.originator == originator,
            MessageRow.serial.is_(None) if serial is None else MessageRow.serial == serial,
            MessageRow.status.in_(CURRENT_STATUSES),
            MessageRow.id != exclude,
        )
        stmt = _lock(stmt.order_by(MessageRow.id), session)
        return list(_core(session).execute(stmt).scalars())
    pg = session.get_bind().dialect.name == "postgresql"

    def build() -> Any:
        M = MessageRow
        st = select(M.id).where(
            M.identifier == bindparam("ident"),
            M.originator == bindparam("orig"),
            M.serial.is_(None) if serial is None else M.serial == bindparam("serial"),
            _in_force(M.status),
            M.id != bindparam("excl"),
        )
        st = st.order_by(M.id)
        return st.with_for_update() if pg else st

    params = {"ident": identifier, "orig": originator, "excl": exclude}
    if serial is not None:
        params["serial"] = serial
    return [r[0] for r in _raw(session, ("current_ids", serial is None, pg), build, params)]


def supersede_previous(session: Session, row: MessageRow) -> MessageRow | None:
    """For a CHG / UPD / AMP message: mark the earlier version(s) in force with the same
    identifier, originator and serial superseded, and this one ``amended``; return the
    version it replaced (None when there was none, the message then stays ``stored``).

    A qualified message older than the version in force (a lower qualifier serial of the
    same qualifier) is itself marked superseded by that version.
    """
    previous = current_versions(session, row.identifier, row.originator, row.serial, row.id)
    if not previous:
        # PostgreSQL, READ COMMITTED: when the version we waited for was superseded meanwhile
        # by another process, that statement could not see the newer version; a new statement
        # (a new snapshot) does.
        previous = current_versions(session, row.identifier, row.originator, row.serial, row.id)
    if not previous:
        return None
    latest = previous[-1]
    if (
        latest.qualifier in AMENDING_QUALIFIERS
        and latest.qualifier == row.qualifier
        and latest.qualifier_serial is not None
        and row.qualifier_serial is not None
        and latest.qualifier_serial > row.qualifier_serial
    ):
        row.status = "superseded"
        row.superseded_by_id = latest.id
        row.status_changed_at = now_utc()
        row.warnings = [
            *row.warnings,
            {
                "message": f"arrived after {latest.qualifier}/{latest.qualifier_serial} "
                f"(message {latest.id}); stored as superseded",
                "rule": "amendments apply in qualifier-serial order",
            },
        ]
        row.supersedes_id = None
        session.flush()
        return latest
    t = now_utc()
    for p in previous:
        p.status = "superseded"
        p.superseded_by_id = row.id
        p.status_changed_at = t
    row.status = "amended"
    row.supersedes_id = latest.id
    session.flush()
    return latest


#: ACMSTAT / CMSTAT words of an ACO change: what each ACM does to the version in force.
ACM_ADD, ACM_CHANGE, ACM_DELETE = "ADD", "CHANGE", "DELETE"


def merge_airspace_changes(
    session: Session, previous_message_id: int, changes: list[Airspace]
) -> tuple[list[Airspace], list[dict[str, Any]]]:
    """The airspaces of an ACO change applied to the version in force.

    An amending ACO (CHG / UPD / AMP) whose ACMs carry ACMSTAT / CMSTAT words changes the
    earlier version ACM by ACM: ``CHANGE`` replaces the ACM of the same name, ``ADD`` adds one,
    ``DELETE`` removes the named ACM; ACMs it does not name are carried over unchanged (their
    verbatim sets stay with the earlier message). Returns the merged list and warnings for
    names that do not match."""
    flush_pending(session)  # the earlier version may be in this very batch
    merged = list_airspaces(session, message_id=previous_message_id, include_superseded=True)
    for a in merged:
        a.raw_sets = []
    index = {a.name.upper(): i for i, a in enumerate(merged)}
    warnings: list[dict[str, Any]] = []
    deleted: set[int] = set()
    for a in changes:
        word = (a.status or ACM_ADD).upper()
        key = a.name.upper()
        if word == ACM_DELETE:
            if key in index:
                deleted.add(index[key])
            else:
                warnings.append(_acm_warning(a.name, "DELETE", previous_message_id))
        elif word == ACM_CHANGE and key in index:
            merged[index[key]] = a
        else:
            if word == ACM_CHANGE:
                warnings.append(_acm_warning(a.name, "CHANGE", previous_message_id))
            if key in index:
                merged[index[key]] = a
            else:
                index[key] = len(merged)
                merged.append(a)
    return [a for i, a in enumerate(merged) if i not in deleted], warnings


def _acm_warning(name: str, word: str, msg_id: int) -> dict[str, Any]:
    return {
        "message": f"ACMSTAT {word} names ACM {name!r}, which message #{msg_id} does not hold",
        "rule": "ACMSTAT",
        "set_id": "ACMSTAT",
    }


def find_referenced_id(
    session: Session,
    message_type: str | None,
    originator: str | None,
    serial: str | None,
) -> int | None:
    """The id of the newest stored message a REF points at (type, originator and serial when
    given): the newest one in force, else the newest of any status. One indexed query."""
    if not message_type or not originator:
        return None
    M = MessageRow

    def build() -> Any:
        st = select(M.id).where(
            M.identifier == bindparam("ident"), M.originator == bindparam("orig")
        )
        if serial:
            st = st.where(M.serial == bindparam("serial"))
        in_force = case((_in_force(M.status), 0), else_=1)
        return st.order_by(in_force, M.id.desc()).limit(1)

    params = {"ident": message_type.upper(), "orig": originator}
    if serial:
        params["serial"] = serial
    found = _raw(session, ("referenced", bool(serial)), build, params)
    return found[0][0] if found else None


def find_referenced(session: Session, ref: MessageReference) -> MessageRow | None:
    """The newest stored message a REF points at (type, originator and serial when given)."""
    found = find_referenced_id(session, ref.message_type, ref.originator, ref.serial)
    return None if found is None else session.get(MessageRow, found)


def cancel_message(session: Session, target: MessageRow, by: MessageRow) -> None:
    """MSGCORRCANX cancels ``target`` (seed L18498: "used to cancel a message(s)")."""
    target.status = "cancelled"
    target.status_changed_at = now_utc()
    by.corrects_id = target.id
    session.flush()


def correct_message(session: Session, target: MessageRow, by: MessageRow) -> None:
    """MSGCORRCANX corrects ``target`` (seed L18498-L18500): the target stays in force, marked
    ``amended``, and the correction points at it."""
    if target.status in CURRENT_STATUSES:
        target.status = "amended"
        target.status_changed_at = now_utc()
    by.corrects_id = target.id
    session.flush()


def resolve_references(session: Session, row: MessageRow) -> int:
    """Link this message's REF sets to the messages they name, and earlier messages' dangling
    REFs to this one (an ATO received before its ACO). Returns the number of links made."""
    made = 0
    R = MessageReferenceRow
    refs = session.info.get(_NEW_REFS, {}).pop(row.id, None)  # as save_message wrote them
    if refs is None:
        refs = _raw(
            session,
            "refs_of",
            lambda: select(R.id, R.message_type, R.originator, R.serial).where(
                R.message_id == bindparam("mid")
            ),
            {"mid": row.id},
        )
    links = []
    for ref_id, message_type, originator, serial in refs:
        target_id = find_referenced_id(session, message_type, originator, serial)
        if target_id is not None and target_id != row.id:
            links.append({"rid": ref_id, "tid": target_id})
    if links:
        _raw(
            session,
            "link_ref",
            lambda: (
                update(R)
                .where(R.id == bindparam("rid"))
                .values(referenced_message_id=bindparam("tid"))
            ),
            links,
            many=True,
        )
        made += len(links)
    if row.identifier is not None and row.originator is not None:
        # Earlier messages' dangling REFs to this one. ``serial = :serial`` with a NULL serial
        # is never true, so the condition is the same as the ORM form below.
        n = _raw(
            session,
            "link_dangling",
            lambda: (
                update(R)
                .where(
                    R.referenced_message_id.is_(None),
                    R.message_id != bindparam("mid"),
                    func.upper(R.message_type) == bindparam("ident"),
                    R.originator == bindparam("orig"),
                    or_(R.serial.is_(None), R.serial == bindparam("b_serial")),
                )
                .values(referenced_message_id=bindparam("mid"))
            ),
            {
                "mid": row.id,
                "ident": row.identifier,
                "orig": row.originator,
                "b_serial": row.serial,
            },
        )
        return made + max(0, int(n or 0))
    cond = [
        MessageReferenceRow.referenced_message_id.is_(None),
        MessageReferenceRow.message_id != row.id,
        func.upper(MessageReferenceRow.message_type) == row.identifier,
        MessageReferenceRow.originator == row.originator,
    ]
    serial_ok = or_(MessageReferenceRow.serial.is_(None), MessageReferenceRow.serial == row.serial)
    res = session.execute(
        update(MessageReferenceRow)
        .where(*cond, serial_ok)
        .values(referenced_message_id=row.id)
        .execution_options(synchronize_session=False)
    )
    made += int(getattr(res, "rowcount", 0) or 0)
    session.flush()
    return made


# --------------------------------------------------------------------------- reads


def _message_record(session: Session, row: MessageRow, *, with_text: bool) -> MessageRecord:
    n_missions = session.execute(
        select(func.count()).select_from(MissionRow).where(MissionRow.message_id == row.id)
    ).scalar_one()
    n_spaces = session.execute(
        select(func.count()).select_from(AirspaceRow).where(AirspaceRow.message_id == row.id)
    ).scalar_one()
    return MessageRecord(
        id=row.id,
        kind=row.kind,
        status=row.status,
        header=convert.header_from_row(row),
        sha256=row.sha256,
        source=row.source,
        start_line=row.start_line,
        received_at=row.received_at,
        warnings=list(row.warnings or []),
        supersedes_id=row.supersedes_id,
        superseded_by_id=row.superseded_by_id,
        corrects_id=row.corrects_id,
        referenced_message_ids=[r.referenced_message_id for r in row.references],
        mission_count=int(n_missions),
        airspace_count=int(n_spaces),
        raw_text=row.raw_text if with_text else None,
        area=row.area,
        area_serial=row.area_serial,
        datum=row.datum,
        general_text=[(str(a), str(b)) for a, b in (row.general_text or [])],
        raw_sets=[convert.raw_set_from_row(r) for r in row.raw_sets] if with_text else [],
    )


def get_message(
    session: Session, message_id: int, *, with_text: bool = True
) -> MessageRecord | None:
    """One stored message by database id (raw text and raw sets included by default)."""
    row = session.get(MessageRow, message_id)
    if row is None:
        return None
    return _message_record(session, row, with_text=with_text)


def list_messages(
    session: Session,
    *,
    identifier: str | None = None,
    status: str | None = None,
    limit: int | None = None,
) -> list[MessageRecord]:
    stmt = select(MessageRow).options(selectinload(MessageRow.references))
    if identifier:
        stmt = stmt.where(MessageRow.identifier == identifier.upper())
    if status:
        stmt = stmt.where(MessageRow.status == status)
    stmt = stmt.order_by(MessageRow.id)
    if limit:
        stmt = stmt.limit(limit)
    rows = session.execute(stmt).scalars().all()
    return [_message_record(session, r, with_text=False) for r in rows]


def list_rejections(session: Session, *, limit: int | None = None) -> list[RejectionRow]:
    stmt = select(RejectionRow).order_by(RejectionRow.id)
    if limit:
        stmt = stmt.limit(limit)
    return list(session.execute(stmt).scalars())


_MISSION_LOAD = (
    selectinload(MissionRow.unit_row),
    selectinload(MissionRow.aircraft),
    selectinload(MissionRow.locations),
    selectinload(MissionRow.targets),
    selectinload(MissionRow.route),
)


def _mission_load(raw_sets: bool) -> tuple[Any, ...]:
    if raw_sets:
        return (*_MISSION_LOAD, selectinload(MissionRow.raw_sets))
    return _MISSION_LOAD  # and the conversion does not touch MissionRow.raw_sets


def list_mission_records(
    session: Session,
    *,
    mission_number: str | None = None,
    message_id: int | None = None,
    include_superseded: bool = False,
    limit: int | None = None,
    raw_sets: bool = True,
    mission_type: str | None = None,
    bbox: tuple[float, float, float, float] | None = None,
) -> list[MissionRecord]:
    """Missions with their message id and status; by default only those of messages in force,
    in order of message then mission. ``raw_sets=False`` leaves the verbatim sets out (the
    missions then have empty ``raw_sets``), which makes long listings much cheaper.

    ``mission_type``: only missions whose primary or secondary mission type is exactly this.
    ``bbox`` ``(min_lon, min_lat, max_lon, max_lat)``: only missions with at least one point
    (departure or recovery position, AMSNLOC point, target DMPI, route point) inside it, edges
    included. Both filters run in the database (the AMSNLOC points, kept as GeoJSON text, are
    tested from their text alone), so only the missions returned are converted."""
    conds: list[Any] = []
    if not include_superseded:
        conds.append(MessageRow.status.in_(CURRENT_STATUSES))
    if mission_number is not None:
        conds.append(MissionRow.mission_number == mission_number)
    if message_id is not None:
        conds.append(MissionRow.message_id == message_id)
    if mission_type is not None:
        conds.append(
            or_(
                MissionRow.primary_mission_type == mission_type,
                MissionRow.secondary_mission_type == mission_type,
            )
        )
    if bbox is not None:
        conds.append(_mission_bbox_condition(session, conds, bbox))
    stmt = (
        select(MissionRow, MessageRow.status)
        .join(MessageRow, MessageRow.id == MissionRow.message_id)
        .options(*_mission_load(raw_sets))
        .where(*conds)
    )
    stmt = stmt.order_by(MissionRow.message_id, MissionRow.seq)
    if limit:
        stmt = stmt.limit(limit)
    return [
        MissionRecord(
            message_id=m.message_id,
            mission_id=m.id,
            status=status,
            mission=convert.mission_from_row(m, raw_sets=raw_sets),
        )
        for m, status in session.execute(stmt).all()
    ]


def _mission_bbox_condition(
    session: Session, conds: list[Any], bbox: tuple[float, float, float, float]
) -> Any:
    """A WHERE condition on MissionRow: a point of the mission lies in ``bbox``. The missions
    ``conds`` admit are narrowed in SQL on their stored extent, and the exact point test runs
    on those candidates only (:mod:`gateway.store.queries`)."""
    from .queries import extent_prefilter, missions_with_point_in

    pre = extent_prefilter(session, bbox)
    if pre is None:  # no mission has a point
        return false()
    M = MissionRow
    candidates = session.execute(
        select(M.id).join(MessageRow, MessageRow.id == M.message_id).where(*conds, pre)
    ).scalars()
    hits = missions_with_point_in(session, [int(x) for x in candidates], bbox)
    return M.id.in_(sorted(hits))


def list_missions(session: Session, **filters: Any) -> list[Mission]:
    """Missions as model objects (filters as :func:`list_mission_records`)."""
    return [r.mission for r in list_mission_records(session, **filters)]


def get_mission_record(
    session: Session, mission_number: str, *, message_id: int | None = None
) -> MissionRecord | None:
    """The current version of a mission: from the newest message in force that holds it."""
    stmt = (
        select(MissionRow, MessageRow.status)
        .join(MessageRow, MessageRow.id == MissionRow.message_id)
        .where(MissionRow.mission_number == mission_number)
        .where(MessageRow.status.in_(CURRENT_STATUSES))
        .options(*_mission_load(True))
        .order_by(MessageRow.id.desc(), MissionRow.seq)
        .limit(1)
    )
    if message_id is not None:
        stmt = stmt.where(MissionRow.message_id == message_id)
    found = session.execute(stmt).first()
    if found is None:
        return None
    m, status = found
    return MissionRecord(
        message_id=m.message_id, mission_id=m.id, status=status, mission=convert.mission_from_row(m)
    )


def get_mission(session: Session, mission_number: str) -> Mission | None:
    """The current (non-superseded, non-cancelled) version of a mission, or None."""
    rec = get_mission_record(session, mission_number)
    return rec.mission if rec is not None else None


def list_airspace_records(
    session: Session,
    *,
    active_at: datetime | None = None,
    message_id: int | None = None,
    name: str | None = None,
    usage: str | None = None,
    include_superseded: bool = False,
    raw_sets: bool = True,
) -> list[AirspaceRecord]:
    """Airspaces with their message id; by default only those of messages in force.

    ``active_at``: only airspaces with an activation period holding that instant (start <= t
    <= end, an open end counting as until further notice); an airspace without periods of its
    own is active during its ACO's PERIOD (or always when neither gives a time).
    ``raw_sets=False`` leaves the verbatim sets out (the airspaces then have empty
    ``raw_sets``): listings that do not show them skip loading them.
    """
    stmt = (
        select(AirspaceRow, MessageRow.status)
        .join(MessageRow, MessageRow.id == AirspaceRow.message_id)
        .options(*_airspace_load(raw_sets))
        .where(*_airspace_conds(active_at, message_id, name, include_superseded))
    )
    stmt = stmt.order_by(AirspaceRow.message_id, AirspaceRow.seq)
    out = [
        AirspaceRecord(
            message_id=a.message_id,
            airspace_id=a.id,
            status=status,
            airspace=convert.airspace_from_row(a, raw_sets=raw_sets),
        )
        for a, status in session.execute(stmt).all()
    ]
    if usage is not None:
        out = [r for r in out if r.airspace.admits(usage)]
    return out


def _airspace_load(raw_sets: bool) -> tuple[Any, ...]:
    return (
        selectinload(AirspaceRow.periods),
        selectinload(AirspaceRow.control_points),
        *((selectinload(AirspaceRow.raw_sets),) if raw_sets else ()),
    )


def _airspace_conds(
    active_at: datetime | None,
    message_id: int | None,
    name: str | None,
    include_superseded: bool,
) -> list[Any]:
    conds: list[Any] = []
    if not include_superseded:
        conds.append(MessageRow.status.in_(CURRENT_STATUSES))
    if message_id is not None:
        conds.append(AirspaceRow.message_id == message_id)
    if name is not None:
        conds.append(AirspaceRow.name == name)
    if active_at is not None:
        from gateway.model import utc

        t = utc(active_at)
        P = AirspacePeriodRow
        own = P.airspace_id == AirspaceRow.id
        in_period = exists(select(P.id).where(own, P.start <= t, or_(P.end.is_(None), P.end >= t)))
        no_period = ~exists(select(P.id).where(own))
        msg_covers = and_(
            or_(MessageRow.period_start.is_(None), MessageRow.period_start <= t),
            or_(MessageRow.period_end.is_(None), MessageRow.period_end >= t),
        )
        conds.append(or_(in_period, and_(no_period, msg_covers)))
    return conds


def list_airspace_keys(
    session: Session,
    *,
    active_at: datetime | None = None,
    message_id: int | None = None,
    name: str | None = None,
    include_superseded: bool = False,
    bbox: tuple[float, float, float, float] | None = None,
) -> list[tuple[int, int, str]]:
    """``(airspace_id, message_id, status)`` of the airspaces :func:`list_airspace_records`
    lists with these filters (``usage`` aside), in its order: one query, no conversion.

    With ``bbox`` (``min_lon, min_lat, max_lon, max_lat``) only the candidates of a vertex
    test: the airspaces whose stored bounding box meets the box (edges included), and those
    with no stored box (NULL: no geometry or no coordinates), which go on to the caller's
    exact test unfiltered. The stored box is the min/max of the very coordinates of the
    GeoJSON the listing shows (``convert.airspace_row``), compared without arithmetic: a
    vertex inside the box implies the overlap, so no airspace the exact test keeps is
    dropped."""
    A = AirspaceRow
    conds = _airspace_conds(active_at, message_id, name, include_superseded)
    if bbox is not None:
        lo_lon, lo_lat, hi_lon, hi_lat = bbox
        conds.append(
            or_(
                and_(
                    A.min_lon <= hi_lon,
                    A.max_lon >= lo_lon,
                    A.min_lat <= hi_lat,
                    A.max_lat >= lo_lat,
                ),
                A.min_lon.is_(None),
                A.max_lon.is_(None),
                A.min_lat.is_(None),
                A.max_lat.is_(None),
            )
        )
    stmt = (
        select(A.id, A.message_id, MessageRow.status)
        .join(MessageRow, MessageRow.id == A.message_id)
        .where(*conds)
        .order_by(A.message_id, A.seq)
    )
    return [(int(a), int(m), str(st)) for a, m, st in session.execute(stmt).all()]


def airspace_records_by_id(
    session: Session, ids: Sequence[int], *, raw_sets: bool = True
) -> list[AirspaceRecord]:
    """The airspaces with these ids (any status), in order of message then airspace."""
    out: list[AirspaceRecord] = []
    for i in range(0, len(ids), 500):
        stmt = (
            select(AirspaceRow, MessageRow.status)
            .join(MessageRow, MessageRow.id == AirspaceRow.message_id)
            .options(*_airspace_load(raw_sets))
            .where(AirspaceRow.id.in_(list(ids[i : i + 500])))
            .order_by(AirspaceRow.message_id, AirspaceRow.seq)
        )
        out += [
            AirspaceRecord(
                message_id=a.message_id,
                airspace_id=a.id,
                status=status,
                airspace=convert.airspace_from_row(a, raw_sets=raw_sets),
            )
            for a, status in session.execute(stmt).all()
        ]
    return out


def list_airspaces(
    session: Session, *, active_at: datetime | None = None, **filters: Any
) -> list[Airspace]:
    """Airspaces of the messages in force as model objects; ``active_at`` as
    :func:`list_airspace_records`."""
    return [r.airspace for r in list_airspace_records(session, active_at=active_at, **filters)]
