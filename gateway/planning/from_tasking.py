"""A draft mission plan from an ATO mission (and the ACO's airspaces for place names).

STANAG 4586 expects "the response to the tasking order" to be "a mission plan which may be
passed ... for deconfliction and approval" (seed L16712-L16717); the mission plan is the route,
payload, communication and contingency plans (seed L16906-L16909). :func:`plan_from_mission`
builds the route and payload part a planner starts from:

* **Launch route** (``LAUNCH``): the departure place (DEPLOC) at ``launch_altitude_m`` AGL, then
  a climb-out point ``climb_out_m`` towards the first mission point, as high as
  ``climb_gradient`` allows (at most the transit altitude); the climb goes on along the next leg.
* **Flight route** (``FLIGHT``): the ATO route points (ROUTE) in their order, then the mission
  locations (AMSNLOC) and targets (GTGTLOC) in time order (untimed ones after, as given). When
  every item has a time, everything is sorted by time.

  - AMSNLOC with one point: a circular loiter there (radius from the set, else
    ``loiter_radius_m``); two points: a racetrack centred between them, its length their
    distance and its bearing theirs, twice the set's radius wide (the radius read as the turn
    radius, as gateway.adatp3.outbound reads it), else ``racetrack_width_m`` (DLI #13003 racetrack
    semantics, seed L8750-L8770); three or more (an area): a circular loiter about the area's
    centre, its radius the distance from there to the nearest edge (so the orbit stays inside);
    no point: the airspace or control point of that name in the ACO. Altitude: the set's
    altitude (hundreds of feet MSL, seed-independent ADatP-3 rule, docs/planning.md), the middle
    of the block when an upper altitude is given. Loiter duration: stop - start.
  - GTGTLOC: a waypoint over the DMPI with a target-slaved payload action staring at the DMPI
    (DLI #13004 pointing mode 5, seed L8921) and a circular loiter for the NET-NLT window (else
    ``target_dwell_s``); the TOT is the arrival time (speed type "arrival time", seed L8694).
* **Approach route** (``APPROACH``): a point ``approach_distance_m`` out from the recovery place
  (ARRLOC) on the line to the last mission point at ``approach_altitude_m`` AGL, then the
  recovery place.
* **Positions of places.** DEPLOC/ARRLOC are usually ICAO codes without a position. They are
  looked up in ``defaults.places`` (code or name -> position), then among the airspaces'
  control points and names. A place still unknown leaves its route out, with a note: the
  gateway never invents an airfield position.
* **Times.** Fixed times (TOT or NET, AMSNLOC start, departure and recovery times) anchor the
  plan; the others are assigned at ``speed_mps`` along geodesics, forwards from the last anchor
  and backwards before the first. Without any anchor the plan starts at ``start_time`` if given,
  else stays untimed. An anchor that cannot be made at the planning speed is kept and noted.
* **Tasking trace (ACTM).** The ATO mission number, AMC mission number, classification, and one
  collection requirement whose tasks are the targets (point targets with their DMPI) and the
  mission areas (DSA targets).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import datetime, timedelta

import shapely

from gateway.errors import ValidationError
from gateway.model import (
    FT,
    Airspace,
    AltitudeType,
    Circle,
    CollectionRequirement,
    CollectionTask,
    GeoPoint,
    Loiter,
    LoiterType,
    Mission,
    MissionLocation,
    MissionPlan,
    Orbit,
    PayloadAction,
    Place,
    Point,
    Polygon,
    Route,
    RoutePointRef,
    RouteType,
    SensorPointingMode,
    SpeedType,
    Target,
    TargetData,
    TaskingTrace,
    Waypoint,
)
from gateway.model.time import utc

from .geometry import GEOD, LocalProjection


@dataclass(slots=True, kw_only=True)
class PlanningDefaults:
    """The planner's choices where the ATO is silent (all SI units)."""

    speed_mps: float = 40.0  # planning true airspeed (about 78 kt)
    altitude_m: float = 1_500.0  # transit / mission altitude, MSL, when the ATO gives none
    launch_altitude_m: float = 150.0  # AGL, over the departure place
    climb_out_m: float = 5_000.0
    climb_gradient: float = 0.08  # metres of climb per metre flown, up to the climb-out point
    approach_distance_m: float = 5_000.0
    approach_altitude_m: float = 300.0  # AGL
    loiter_radius_m: float = 1_000.0
    racetrack_width_m: float = 2_000.0
    min_area_radius_m: float = 300.0
    target_height_m: float = 600.0  # lowest height above a target's elevation
    target_dwell_s: float = 300.0
    loiter_at_targets: bool = True
    start_time: datetime | None = None
    created: datetime | None = None
    places: Mapping[str, GeoPoint] = field(default_factory=dict)
    plan_id: str | None = None


