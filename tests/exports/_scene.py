"""One small scene shared by the export tests: a plan with launch/flight routes, a loiter and a
target, airspaces of several shapes, and the conflicts the check finds."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from gateway.model import (
    Airspace,
    AltitudeReference,
    Circle,
    Classification,
    Conflict,
    Corridor,
    GeoPoint,
    LengthUnit,
    Level,
    Loiter,
    LoiterType,
    MissionPlan,
    PayloadAction,
    Polygon,
    RadArc,
    Route,
    RouteType,
    SensorPointingMode,
    Shape,
    TaskingTrace,
    VerticalLimit,
    Waypoint,
)
from gateway.planning.deconflict import check_plan

T0 = datetime(2026, 7, 1, 10, 0, tzinfo=UTC)


def fl(n: float) -> VerticalLimit:
    return VerticalLimit(value=n, unit=LengthUnit.FL, reference=AltitudeReference.FL)


def scene() -> tuple[MissionPlan, list[Airspace], list[Conflict]]:
    def wp(n: int, lat: float, lon: float, minutes: float, **kw) -> Waypoint:  # type: ignore[no-untyped-def]
        return Waypoint(
            number=n,
            position=GeoPoint(lat=lat, lon=lon),
            altitude_m=kw.pop("alt", 3000.0),
            arrival_time=T0 + timedelta(minutes=minutes),
            **kw,
        )

    launch = Route(
        route_id="L1",
        type=RouteType.LAUNCH,
        waypoints=[wp(1, 0.0, -0.5, 0, alt=100.0), wp(2, 0.0, -0.4, 5, next_waypoint=3)],
    )
    stare = PayloadAction(
        pointing_mode=SensorPointingMode.TARGET_SLAVED, starepoint=GeoPoint(lat=0.3, lon=0.4)
    )
    flight = Route(
        route_id="F1",
        type=RouteType.FLIGHT,
        waypoints=[
            wp(
                3,
                0.0,
                0.0,
                20,
                loiter=Loiter(type=LoiterType.CIRCULAR, radius_m=3000, duration_s=600),
            ),
            wp(4, 0.3, 0.4, 60, payload_actions=[stare]),
        ],
    )
    plan = MissionPlan(
        plan_id="EXP-1",
        name="export test",
        routes=[launch, flight],
        classification=Classification(level=Level.SECRET, marking="NATO SECRET"),
        tasking=TaskingTrace(mission_number="UA9"),
    )
    spaces = [
        Airspace(
            name="RED CIRCLE",
            acm_type="ROA",
            shape=Shape.CIRCLE,
            geometry=Circle(centre=GeoPoint(lat=0.0, lon=-0.2), radius_m=5000),
            lower=VerticalLimit.surface(),
            upper=fl(150),
        ),
        Airspace(
            name="GREEN ROZ",
            acm_type="ROZ",
            usages=["UAV"],
            shape=Shape.POLYGON,
            geometry=Polygon(
                points=[
                    GeoPoint(lat=a, lon=b)
                    for a, b in ((0.1, 0.1), (0.1, 0.3), (0.25, 0.3), (0.25, 0.1))
                ]
            ),
            lower=fl(50),
            upper=fl(200),
        ),
        Airspace(
            name="HIGH CORR",
            acm_type="CORRTE",
            shape=Shape.CORRIDOR,
            geometry=Corridor(
                points=[GeoPoint(lat=-0.5, lon=0.2), GeoPoint(lat=0.5, lon=0.2)], width_m=4000
            ),
            lower=fl(300),
            upper=VerticalLimit.unlimited(),
        ),
        Airspace(
            name="ARC",
            acm_type="ROA",
            shape=Shape.RADARC,
            geometry=RadArc(
                origin=GeoPoint(lat=-0.3, lon=0.0),
                start_bearing_deg=90,
                end_bearing_deg=180,
                inner_radius_m=2000,
                outer_radius_m=8000,
            ),
            lower=fl(0),
            upper=fl(100),
        ),
    ]
    return plan, spaces, check_plan(plan, spaces)
