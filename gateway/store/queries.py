"""Read queries of the service listings that stay cheap as the database grows: keys first
(one indexed query, no ORM objects), then only the rows a caller has not converted yet.

:func:`mission_keys` lists what :func:`gateway.store.repository.list_mission_records` lists
with the same filters, as ``(mission_id, message_id, status)``, in the same order; its bbox
filter runs a prefilter in SQL on each mission's stored point extent (``mission.points_*``,
indexed) and the exact point test on the candidates only. :func:`mission_records_by_id`
converts the missions of given ids.

:func:`extent_prefilter` and :func:`missions_with_point_in` are the mission bbox filter
(also of ``list_mission_records``). The airspace keys, with their bbox prefilter, are
:func:`gateway.store.repository.list_airspace_keys`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import and_, exists, func, or_, select
from sqlalchemy.orm import Session

from . import convert
from .messages import MessageRow
from .repository import CURRENT_STATUSES, MissionRecord, _mission_load
from .tasking import MissionLocationRow, MissionRow, RoutePointRow, TargetRow

# Slack on the lower bound of the least-longitude range, in degrees: the widest extent is
# computed in floating point (max_lon - min_lon may round below the true difference by an
# ulp); positions are within +-180 degrees, so 1e-6 deg is orders of magnitude above that.
_SLACK = 1e-6
_CHUNK = 500


def mission_keys(
    session: Session,
    *,
    mission_number: str | None = None,
    message_id: int | None = None,
    include_superseded: bool = False,
    mission_type: str | None = None,
    bbox: tuple[float, float, float, float] | None = None,
) -> list[tuple[int, int, str]]:
    """``(mission_id, message_id, status)`` of the missions ``list_mission_records`` returns
    with these filters, in its order (message, then mission), without converting any."""
    M = MissionRow
    conds: list[Any] = []
    if not include_superseded:
        conds.append(MessageRow.status.in_(CURRENT_STATUSES))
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
        select(M.id, M.message_id, MessageRow.status)
        .join(MessageRow, MessageRow.id == M.message_id)
        .where(*conds)
        .order_by(M.message_id, M.seq)
    )
    keys = [(int(a), int(m), str(st)) for a, m, st in session.execute(stmt).all()]
    if bbox is not None and keys:
        hits = missions_with_point_in(session, [k[0] for k in keys], bbox)
        keys = [k for k in keys if k[0] in hits]
    return keys


def extent_prefilter(session: Session, bbox: tuple[float, float, float, float]) -> Any:
    """A condition on MissionRow that every mission with a point in ``bbox`` meets (its
    extent meets the box), as index ranges: ``points_min_lon`` lies between the box's west
    edge less the widest longitude extent of any mission, and its east edge. None when no
    mission has a point."""
    lo_lon, lo_lat, hi_lon, hi_lat = bbox
    M = MissionRow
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


def missions_with_point_in(
    session: Session, ids: Sequence[int], bbox: tuple[float, float, float, float]
) -> set[int]:
    """The missions among ``ids`` with at least one point (departure or recovery position,
    AMSNLOC point, target DMPI, route point) inside ``bbox``, edges included: the test of
    ``list_mission_records(bbox=)``, here on these missions only."""
    lo_lon, lo_lat, hi_lon, hi_lat = bbox

    def inside(lat: Any, lon: Any) -> Any:
        return and_(lon >= lo_lon, lon <= hi_lon, lat >= lo_lat, lat <= hi_lat)

    M, T, R, L = MissionRow, TargetRow, RoutePointRow, MissionLocationRow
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
    session: Session, ids: Sequence[int], *, raw_sets: bool = False
) -> list[MissionRecord]:
    """The missions with these ids (any status), in order of message then mission."""

    out: list[MissionRecord] = []
    for i in range(0, len(ids), _CHUNK):
        stmt = (
            select(MissionRow, MessageRow.status)
            .join(MessageRow, MessageRow.id == MissionRow.message_id)
            .options(*_mission_load(raw_sets))
            .where(MissionRow.id.in_(list(ids[i : i + _CHUNK])))
            .order_by(MissionRow.message_id, MissionRow.seq)
        )
        out += [
            MissionRecord(
                message_id=m.message_id,
                mission_id=m.id,
                status=status,
                mission=convert.mission_from_row(m, raw_sets=raw_sets),
            )
            for m, status in session.execute(stmt).all()
        ]
    return out