@dataclass(slots=True)
class PlanDraft:
    plan: MissionPlan
    notes: list[str]


@dataclass(slots=True)
class _Item:
    name: str
    position: GeoPoint
    altitude_m: float
    altitude_type: AltitudeType
    anchor: datetime | None = None
    loiter: Loiter | None = None
    payload: list[PayloadAction] = field(default_factory=list)
    route: str = "FLIGHT"


def _dist(a: GeoPoint, b: GeoPoint) -> float:
    return float(GEOD.inv(a.lon, a.lat, b.lon, b.lat)[2])


def _azimuth(a: GeoPoint, b: GeoPoint) -> float:
    return float(GEOD.inv(a.lon, a.lat, b.lon, b.lat)[0]) % 360.0


def _fwd(a: GeoPoint, az: float, d: float) -> GeoPoint:
    lon, lat, _ = GEOD.fwd(a.lon, a.lat, az, d)
    return GeoPoint(lat=round(float(lat), 7), lon=round(((float(lon) + 180) % 360) - 180, 7))


def _midpoint(a: GeoPoint, b: GeoPoint) -> GeoPoint:
    return _fwd(a, _azimuth(a, b), _dist(a, b) / 2.0)


class _Places:
    """Resolve a place name to a position: explicit table, then ACO control points / ACMs."""

    def __init__(self, table: Mapping[str, GeoPoint], airspaces: Iterable[Airspace]) -> None:
        self.table = {k.upper(): v for k, v in table.items()}
        self.points: dict[str, GeoPoint] = {}
        self.airspaces: dict[str, Airspace] = {}
        for a in airspaces:
            self.airspaces.setdefault(a.name.upper(), a)
            for cp in a.control_points:
                if cp.position is not None:
                    self.points.setdefault(cp.name.upper(), cp.position)

    def resolve(self, name: str | None) -> GeoPoint | None:
        if not name:
            return None
        key = name.upper().strip()
        if key in self.table:
            return self.table[key]
        if key in self.points:
            return self.points[key]
        a = self.airspaces.get(key)
        if a is not None and a.geometry is not None:
            g = a.geometry
            if isinstance(g, Circle):
                return g.centre
            if isinstance(g, Point):
                return g.point
        return None

    def place(self, p: Place) -> GeoPoint | None:
        return p.position or self.resolve(p.name)


def _area_loiter(points: list[GeoPoint], d: PlanningDefaults) -> tuple[GeoPoint, float]:
    """Centre and radius of a circular loiter inside the area ``points`` bound. A degenerate
    area (repeated or collinear points) gets a circle about its middle, of half its extent."""
    proj = LocalProjection.around(points)
    xy = [proj.point(p) for p in points]
    poly = shapely.Polygon(xy)
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
    if poly.geom_type != "Polygon" or poly.area < 1.0:
        poly = shapely.MultiPoint(xy).convex_hull
    if poly.geom_type == "Polygon" and poly.area >= 1.0:
        c = poly.centroid
        if not poly.contains(c):
            c = poly.representative_point()
        radius = max(d.min_area_radius_m, float(poly.exterior.distance(c)))
    else:  # a point or a line (or a sliver): the circle that bounds it
        c = shapely.minimum_bounding_circle(poly).centroid
        radius = max(d.min_area_radius_m, float(shapely.minimum_bounding_radius(poly)))
    lon, lat = proj.inv([c.x], [c.y])
    return GeoPoint(lat=round(float(lat[0]), 7), lon=round(float(lon[0]), 7)), radius


def _loc_altitude(loc: MissionLocation, d: PlanningDefaults) -> float:
    if loc.altitude_ft is not None and loc.upper_altitude_ft is not None:
        return (loc.altitude_ft + loc.upper_altitude_ft) / 2.0 * FT
    if loc.altitude_ft is not None:
        return loc.altitude_ft * FT
    return d.altitude_m


