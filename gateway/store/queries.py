"""Read queries of the service listings that stay cheap as the database grows: keys first
(one indexed query, no ORM objects), then only the rows a caller has not converted yet.

:func:`mission_keys` lists what :func:`gateway.store.repository.list_mission_records` lists
with the same filters, as ``(mission_id, message_id, status)``, in the same order; its bbox
filter runs a prefilter in SQL on each mission's stored point extent (``mission.points_*``,
indexed) and the exact point test on the candidates only. :func:`mission_records_by_id`
converts the missions of given ids.

:func:`airspace_keys` lists what :func:`gateway.store.repository.list_airspace_keys` lists,
optionally prefiltered by a bbox in SQL: the airspaces whose stored bounding box
(``airspace.min_lat`` ... ``max_lon``, the extent of its GeoJSON) meets the box, plus those
without one (NULL extent). The caller keeps its exact test on these candidates.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import and_, exists, func, or_, select
from sqlalchemy.orm import Session

from .airspaces import AirspaceRow
from .messages import MessageRow
from .repository import CURRENT_STATUSES, MissionRecord, _airspace_conds, _mission_load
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
        pre = _extent_prefilter(session, bbox)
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


def _extent_prefilter(session: Session, bbox: tuple[float, float, float, float]) -> Any:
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
            if mission_id in hits or not text:
                continue
            g = json.loads(text)  # as convert.points_from_geojson
            coords = g.get("coordinates") or []
            if g.get("type") == "Point":
                coords = [coords]
            if any(lo_lon <= c[0] <= hi_lon and lo_lat <= c[1] <= hi_lat for c in coords):
                hits.add(int(mission_id))
    return hits


def mission_records_by_id(
    session: Session, ids: Sequence[int], *, raw_sets: bool = False
) -> list[MissionRecord]:
    """The missions with these ids (any status), in order of message then mission."""
    from . import convert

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


def airspace_keys(
    session: Session,
    *,
    active_at: datetime | None = None,
    message_id: int | None = None,
    name: str | None = None,
    include_superseded: bool = False,
    bbox: tuple[float, float, float, float] | None = None,
) -> list[tuple[int, int, str]]:
    """``(airspace_id, message_id, status)`` as ``list_airspace_keys`` with these filters, in
    its order; with ``bbox`` (``min_lon, min_lat, max_lon, max_lat``) only the candidates of
    a vertex test: the airspaces whose stored bounding box meets the box (edges included),
    and those with no stored box (NULL: no geometry or no coordinates), which go on to the
    caller's exact test unfiltered, as without this prefilter.

    The stored box is the min/max of the very coordinates of the GeoJSON the listing shows
    (``convert.airspace_row``; both from ``geometry_geojson`` of the same geometry), compared
    without arithmetic: a vertex inside the box implies the overlap, so no airspace the
    exact test keeps is dropped."""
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
