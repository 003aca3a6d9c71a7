"""Model <-> database conversions, all in one place.

Writing goes model -> plain ``dict`` rows (so that the repository can bulk-insert them with one
``executemany`` per table); reading goes row -> model (Core rows of the
tables of ``*_tables.py``, or ORM rows: attributes named as the columns). Geometry is written as GeoJSON
(lon/lat degrees) for consumers plus exact parameters (``geometry_params``) for the way back.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from gateway.model import (
    Aircraft,
    Airspace,
    AltitudeReference,
    Circle,
    Classification,
    ControlPoint,
    Corridor,
    Geometry,
    GeoPoint,
    IffCodes,
    LengthUnit,
    Level,
    Line,
    MessageHeader,
    MessageReference,
    Mission,
    MissionLocation,
    Orbit,
    Place,
    Point,
    PolyArc,
    Polygon,
    Qualifier,
    RadArc,
    RawSet,
    RoutePointRef,
    Shape,
    Target,
    TimeWindow,
    VerticalLimit,
)

if TYPE_CHECKING:
    import numpy as np

# --------------------------------------------------------------------------- classification


def classification_to_json(c: Classification | None) -> dict[str, Any] | None:
    if c is None:
        return None
    return {
        "level": c.level.name,
        "marking": c.marking,
        "releasable_to": list(c.releasable_to),
        "caveats": list(c.caveats),
        "system": c.system,
        "not_releasable": c.not_releasable,
    }


def classification_from_json(d: dict[str, Any] | None) -> Classification | None:
    if not d:
        return None
    return Classification(
        level=Level[d.get("level", "UNCLASSIFIED")],
        marking=d.get("marking", ""),
        releasable_to=list(d.get("releasable_to") or []),
        caveats=list(d.get("caveats") or []),
        system=d.get("system"),
        not_releasable=bool(d.get("not_releasable")),
    )


# --------------------------------------------------------------------------- header


def header_columns(h: MessageHeader) -> dict[str, Any]:
    """The ``message`` columns that come from a :class:`MessageHeader`."""
    c = h.classification
    return {
        "identifier": h.identifier,
        "originator": h.originator,
        "serial": h.serial,
        "month": h.month,
        "qualifier": h.qualifier.value if h.qualifier is not None else None,
        "qualifier_serial": h.qualifier_serial,
        "exercise": h.exercise,
        "operation": h.operation,
        "classification_marking": c.marking if c is not None else None,
        "classification_level": c.level.name if c is not None else None,
        "classification": classification_to_json(c),
        "acknowledge": bool(h.acknowledge),
        "period_start": h.period_start,
        "period_end": h.period_end,
        "as_of": h.as_of,
    }


def reference_rows(message_id: int, refs: list[MessageReference]) -> list[dict[str, Any]]:
    return [
        {
            "message_id": message_id,
            "seq": i,
            "serial_letter": r.serial_letter,
            "message_type": r.message_type,
            "originator": r.originator,
            "dtg": r.dtg,
            "serial": r.serial,
            "special_notation": r.special_notation,
            "raw": r.raw,
            "referenced_message_id": None,
        }
        for i, r in enumerate(refs)
    ]


def header_from_row(row: Any, references: Sequence[Any] | None = None) -> MessageHeader:
    """The header of a ``message`` row (an ORM ``MessageRow`` or a Core row), with its REF rows
    ``references`` (default: the ORM row's ``references``)."""
    refs = row.references if references is None else references
    qualifier: Qualifier | None = None
    if row.qualifier:
        try:
            qualifier = Qualifier(row.qualifier)
        except ValueError:
            qualifier = None
    return MessageHeader(
        identifier=row.identifier,
        originator=row.originator,
        serial=row.serial,
        month=row.month,
        qualifier=qualifier,
        qualifier_serial=row.qualifier_serial,
        exercise=row.exercise,
        operation=row.operation,
        classification=classification_from_json(row.classification),
        acknowledge=row.acknowledge,
        references=[reference_from_row(r) for r in refs],
        period_start=row.period_start,
        period_end=row.period_end,
        as_of=row.as_of,
    )


def reference_from_row(r: Any) -> MessageReference:
    return MessageReference(
        serial_letter=r.serial_letter,
        message_type=r.message_type,
        originator=r.originator,
        dtg=r.dtg,
        serial=r.serial,
        special_notation=r.special_notation,
        raw=r.raw,
    )


# --------------------------------------------------------------------------- raw sets


def raw_set_rows(
    message_id: int,
    sets: list[RawSet],
    *,
    mission_id: int | None = None,
    airspace_id: int | None = None,
) -> list[dict[str, Any]]:
    return [
        {
            "message_id": message_id,
            "mission_id": mission_id,
            "airspace_id": airspace_id,
            "seq": i,
            "set_id": s.set_id,
            "fields": list(s.fields),
            "text": s.text,
            "line": s.line,
        }
        for i, s in enumerate(sets)
    ]


def raw_set_from_row(r: Any) -> RawSet:
    return RawSet(set_id=r.set_id, fields=list(r.fields or []), text=r.text, line=r.line)


# --------------------------------------------------------------------------- points


def _gp(lat: float | None, lon: float | None) -> GeoPoint | None:
    if lat is None or lon is None:
        return None
    return GeoPoint(lat=lat, lon=lon)


def _ll(p: GeoPoint) -> list[float]:
    """GeoJSON position: [lon, lat]."""
    return [p.lon, p.lat]


def multipoint_geojson(points: list[GeoPoint]) -> str | None:
    if not points:
        return None
    return json.dumps({"type": "MultiPoint", "coordinates": [_ll(p) for p in points]})


def points_from_geojson(text: str | None) -> list[GeoPoint]:
    if not text:
        return []
    g = json.loads(text)
    coords = g.get("coordinates") or []
    if g.get("type") == "Point":
        coords = [coords]
    return [GeoPoint(lat=c[1], lon=c[0]) for c in coords]


# --------------------------------------------------------------------------- missions


def unit_key(m: Mission) -> tuple[Any, ...]:
    tg = m.task_grouping or (None, None)
    return (m.country, m.service, m.unit, m.unit_location, tg[0], tg[1])


def unit_row(message_id: int, seq: int, key: tuple[Any, ...]) -> dict[str, Any]:
    return {
        "message_id": message_id,
        "seq": seq,
        "country": key[0],
        "service": key[1],
        "unit": key[2],
        "unit_location": key[3],
        "task_grouping_category": key[4],
        "task_grouping_value": key[5],
    }


def _place_cols(prefix: str, p: Place) -> dict[str, Any]:
    pos = p.position
    return {
        f"{prefix}_name": p.name,
        f"{prefix}_kind": p.kind,
        f"{prefix}_lat": pos.lat if pos is not None else None,
        f"{prefix}_lon": pos.lon if pos is not None else None,
        f"{prefix}_time": p.time,
    }


def mission_row(message_id: int, unit_id: int | None, seq: int, m: Mission) -> dict[str, Any]:
    row: dict[str, Any] = {
        "message_id": message_id,
        "unit_id": unit_id,
        "seq": seq,
        "mission_number": m.mission_number,
        "amc_mission_number": m.amc_mission_number,
        "package_id": m.package_id,
        "mission_commander": m.mission_commander,
        "primary_mission_type": m.primary_mission_type,
        "secondary_mission_type": m.secondary_mission_type,
        "alert_status": m.alert_status,
        "residual_indicator": m.residual_indicator,
        "comao_id": m.comao_id,
        "mission_role": m.mission_role,
        "remarks": list(m.remarks) if m.remarks else None,
        "classification": classification_to_json(m.classification),
    }
    row.update(_place_cols("departure", m.departure))
    row.update(_place_cols("recovery", m.recovery))
    # the extent of all the points the bbox filter tests (list_mission_records), NULL when
    # there are none: the columns of the SQL prefilter (gateway/store/queries.py)
    pts = [m.departure.position, m.recovery.position]
    for loc in m.locations:
        pts += loc.points
    pts += [t.dmpi for t in m.targets]
    pts += [p.position for p in m.route]
    lats = [p.lat for p in pts if p is not None]
    lons = [p.lon for p in pts if p is not None]
    row["points_min_lat"] = min(lats) if lats else None
    row["points_max_lat"] = max(lats) if lats else None
    row["points_min_lon"] = min(lons) if lons else None
    row["points_max_lon"] = max(lons) if lons else None
    return row


def aircraft_rows(mission_id: int, items: list[Aircraft]) -> list[dict[str, Any]]:
    return [
        {
            "mission_id": mission_id,
            "seq": i,
            "count": a.count,
            "type": a.type,
            "type_descriptor": a.type_descriptor,
            "callsign": a.callsign,
            "primary_config": a.primary_config,
            "secondary_config": a.secondary_config,
            "iff_mode1": a.iff.mode1,
            "iff_mode2": a.iff.mode2,
            "iff_mode3": a.iff.mode3,
            "iff_mode4": a.iff.mode4,
            "iff_mode5": a.iff.mode5,
            "datalink": list(a.datalink) if a.datalink else None,
        }
        for i, a in enumerate(items)
    ]


def location_rows(mission_id: int, items: list[MissionLocation]) -> list[dict[str, Any]]:
    return [
        {
            "mission_id": mission_id,
            "seq": i,
            "kind": loc.kind,
            "name": loc.name,
            "start": loc.start,
            "stop": loc.stop,
            "altitude_ft": loc.altitude_ft,
            "upper_altitude_ft": loc.upper_altitude_ft,
            "priority": loc.priority,
            "radius_m": loc.radius_m,
            "points": multipoint_geojson(loc.points),
        }
        for i, loc in enumerate(items)
    ]


def target_rows(mission_id: int, items: list[Target]) -> list[dict[str, Any]]:
    return [
        {
            "mission_id": mission_id,
            "seq": i,
            "designator": t.designator,
            "name": t.name,
            "target_id": t.id,
            "category": t.category,
            "tot": t.tot,
            "net": t.net,
            "nlt": t.nlt,
            "dmpi_id": t.dmpi_id,
            "dmpi_description": t.dmpi_description,
            "dmpi_lat": t.dmpi.lat if t.dmpi is not None else None,
            "dmpi_lon": t.dmpi.lon if t.dmpi is not None else None,
            "datum": t.datum,
            "elevation_ft": t.elevation_ft,
            "priority": t.priority,
            "objective": t.objective,
        }
        for i, t in enumerate(items)
    ]


def route_rows(mission_id: int, items: list[RoutePointRef]) -> list[dict[str, Any]]:
    return [
        {
            "mission_id": mission_id,
            "seq": i,
            "name": p.name,
            "kind": p.kind,
            "lat": p.position.lat if p.position is not None else None,
            "lon": p.position.lon if p.position is not None else None,
            "time": p.time,
            "altitude_ft": p.altitude_ft,
        }
        for i, p in enumerate(items)
    ]


def mission_from_row(
    row: Any,
    *,
    unit: Any,
    aircraft: Sequence[Any],
    locations: Sequence[Any],
    targets: Sequence[Any],
    route: Sequence[Any],
    raw_sets: Sequence[Any] = (),
) -> Mission:
    """The model of a stored mission from its row (``mission``), its tasked unit's row (or
    None) and the rows under it, each in order (``raw_sets``: none, for listings that do not
    show the verbatim sets)."""
    u = unit
    tg: tuple[str, str] | None = None
    if u is not None and (u.task_grouping_category or u.task_grouping_value):
        tg = (u.task_grouping_category or "", u.task_grouping_value or "")
    return Mission(
        mission_number=row.mission_number,
        amc_mission_number=row.amc_mission_number,
        package_id=row.package_id,
        mission_commander=row.mission_commander,
        primary_mission_type=row.primary_mission_type,
        secondary_mission_type=row.secondary_mission_type,
        alert_status=row.alert_status,
        residual_indicator=row.residual_indicator,
        comao_id=row.comao_id,
        mission_role=row.mission_role,
        country=u.country if u else None,
        service=u.service if u else None,
        unit=u.unit if u else None,
        unit_location=u.unit_location if u else None,
        task_grouping=tg,
        departure=Place(
            name=row.departure_name,
            kind=row.departure_kind,
            position=_gp(row.departure_lat, row.departure_lon),
            time=row.departure_time,
        ),
        recovery=Place(
            name=row.recovery_name,
            kind=row.recovery_kind,
            position=_gp(row.recovery_lat, row.recovery_lon),
            time=row.recovery_time,
        ),
        aircraft=[
            Aircraft(
                count=a._mapping["count"],  # (a Row's .count is tuple.count)
                type=a.type,
                type_descriptor=a.type_descriptor,
                callsign=a.callsign,
                primary_config=a.primary_config,
                secondary_config=a.secondary_config,
                iff=IffCodes(
                    mode1=a.iff_mode1,
                    mode2=a.iff_mode2,
                    mode3=a.iff_mode3,
                    mode4=a.iff_mode4,
                    mode5=a.iff_mode5,
                ),
                datalink=list(a.datalink or []),
            )
            for a in aircraft
        ],
        locations=[
            MissionLocation(
                kind=loc.kind,
                name=loc.name,
                start=loc.start,
                stop=loc.stop,
                altitude_ft=loc.altitude_ft,
                upper_altitude_ft=loc.upper_altitude_ft,
                priority=loc.priority,
                points=points_from_geojson(loc.points),
                radius_m=loc.radius_m,
            )
            for loc in locations
        ],
        targets=[
            Target(
                designator=t.designator,
                name=t.name,
                id=t.target_id,
                category=t.category,
                tot=t.tot,
                net=t.net,
                nlt=t.nlt,
                dmpi_id=t.dmpi_id,
                dmpi_description=t.dmpi_description,
                dmpi=_gp(t.dmpi_lat, t.dmpi_lon),
                datum=t.datum,
                elevation_ft=t.elevation_ft,
                priority=t.priority,
                objective=t.objective,
            )
            for t in targets
        ],
        route=[
            RoutePointRef(
                name=p.name,
                kind=p.kind,
                position=_gp(p.lat, p.lon),
                time=p.time,
                altitude_ft=p.altitude_ft,
            )
            for p in route
        ],
        remarks=list(row.remarks or []),
        raw_sets=[raw_set_from_row(r) for r in raw_sets],
        classification=classification_from_json(row.classification),
    )


# --------------------------------------------------------------------------- geometry


def _pt(p: GeoPoint) -> dict[str, float]:
    return {"lat": p.lat, "lon": p.lon}


def _from_pt(d: dict[str, float]) -> GeoPoint:
    return GeoPoint(lat=float(d["lat"]), lon=float(d["lon"]))


def geometry_params(g: Geometry | None) -> dict[str, Any] | None:
    """Exact, JSON-able parameters of a model geometry (the way back is
    :func:`geometry_from_params`)."""
    if g is None:
        return None
    if isinstance(g, Polygon):
        return {"type": "polygon", "points": [_pt(p) for p in g.points]}
    if isinstance(g, Circle):
        return {"type": "circle", "centre": _pt(g.centre), "radius_m": g.radius_m}
    if isinstance(g, Corridor):
        return {"type": "corridor", "points": [_pt(p) for p in g.points], "width_m": g.width_m}
    if isinstance(g, Line):
        return {"type": "line", "points": [_pt(p) for p in g.points], "width_m": g.width_m}
    if isinstance(g, Point):
        return {"type": "point", "point": _pt(g.point)}
    if isinstance(g, Orbit):
        return {
            "type": "orbit",
            "start": _pt(g.start),
            "end": _pt(g.end),
            "width_m": g.width_m,
            "alignment": g.alignment,
        }
    if isinstance(g, RadArc):
        return {
            "type": "radarc",
            "origin": _pt(g.origin),
            "start_bearing_deg": g.start_bearing_deg,
            "end_bearing_deg": g.end_bearing_deg,
            "inner_radius_m": g.inner_radius_m,
            "outer_radius_m": g.outer_radius_m,
        }
    if isinstance(g, PolyArc):
        return {
            "type": "polyarc",
            "origin": _pt(g.origin),
            "start_bearing_deg": g.start_bearing_deg,
            "end_bearing_deg": g.end_bearing_deg,
            "radius_m": g.radius_m,
            "points": [_pt(p) for p in g.points],
        }
    raise TypeError(f"unknown geometry {type(g).__name__}")


def geometry_from_params(d: dict[str, Any] | None) -> Geometry | None:
    if not d:
        return None
    kind = d["type"]
    if kind == "polygon":
        return Polygon(points=[_from_pt(p) for p in d["points"]])
    if kind == "circle":
        return Circle(centre=_from_pt(d["centre"]), radius_m=float(d["radius_m"]))
    if kind == "corridor":
        return Corridor(points=[_from_pt(p) for p in d["points"]], width_m=float(d["width_m"]))
    if kind == "line":
        return Line(points=[_from_pt(p) for p in d["points"]], width_m=d.get("width_m"))
    if kind == "point":
        return Point(point=_from_pt(d["point"]))
    if kind == "orbit":
        return Orbit(
            start=_from_pt(d["start"]),
            end=_from_pt(d["end"]),
            width_m=float(d["width_m"]),
            alignment=d.get("alignment", "C"),
        )
    if kind == "radarc":
        return RadArc(
            origin=_from_pt(d["origin"]),
            start_bearing_deg=float(d["start_bearing_deg"]),
            end_bearing_deg=float(d["end_bearing_deg"]),
            inner_radius_m=float(d["inner_radius_m"]),
            outer_radius_m=float(d["outer_radius_m"]),
        )
    if kind == "polyarc":
        return PolyArc(
            origin=_from_pt(d["origin"]),
            start_bearing_deg=float(d["start_bearing_deg"]),
            end_bearing_deg=float(d["end_bearing_deg"]),
            radius_m=float(d["radius_m"]),
            points=[_from_pt(p) for p in d.get("points", [])],
        )
    raise ValueError(f"unknown geometry type {kind!r}")


def _forward(origin: GeoPoint, bearings: np.ndarray, dist_m: float) -> list[list[float]]:
    """Geodesic points at ``dist_m`` from ``origin`` on each bearing, as [lon, lat] (rounded to
    1e-7 degrees, about 1 cm)."""
    from gateway.model.outline import arc_points

    if dist_m <= 0:
        return [_ll(origin) for _ in bearings]
    lons, lats = arc_points(origin, dist_m, bearings)
    return [
        [round(lo, 7), round(la, 7)] for lo, la in zip(lons.tolist(), lats.tolist(), strict=True)
    ]


def _ring(coords: list[list[float]]) -> list[list[float]]:
    if coords and coords[0] != coords[-1]:
        coords = [*coords, coords[0]]
    return coords


def geometry_geojson(g: Geometry | None) -> dict[str, Any] | None:
    """GeoJSON (lon/lat degrees) for a model geometry. Areas given by centre and radius or by
    bearings (circle, RADARC, POLYARC) are drawn as geodesic polygon outlines; corridors,
    lines and orbits as their centre line (the width is in ``geometry_params``)."""
    if g is None:
        return None
    if isinstance(g, Polygon):
        return {"type": "Polygon", "coordinates": [_ring([_ll(p) for p in g.points])]}
    from gateway.model.outline import arc_bearings

    if isinstance(g, Circle):
        bearings = arc_bearings(0.0, 0.0)
        return {"type": "Polygon", "coordinates": [_ring(_forward(g.centre, bearings, g.radius_m))]}
    if isinstance(g, Corridor | Line):
        return {"type": "LineString", "coordinates": [_ll(p) for p in g.points]}
    if isinstance(g, Point):
        return {"type": "Point", "coordinates": _ll(g.point)}
    if isinstance(g, Orbit):
        return {"type": "LineString", "coordinates": [_ll(g.start), _ll(g.end)]}
    if isinstance(g, RadArc):
        bearings = arc_bearings(g.start_bearing_deg, g.end_bearing_deg)
        outer = _forward(g.origin, bearings, g.outer_radius_m)
        inner = _forward(g.origin, bearings[::-1], g.inner_radius_m)
        if g.inner_radius_m <= 0:
            inner = [_ll(g.origin)]
        return {"type": "Polygon", "coordinates": [_ring(outer + inner)]}
    if isinstance(g, PolyArc):
        bearings = arc_bearings(g.start_bearing_deg, g.end_bearing_deg)
        arc = _forward(g.origin, bearings, g.radius_m)
        return {"type": "Polygon", "coordinates": [_ring(arc + [_ll(p) for p in g.points])]}
    raise TypeError(f"unknown geometry {type(g).__name__}")


def _bbox(geo: dict[str, Any] | None) -> tuple[float | None, ...]:
    if geo is None:
        return (None, None, None, None)
    coords: list[list[float]] = []

    def walk(c: Any) -> None:
        if c and isinstance(c[0], int | float):
            coords.append(c)
        else:
            for x in c:
                walk(x)

    walk(geo["coordinates"])
    if not coords:
        return (None, None, None, None)
    lons = [c[0] for c in coords]
    lats = [c[1] for c in coords]
    return (min(lats), min(lons), max(lats), max(lons))


def airspace_bbox(g: Geometry | None, geo: dict[str, Any] | None) -> tuple[float | None, ...]:
    """The stored bounding box ``(south, west, north, east)`` of an airspace: the extent of its
    outline (:func:`gateway.model.outline.outline`, the area the deconfliction tests: a
    corridor with its width, a circle circumscribed) together with the coordinates of its
    GeoJSON ``geo`` (so that every vertex the listing's bbox test looks at lies in it)."""
    south, west, north, east = _bbox(geo)
    if g is None or (south is None and isinstance(g, Point)):
        return (south, west, north, east)
    from gateway.model.outline import outline

    b = outline(g).bounds()
    if b is None:
        return (south, west, north, east)
    if south is None or west is None or north is None or east is None:
        return (b[1], b[0], b[3], b[2])
    return (min(south, b[1]), min(west, b[0]), max(north, b[3]), max(east, b[2]))


# --------------------------------------------------------------------------- airspaces


def _limit_cols(prefix: str, v: VerticalLimit | None) -> dict[str, Any]:
    if v is None:
        return {
            f"{prefix}_value": None,
            f"{prefix}_unit": None,
            f"{prefix}_reference": None,
            f"{prefix}_m": None,
        }
    return {
        f"{prefix}_value": v.value,
        f"{prefix}_unit": v.unit.value,
        f"{prefix}_reference": v.reference.value,
        f"{prefix}_m": v.metres,
    }


def _limit(value: float | None, unit: str | None, ref: str | None) -> VerticalLimit | None:
    if unit is None or ref is None:
        return None
    return VerticalLimit(value=value, unit=LengthUnit(unit), reference=AltitudeReference(ref))


def airspace_row(message_id: int, seq: int, a: Airspace) -> dict[str, Any]:
    geo = geometry_geojson(a.geometry)
    south, west, north, east = airspace_bbox(a.geometry, geo)
    circle = a.geometry if isinstance(a.geometry, Circle) else None
    row: dict[str, Any] = {
        "message_id": message_id,
        "seq": seq,
        "name": a.name,
        "identifier_kind": a.identifier_kind,
        "acm_type": a.acm_type,
        "usages": list(a.usages),
        "shape": a.shape.value,
        "geometry": json.dumps(geo) if geo is not None else None,
        "geometry_params": geometry_params(a.geometry),
        "centre_lat": circle.centre.lat if circle else None,
        "centre_lon": circle.centre.lon if circle else None,
        "radius_m": circle.radius_m if circle else None,
        "min_lat": south,
        "min_lon": west,
        "max_lat": north,
        "max_lon": east,
        "efflevel": a.efflevel,
        "remarks": list(a.remarks) if a.remarks else None,
        "acm_status": a.status,
        "datum": a.datum,
    }
    row.update(_limit_cols("lower", a.lower))
    row.update(_limit_cols("upper", a.upper))
    return row


def period_rows(airspace_id: int, periods: list[TimeWindow]) -> list[dict[str, Any]]:
    return [
        {
            "airspace_id": airspace_id,
            "seq": i,
            "start": p.start,
            "end": p.end,
            "mode": p.mode,
            "interval": p.interval,
            "duration": p.duration,
            "stop_qualifier": p.stop_qualifier,
            "extra": dict(p.extra) if p.extra else None,
        }
        for i, p in enumerate(periods)
    ]


def control_point_rows(airspace_id: int, points: list[ControlPoint]) -> list[dict[str, Any]]:
    return [
        {
            "airspace_id": airspace_id,
            "seq": i,
            "type": c.type,
            "name": c.name,
            "lat": c.position.lat if c.position is not None else None,
            "lon": c.position.lon if c.position is not None else None,
            "altitude": c.altitude,
        }
        for i, c in enumerate(points)
    ]


def airspace_from_row(
    row: Any,
    *,
    periods: Sequence[Any],
    control_points: Sequence[Any],
    raw_sets: Sequence[Any] = (),
) -> Airspace:
    """The model of a stored airspace from its row (``airspace``) and the rows under it, each
    in order (``raw_sets``: none, for listings that do not show the verbatim sets)."""
    try:
        shape = Shape(row.shape)
    except ValueError:
        shape = Shape.UNKNOWN
    return Airspace(
        name=row.name,
        acm_type=row.acm_type,
        identifier_kind=row.identifier_kind,
        usages=list(row.usages or []),
        shape=shape,
        geometry=geometry_from_params(row.geometry_params),
        lower=_limit(row.lower_value, row.lower_unit, row.lower_reference),
        upper=_limit(row.upper_value, row.upper_unit, row.upper_reference),
        efflevel=row.efflevel,
        periods=[
            TimeWindow(
                start=p.start,
                end=p.end,
                mode=p.mode,
                interval=p.interval,
                duration=p.duration,
                stop_qualifier=p.stop_qualifier,
                extra=dict(p.extra or {}),
            )
            for p in periods
        ],
        control_points=[
            ControlPoint(type=c.type, name=c.name, position=_gp(c.lat, c.lon), altitude=c.altitude)
            for c in control_points
        ],
        remarks=list(row.remarks or []),
        status=row.acm_status,
        datum=row.datum,
        raw_sets=[raw_set_from_row(r) for r in raw_sets],
    )