def _location_item(
    loc: MissionLocation, d: PlanningDefaults, places: _Places, notes: list[str]
) -> _Item | None:
    label = loc.name or loc.kind or "AMSNLOC"
    duration = None
    if loc.start is not None and loc.stop is not None and loc.stop > loc.start:
        duration = (loc.stop - loc.start).total_seconds()
    pts = list(loc.points)
    pos: GeoPoint | None = None
    loiter: Loiter | None = None
    if not pts and loc.name:
        a = places.airspaces.get(loc.name.upper())
        g = a.geometry if a is not None else None
        if isinstance(g, Circle):
            pts, loc_radius = [g.centre], g.radius_m
            loiter = Loiter(type=LoiterType.CIRCULAR, radius_m=loc_radius)
        elif isinstance(g, Orbit):
            pts = [g.start, g.end]
        elif isinstance(g, Polygon):
            pts = list(g.points)
        else:
            p = places.resolve(loc.name)
            if p is not None:
                pts = [p]
    if not pts:
        notes.append(f"AMSNLOC {label}: no position (not in the set, places or ACO): left out")
        return None
    if len(pts) == 1:
        pos = pts[0]
        if loiter is None:
            loiter = Loiter(type=LoiterType.CIRCULAR, radius_m=loc.radius_m or d.loiter_radius_m)
    elif len(pts) == 2:
        pos = _midpoint(pts[0], pts[1])
        width = 2 * loc.radius_m if loc.radius_m else d.racetrack_width_m
        loiter = Loiter(
            type=LoiterType.RACETRACK,
            radius_m=width,
            length_m=round(_dist(pts[0], pts[1]), 1),
            bearing_deg=round(_azimuth(pts[0], pts[1]), 3),
        )
    else:
        pos, radius = _area_loiter(pts, d)
        loiter = Loiter(type=LoiterType.CIRCULAR, radius_m=round(radius, 1))
    loiter.duration_s = duration
    return _Item(
        name=label,
        position=pos,
        altitude_m=_loc_altitude(loc, d),
        altitude_type=AltitudeType.BARO,
        anchor=loc.start,
        loiter=loiter,
    )


def _target_item(
    t: Target, d: PlanningDefaults, mission_alt: float | None, places: _Places, notes: list[str]
) -> _Item | None:
    label = t.name or t.id or t.dmpi_id or "GTGTLOC"
    pos = t.dmpi or places.resolve(t.name) or places.resolve(t.id)
    if pos is None:
        notes.append(f"GTGTLOC {label}: no DMPI position: left out")
        return None
    elev_m = t.elevation_ft * FT if t.elevation_ft is not None else None
    alt = mission_alt if mission_alt is not None else d.altitude_m
    if elev_m is not None:
        alt = max(alt, elev_m + d.target_height_m)
    action = PayloadAction(
        sensor1_mode=1,
        pointing_mode=SensorPointingMode.TARGET_SLAVED,
        starepoint=pos,
        starepoint_alt_m=elev_m,
        starepoint_alt_type=AltitudeType.BARO if elev_m is not None else None,
        target_ref=t.id or t.dmpi_id or t.name,
    )
    loiter = None
    if d.loiter_at_targets:
        dwell = d.target_dwell_s
        if t.net is not None and t.nlt is not None and t.nlt > t.net:
            dwell = (t.nlt - t.net).total_seconds()
        loiter = Loiter(type=LoiterType.CIRCULAR, radius_m=d.loiter_radius_m, duration_s=dwell)
    return _Item(
        name=f"TGT {label}",
        position=pos,
        altitude_m=alt,
        altitude_type=AltitudeType.BARO,
        anchor=t.tot or t.net,
        loiter=loiter,
        payload=[action],
    )


def _route_item(rp: RoutePointRef, d: PlanningDefaults, places: _Places) -> _Item | None:
    pos = rp.position or places.resolve(rp.name)
    if pos is None:
        return None
    return _Item(
        name=rp.name or "RTE",
        position=pos,
        altitude_m=rp.altitude_ft * FT if rp.altitude_ft is not None else d.altitude_m,
        altitude_type=AltitudeType.BARO,
        anchor=rp.time,
    )


