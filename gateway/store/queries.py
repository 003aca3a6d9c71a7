"""The store's read queries, in SQLAlchemy Core (on a Core connection or an ORM session alike;
this module imports no ``sqlalchemy.orm``, so ``gateway missions list`` and ``airspaces list``
start without it). Every listing is keys first (one indexed query),
then the rows of those keys converted to model objects: :func:`mission_keys` and
:func:`list_airspace_keys` hold the filters (one implementation each, the service's cached
listings use them directly), :func:`mission_records_by_id` and :func:`airspace_records_by_id`
the loading and conversion, and the ``list_*`` / ``get_*`` functions are the two in a row.

Mission bbox filter: a prefilter in SQL on each mission's stored point extent
(``mission.points_*``, indexed), then the exact point test on the candidates only
(:func:`missions_with_point_in`). Airspace bbox filter: the stored bounding box, a prefilter
the caller's exact geometry test completes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy import Table, and_, exists, func, or_, select

from gateway.model import MessageHeader, Mission, RawSet
from gateway.model.airspace import Airspace

from . import convert
from .airspace_tables import airspace_control_point_table, airspace_period_table, airspace_table
from .message_tables import (
    CURRENT_STATUSES,
    MessageListed,
    message_listing,
    message_table,
    raw_set_table,
    rejection_listing,
)
from .tasking_tables import (
    mission_aircraft_table,
    mission_location_table,
    mission_route_point_table,
    mission_table,
    mission_target_table,
    tasking_unit_table,
)

if TYPE_CHECKING:  # the reads run on a Core connection or an ORM session alike
    from sqlalchemy.engine import Connection
    from sqlalchemy.orm import Session

    Reader = Connection | Session

# Slack on the lower bound of the least-longitude range, in degrees: the widest extent is
# computed in floating point (max_lon - min_lon may round below the true difference by an
# ulp); positions are within +-180 degrees, so 1e-6 deg is orders of magnitude above that.
_SLACK = 1e-6
_CHUNK = 500

BBox = tuple[float, float, float, float]


# --------------------------------------------------------------------------- records


@dataclass(slots=True, kw_only=True)
class MessageRecord:
    """A stored message as the store reports it (header in model form)."""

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


# --------------------------------------------------------------------------- messages


def _message_record(
    listed: MessageListed, *, raw_text: str | None = None, raw_sets: list[RawSet] | None = None
) -> MessageRecord:
    row = listed.row
    return MessageRecord(
        id=row.id,
        kind=row.kind,
        status=row.status,
        header=convert.header_from_row(row, listed.references),
        sha256=row.sha256,
        source=row.source,
        start_line=row.start_line,
        received_at=row.received_at,
        warnings=list(row.warnings or []),
        supersedes_id=row.supersedes_id,
        superseded_by_id=row.superseded_by_id,
        corrects_id=row.corrects_id,
        referenced_message_ids=[r.referenced_message_id for r in listed.references],
        mission_count=listed.mission_count,
        airspace_count=listed.airspace_count,
        raw_text=raw_text,
        area=row.area,
        area_serial=row.area_serial,
        datum=row.datum,
        general_text=[(str(a), str(b)) for a, b in (row.general_text or [])],
        raw_sets=raw_sets or [],
    )


def get_message(
    session: Session, message_id: int, *, with_text: bool = True
) -> MessageRecord | None:
    """One stored message by database id (raw text and raw sets included by default)."""
    found = message_listing(session, message_id=message_id)
    if not found:
        return None
    if not with_text:
        return _message_record(found[0])
    from .messages import MessageRow

    row = session.get(MessageRow, message_id)
    if row is None:  # pragma: no cover - deleted between the two reads
        return None
    return _message_record(
        found[0],
        raw_text=row.raw_text,
        raw_sets=[convert.raw_set_from_row(r) for r in row.raw_sets],
    )


def list_messages(
    session: Reader,
    *,
    identifier: str | None = None,
    status: str | None = None,
    limit: int | None = None,
) -> list[MessageRecord]:
    """:func:`~gateway.store.message_tables.message_listing` as records (headers in model
    form)."""
    listed = message_listing(session, identifier=identifier, status=status, limit=limit)
    return [_message_record(m) for m in listed]


def list_rejections(session: Reader, *, limit: int | None = None) -> list[Any]:
    """:func:`~gateway.store.message_tables.rejection_listing` (rows with the columns of
    ``message_rejection`` as attributes)."""
    return rejection_listing(session, limit=limit)


def _rows_by_id(session: Reader, table: Table, ids: Sequence[int]) -> list[Any]:
    """The rows of ``table`` with these ids (any status), each with its message's status as
    ``message_status``, in order of message then row; ``ids`` in chunks."""
    out: list[Any] = []
    for i in range(0, len(ids), _CHUNK):
        stmt = (
            select(table, message_table.c.status.label("message_status"))
            .join(message_table, message_table.c.id == table.c.message_id)
            .where(table.c.id.in_(list(ids[i : i + _CHUNK])))
            .order_by(table.c.message_id, table.c.seq)
        )
        out += session.execute(stmt).all()
    return out


def _children(
    session: Reader, table: Table, parent: str, ids: Sequence[int]
) -> dict[int, list[Any]]:
    """The rows of ``table`` whose column ``parent`` is one of ``ids``, by parent, each list in
    order of ``seq``; ``ids`` in chunks."""
    out: dict[int, list[Any]] = {}
    col = table.c[parent]
    for i in range(0, len(ids), _CHUNK):
        stmt = (
            select(table)
            .where(col.in_(list(ids[i : i + _CHUNK])))
            .order_by(col, table.c.seq, table.c.id)
        )
        for r in session.execute(stmt):
            out.setdefault(r._mapping[parent], []).append(r)
    return out


# --------------------------------------------------------------------------- missions


def mission_keys(
    session: Reader,
    *,
    mission_number: str | None = None,
    message_id: int | None = None,
    include_superseded: bool = False,
    mission_type: str | None = None,
    bbox: BBox | None = None,
) -> list[tuple[int, int, str]]:
    """``(mission_id, message_id, status)`` of the missions these filters admit, in order of
    message then mission, without converting any: by default only those of messages in force.

    ``mission_type``: only missions whose primary or secondary mission type is exactly this.
    ``bbox`` ``(min_lon, min_lat, max_lon, max_lat)``: only missions with at least one point
    (departure or recovery position, AMSNLOC point, target DMPI, route point) inside it, edges
    included."""
    M, G = mission_table.c, message_table.c
    conds: list[Any] = []
    if not include_superseded:
        conds.append(G.status.in_(CURRENT_STATUSES))
    if mission_number is not None:
        conds.append(M.mission_number == mission_number)
    if message_id is not None:
        conds.append(M.message_id == message_id)
    if mission_type is not None:
        conds.append(
            or_(M.primary_mission_type == mission_type, M.secondary_mission_type == mission_type)
        )
    if bbox is not None:
        pre = extent_prefilter(session, bbox)
        if pre is None:  # no mission has a point
            return []
        conds.append(pre)
    stmt = (
        select(M.id, M.message_id, G.status)
        .join(message_table, G.id == M.message_id)
        .where(*conds)
        .order_by(M.message_id, M.seq)
    )
    keys = [(int(a), int(m), str(st)) for a, m, st in session.execute(stmt).all()]
    if bbox is not None and keys:
        hits = missions_with_point_in(session, [k[0] for k in keys], bbox)
        keys = [k for k in keys if k[0] in hits]
    return keys


def extent_prefilter(session: Reader, bbox: BBox) -> Any:
    """A condition on the mission table that every mission with a point in ``bbox`` meets (its
    extent meets the box), as index ranges: ``points_min_lon`` lies between the box's west
    edge less the widest longitude extent of any mission, and its east edge. None when no
    mission has a point."""
    lo_lon, lo_lat, hi_lon, hi_lat = bbox
    M = mission_table.c
    widest = session.execute(select(func.max(M.points_max_lon - M.points_min_lon))).scalar()
    if widest is None:
        return None
    return and_(
        M.points_min_lon >= lo_lon - float(widest) - _SLACK,
        M.points_min_lon <= hi_lon,
        M.points_max_lon >= lo_lon,
        M.points_min_lat <= hi_lat,
        M.points_max_lat >= lo_lat,
    )


def missions_with_point_in(session: Reader, ids: Sequence[int], bbox: BBox) -> set[int]:
    """The missions among ``ids`` with at least one point (departure or recovery position,
    AMSNLOC point, target DMPI, route point) inside ``bbox``, edges included."""
    lo_lon, lo_lat, hi_lon, hi_lat = bbox

    def inside(lat: Any, lon: Any) -> Any:
        return and_(lon >= lo_lon, lon <= hi_lon, lat >= lo_lat, lat <= hi_lat)

    M, T = mission_table.c, mission_target_table.c
    R, L = mission_route_point_table.c, mission_location_table.c
    hits: set[int] = set()
    for i in range(0, len(ids), _CHUNK):
        chunk = list(ids[i : i + _CHUNK])
        by_columns = select(M.id).where(
            M.id.in_(chunk),
            or_(
                inside(M.departure_lat, M.departure_lon),
                inside(M.recovery_lat, M.recovery_lon),
                exists(select(T.id).where(T.mission_id == M.id, inside(T.dmpi_lat, T.dmpi_lon))),
                exists(select(R.id).where(R.mission_id == M.id, inside(R.lat, R.lon))),
            ),
        )
        hits.update(int(x) for x in session.execute(by_columns).scalars())
        rest = [x for x in chunk if x not in hits]
        if not rest:
            continue
        located = select(L.mission_id, L.points).where(
            L.mission_id.in_(rest), L.points.is_not(None)
        )
        for mission_id, text in session.execute(located).all():
            if mission_id in hits:
                continue
            pts = convert.points_from_geojson(text)
            if any(lo_lon <= p.lon <= hi_lon and lo_lat <= p.lat <= hi_lat for p in pts):
                hits.add(int(mission_id))
    return hits


def mission_records_by_id(
    session: Reader, ids: Sequence[int], *, raw_sets: bool = False
) -> list[MissionRecord]:
    """The missions with these ids (any status), in order of message then mission: the
    mission rows, then each table under them in one query per chunk of ids, converted."""
    rows = _rows_by_id(session, mission_table, ids)
    got = [r.id for r in rows]
    unit_ids = sorted({r.unit_id for r in rows if r.unit_id is not None})
    units: dict[int, Any] = {}
    T = tasking_unit_table
    for i in range(0, len(unit_ids), _CHUNK):
        stmt = select(T).where(T.c.id.in_(unit_ids[i : i + _CHUNK]))
        units.update((u.id, u) for u in session.execute(stmt))
    aircraft = _children(session, mission_aircraft_table, "mission_id", got)
    locations = _children(session, mission_location_table, "mission_id", got)
    targets = _children(session, mission_target_table, "mission_id", got)
    route = _children(session, mission_route_point_table, "mission_id", got)
    sets = _children(session, raw_set_table, "mission_id", got) if raw_sets else {}
    return [
        MissionRecord(
            message_id=m.message_id,
            mission_id=m.id,
            status=m.message_status,
            mission=convert.mission_from_row(
                m,
                unit=units.get(m.unit_id) if m.unit_id is not None else None,
                aircraft=aircraft.get(m.id, ()),
                locations=locations.get(m.id, ()),
                targets=targets.get(m.id, ()),
                route=route.get(m.id, ()),
                raw_sets=sets.get(m.id, ()),
            ),
        )
        for m in rows
    ]


def list_mission_records(
    session: Reader,
    *,
    limit: int | None = None,
    raw_sets: bool = True,
    **filters: Any,
) -> list[MissionRecord]:
    """The missions :func:`mission_keys` admits with ``filters``, in its order, at most
    ``limit``, converted. ``raw_sets=False`` leaves the verbatim sets out (the missions then
    have empty ``raw_sets``), which makes long listings much cheaper."""
    keys = mission_keys(session, **filters)
    if limit:
        keys = keys[:limit]
    return mission_records_by_id(session, [k[0] for k in keys], raw_sets=raw_sets)


def list_missions(session: Reader, **filters: Any) -> list[Mission]:
    """Missions as model objects (filters as :func:`list_mission_records`)."""
    return [r.mission for r in list_mission_records(session, **filters)]


def get_mission_record(
    session: Reader, mission_number: str, *, message_id: int | None = None
) -> MissionRecord | None:
    """The current version of a mission: from the newest message in force that holds it (or
    from message ``message_id``, when it is in force), its first mission of that number."""
    keys = mission_keys(session, mission_number=mission_number, message_id=message_id)
    if not keys:
        return None
    newest = keys[-1][1]
    first = next(k for k in keys if k[1] == newest)
    [rec] = mission_records_by_id(session, [first[0]], raw_sets=True)
    return rec


def get_mission(session: Reader, mission_number: str) -> Mission | None:
    """The current (non-superseded, non-cancelled) version of a mission, or None."""
    rec = get_mission_record(session, mission_number)
    return rec.mission if rec is not None else None


# --------------------------------------------------------------------------- airspaces


def list_airspace_keys(
    session: Reader,
    *,
    active_at: datetime | None = None,
    message_id: int | None = None,
    name: str | None = None,
    include_superseded: bool = False,
    bbox: BBox | None = None,
) -> list[tuple[int, int, str]]:
    """``(airspace_id, message_id, status)`` of the airspaces these filters admit, in order of
    message then airspace: one query, no conversion. By default only those of messages in
    force.

    ``active_at``: only airspaces with an activation period holding that instant (start <= t
    <= end, an open end counting as until further notice); an airspace without periods of its
    own is active during its ACO's PERIOD (or always when neither gives a time).

    With ``bbox`` (``min_lon, min_lat, max_lon, max_lat``) only the candidates of a vertex
    test: the airspaces whose stored bounding box meets the box (edges included), and those
    with no stored box (NULL: no geometry or no coordinates), which go on to the caller's
    exact test unfiltered. The stored box is the min/max of the very coordinates of the
    GeoJSON the listing shows (``convert.airspace_row``), compared without arithmetic: a
    vertex inside the box implies the overlap, so no airspace the exact test keeps is
    dropped."""
    A, G = airspace_table.c, message_table.c
    conds: list[Any] = []
    if not include_superseded:
        conds.append(G.status.in_(CURRENT_STATUSES))
    if message_id is not None:
        conds.append(A.message_id == message_id)
    if name is not None:
        conds.append(A.name == name)
    if active_at is not None:
        from gateway.model import utc

        t = utc(active_at)
        P = airspace_period_table.c
        own = P.airspace_id == A.id
        in_period = exists(select(P.id).where(own, P.start <= t, or_(P.end.is_(None), P.end >= t)))
        no_period = ~exists(select(P.id).where(own))
        msg_covers = and_(
            or_(G.period_start.is_(None), G.period_start <= t),
            or_(G.period_end.is_(None), G.period_end >= t),
        )
        conds.append(or_(in_period, and_(no_period, msg_covers)))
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
        select(A.id, A.message_id, G.status)
        .join(message_table, G.id == A.message_id)
        .where(*conds)
        .order_by(A.message_id, A.seq)
    )
    return [(int(a), int(m), str(st)) for a, m, st in session.execute(stmt).all()]


def airspace_records_by_id(
    session: Reader, ids: Sequence[int], *, raw_sets: bool = True
) -> list[AirspaceRecord]:
    """The airspaces with these ids (any status), in order of message then airspace: the
    airspace rows, then each table under them in one query per chunk of ids, converted."""
    rows = _rows_by_id(session, airspace_table, ids)
    got = [r.id for r in rows]
    periods = _children(session, airspace_period_table, "airspace_id", got)
    points = _children(session, airspace_control_point_table, "airspace_id", got)
    sets = _children(session, raw_set_table, "airspace_id", got) if raw_sets else {}
    return [
        AirspaceRecord(
            message_id=a.message_id,
            airspace_id=a.id,
            status=a.message_status,
            airspace=convert.airspace_from_row(
                a,
                periods=periods.get(a.id, ()),
                control_points=points.get(a.id, ()),
                raw_sets=sets.get(a.id, ()),
            ),
        )
        for a in rows
    ]


def list_airspace_records(
    session: Reader,
    *,
    usage: str | None = None,
    raw_sets: bool = True,
    **filters: Any,
) -> list[AirspaceRecord]:
    """The airspaces :func:`list_airspace_keys` admits with ``filters`` (``bbox`` there is
    only the stored-box prefilter), converted; ``usage``: only those that admit it
    (:meth:`Airspace.admits`). ``raw_sets=False`` leaves the verbatim sets out (the
    airspaces then have empty ``raw_sets``): listings that do not show them skip loading
    them."""
    keys = list_airspace_keys(session, **filters)
    out = airspace_records_by_id(session, [k[0] for k in keys], raw_sets=raw_sets)
    if usage is not None:
        out = [r for r in out if r.airspace.admits(usage)]
    return out


def list_airspaces(session: Reader, **filters: Any) -> list[Airspace]:
    """Airspaces (of the messages in force unless ``include_superseded``) as model objects;
    filters as :func:`list_airspace_records`."""
    return [r.airspace for r in list_airspace_records(session, **filters)]


__all__ = [
    "AirspaceRecord",
    "MessageRecord",
    "MissionRecord",
    "airspace_records_by_id",
    "extent_prefilter",
    "get_message",
    "get_mission",
    "get_mission_record",
    "list_airspace_keys",
    "list_airspace_records",
    "list_airspaces",
    "list_messages",
    "list_mission_records",
    "list_missions",
    "list_rejections",
    "mission_keys",
    "mission_records_by_id",
    "missions_with_point_in",
]