def _assign_times(
    items: list[_Item], d: PlanningDefaults, notes: list[str]
) -> list[datetime | None]:
    n = len(items)
    times: list[datetime | None] = [utc(i.anchor) if i.anchor else None for i in items]
    if n == 0:
        return times
    if all(t is None for t in times):
        if d.start_time is None:
            notes.append("no time in the tasking and no start time: the plan is untimed")
            return times
        times[0] = utc(d.start_time)
    anchored = [t is not None for t in times]
    legs = [_dist(items[k].position, items[k + 1].position) for k in range(n - 1)]
    speed = d.speed_mps

    def dwell(k: int) -> float:
        lo = items[k].loiter
        return float(lo.duration_s) if lo is not None and lo.duration_s else 0.0

    first = anchored.index(True)
    for k in range(first - 1, -1, -1):
        nxt = times[k + 1]
        assert nxt is not None
        times[k] = nxt - timedelta(seconds=legs[k] / speed + dwell(k))
    for k in range(first + 1, n):
        prev = times[k - 1]
        assert prev is not None
        eta = prev + timedelta(seconds=dwell(k - 1) + legs[k - 1] / speed)
        fixed = times[k]
        if fixed is None:
            times[k] = eta
        elif fixed < eta - timedelta(seconds=1):
            late = (eta - fixed).total_seconds()
            notes.append(
                f"{items[k].name}: fixed time {fixed:%d%H%MZ} cannot be made at "
                f"{speed:g} m/s ({late:.0f} s late)"
            )
    return times


def plan_from_mission(
    mission: Mission,
    *,
    airspaces: Iterable[Airspace] = (),
    defaults: PlanningDefaults | None = None,
) -> MissionPlan:
    """A draft :class:`MissionPlan` for an ATO ``mission`` (see the module docstring)."""
    return draft_from_mission(mission, airspaces=airspaces, defaults=defaults).plan


def draft_from_mission(
    mission: Mission,
    *,
    airspaces: Iterable[Airspace] = (),
    defaults: PlanningDefaults | None = None,
) -> PlanDraft:
    """:func:`plan_from_mission` with the planner's notes (what was assumed or left out)."""
    d = defaults or PlanningDefaults()
    if d.speed_mps <= 0:
        raise ValidationError(
            "planning speed must be positive", field="speed_mps", expected="> 0", got=d.speed_mps
        )
    notes: list[str] = []
    places = _Places(d.places, airspaces)
    msn = mission.mission_number

    flight: list[_Item] = []
    route_items = [r for r in (_route_item(rp, d, places) for rp in mission.route) if r]
    if len(route_items) < len(mission.route):
        notes.append(f"{len(mission.route) - len(route_items)} ATO route point(s) without position")
    mission_items: list[_Item] = []
    mission_alt: float | None = None
    for loc in mission.locations:
        it = _location_item(loc, d, places, notes)
        if it is not None:
            mission_items.append(it)
            if mission_alt is None and loc.altitude_ft is not None:
                mission_alt = it.altitude_m
    for t in mission.targets:
        it = _target_item(t, d, mission_alt, places, notes)
        if it is not None:
            mission_items.append(it)
    everything = route_items + mission_items
    if everything and all(i.anchor is not None for i in everything):
        flight = sorted(everything, key=lambda i: utc(i.anchor))  # type: ignore[arg-type]
    else:
        timed = sorted((i for i in mission_items if i.anchor), key=lambda i: utc(i.anchor))  # type: ignore[arg-type]
        flight = route_items + timed + [i for i in mission_items if not i.anchor]

    transit_alt = flight[0].altitude_m if flight else (mission_alt or d.altitude_m)
    items: list[_Item] = []
    dep = places.place(mission.departure)
    arr = places.place(mission.recovery)
    if dep is None:
        if mission.departure.name:
            notes.append(
                f"DEPLOC {mission.departure.name}: position unknown: launch route left out"
            )
    else:
        toward = flight[0].position if flight else arr
        az = _azimuth(dep, toward) if toward is not None and toward != dep else 0.0
        items.append(
            _Item(
                name=f"DEP {mission.departure.name or ''}".strip(),
                position=dep,
                altitude_m=d.launch_altitude_m,
                altitude_type=AltitudeType.AGL,
                anchor=mission.departure.time,
                route="LAUNCH",
            )
        )
        items.append(
            _Item(
                name="CLIMB-OUT",
                position=_fwd(dep, az, d.climb_out_m),
                altitude_m=min(transit_alt, d.launch_altitude_m + d.climb_gradient * d.climb_out_m),
                altitude_type=AltitudeType.BARO,
                route="LAUNCH",
            )
        )
    items.extend(flight)
    if arr is None:
        if mission.recovery.name:
            notes.append(
                f"ARRLOC {mission.recovery.name}: position unknown: approach route left out"
            )
    else:
        last = flight[-1].position if flight else dep
        az = _azimuth(arr, last) if last is not None and last != arr else 0.0
        items.append(
            _Item(
                name="APPROACH",
                position=_fwd(arr, az, d.approach_distance_m),
                altitude_m=d.approach_altitude_m,
                altitude_type=AltitudeType.AGL,
                route="APPROACH",
            )
        )
        items.append(
            _Item(
                name=f"ARR {mission.recovery.name or ''}".strip(),
                position=arr,
                altitude_m=0.0,
                altitude_type=AltitudeType.AGL,
                anchor=mission.recovery.time,
                route="APPROACH",
            )
        )
    if not items:
        raise ValidationError(
            f"mission {msn} has no position to plan from (no DEPLOC/ARRLOC, AMSNLOC, GTGTLOC "
            "or ROUTE position)",
            set_id="AMSNDAT",
            field="mission_number",
            rule="a plan needs at least one located point",
            got=msn,
        )

    times = _assign_times(items, d, notes)
    routes: dict[str, Route] = {}
    kinds = {"LAUNCH": RouteType.LAUNCH, "FLIGHT": RouteType.FLIGHT, "APPROACH": RouteType.APPROACH}
    for k, (it, t) in enumerate(zip(items, times, strict=True), start=1):
        route = routes.setdefault(it.route, Route(route_id=it.route, type=kinds[it.route]))
        route.waypoints.append(
            Waypoint(
                number=k,
                name=it.name[:32] or None,
                position=it.position,
                altitude_m=round(it.altitude_m, 2),
                altitude_type=it.altitude_type,
                speed_mps=d.speed_mps,
                speed_type=SpeedType.ARRIVAL_TIME if it.anchor else SpeedType.TRUE_AIRSPEED,
                arrival_time=t.replace(microsecond=0) if t is not None else None,
                loiter=it.loiter,
                payload_actions=list(it.payload),
            )
        )
    ordered = [routes[r] for r in ("LAUNCH", "FLIGHT", "APPROACH") if r in routes]
    for a, b in itertools.pairwise(ordered):  # link the routes: launch -> flight ...
        a.waypoints[-1].next_waypoint = b.waypoints[0].number

    tasks: list[CollectionTask] = []
    for t in mission.targets:
        if t.dmpi is None:
            continue
        tasks.append(
            CollectionTask(
                task_id=t.id or t.dmpi_id or t.name or f"T{len(tasks) + 1}",
                priority=t.priority,
                target=TargetData(
                    kind="POINT",
                    name=t.name,
                    positions=[t.dmpi],
                    elevation_m=t.elevation_ft * FT if t.elevation_ft is not None else None,
                ),
            )
        )
    for loc in mission.locations:
        if len(loc.points) >= 3:
            tasks.append(
                CollectionTask(
                    task_id=loc.name or f"AREA{len(tasks) + 1}",
                    priority=loc.priority,
                    target=TargetData(kind="DSA", name=loc.name, positions=list(loc.points)),
                )
            )
    requirements = (
        [CollectionRequirement(requirement_id=f"{msn}-CR1", name=f"ATO mission {msn}", tasks=tasks)]
        if tasks
        else []
    )
    ac = mission.aircraft[0] if mission.aircraft else None
    plan = MissionPlan(
        plan_id=d.plan_id or f"ATO-{msn}",
        name=" ".join(x for x in (f"ATO mission {msn}", mission.primary_mission_type) if x),
        vehicle_id=ac.callsign if ac else None,
        vehicle_type=ac.type if ac else None,
        routes=ordered,
        tasking=TaskingTrace(
            mission_number=msn,
            mission_identifier=mission.amc_mission_number,
            classification=mission.classification,
            requirements=requirements,
        ),
        classification=mission.classification,
        created=d.created,
    )
    return PlanDraft(plan, notes)


def flight_distance_m(plan: MissionPlan) -> float:
    """The geodesic length of every route of ``plan`` (metres)."""
    total = 0.0
    for r in plan.routes:
        for a, b in zip(r.waypoints, r.waypoints[1:], strict=False):
            total += _dist(a.position, b.position)
    return total if math.isfinite(total) else 0.0
