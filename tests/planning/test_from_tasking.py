"""Draft plans from ATO missions (gateway.planning.from_tasking)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from pyproj import Geod

from gateway.errors import ValidationError
from gateway.model import (
    FT,
    Aircraft,
    Airspace,
    AltitudeType,
    Circle,
    Classification,
    ControlPoint,
    GeoPoint,
    Level,
    LoiterType,
    Mission,
    MissionLocation,
    Place,
    RouteType,
    SensorPointingMode,
    Shape,
    SpeedType,
    Target,
)
from gateway.planning.from_tasking import PlanningDefaults, draft_from_mission, plan_from_mission

G = Geod(ellps="WGS84")
T0 = datetime(2026, 7, 1, 10, 0, tzinfo=UTC)
BASE = GeoPoint(lat=49.4369, lon=7.6003)


def mission(**kw) -> Mission:  # type: ignore[no-untyped-def]
    args = dict(
        mission_number="1234A",
        amc_mission_number="AMC77",
        primary_mission_type="ISR",
        departure=Place(name="ETAR", kind="ICAO"),
        recovery=Place(name="ETAR", kind="ICAO"),
        aircraft=[Aircraft(count=1, type="MQ9", callsign="REAPER 11")],
        classification=Classification(level=Level.SECRET, marking="NATO SECRET"),
    )
    args.update(kw)
    return Mission(**args)  # type: ignore[arg-type]


ORBIT = MissionLocation(
    kind="ORBIT",
    name="OBOE",
    start=T0,
    stop=T0 + timedelta(hours=2),
    altitude_ft=15_000,
    points=[GeoPoint(lat=0.0, lon=10.0), GeoPoint(lat=0.0, lon=10.1)],
)
TARGET = Target(
    name="BRIDGE",
    id="XK001",
    tot=T0 + timedelta(hours=4),
    net=T0 + timedelta(hours=3, minutes=50),
    nlt=T0 + timedelta(hours=4, minutes=10),
    dmpi=GeoPoint(lat=0.3, lon=10.3),
    elevation_ft=800,
)
PLACES = PlanningDefaults(places={"ETAR": BASE})


def test_routes_and_links() -> None:
    d = draft_from_mission(mission(locations=[ORBIT], targets=[TARGET]), defaults=PLACES)
    plan = d.plan
    assert [r.type for r in plan.routes] == [RouteType.LAUNCH, RouteType.FLIGHT, RouteType.APPROACH]
    numbers = [w.number for w in plan.waypoints()]
    assert numbers == list(range(1, 7))
    launch, flight, approach = plan.routes
    assert launch.waypoints[0].position == BASE
    assert launch.waypoints[0].altitude_type is AltitudeType.AGL
    assert launch.waypoints[-1].next_waypoint == flight.waypoints[0].number
    # climb-out at 8 %: 150 m + 0.08 x 5 km = 550 m, not the 4,572 m of the orbit
    assert launch.waypoints[1].altitude_m == pytest.approx(550.0)
    assert flight.waypoints[-1].next_waypoint == approach.waypoints[0].number
    assert approach.waypoints[-1].position == BASE
    assert d.notes == []


def test_orbit_becomes_racetrack_per_dli_semantics() -> None:
    plan = plan_from_mission(mission(locations=[ORBIT]), defaults=PLACES)
    wp = plan.route(RouteType.FLIGHT)[0].waypoints[0]
    assert wp.loiter is not None and wp.loiter.type is LoiterType.RACETRACK
    # centred between the two points, 0.1 deg of longitude on the equator = 11,131.95 m long
    assert wp.position.lon == pytest.approx(10.05, abs=1e-6)
    assert wp.loiter.length_m == pytest.approx(11_131.95, abs=0.1)
    assert wp.loiter.bearing_deg == pytest.approx(90.0, abs=1e-6)
    assert wp.loiter.duration_s == 7200
    assert wp.altitude_m == pytest.approx(15_000 * FT, abs=0.01)
    assert wp.altitude_type is AltitudeType.BARO
    assert wp.arrival_time == T0
    assert wp.speed_type is SpeedType.ARRIVAL_TIME


def test_single_point_and_area_locations() -> None:
    point = MissionLocation(name="CAP", points=[GeoPoint(lat=1, lon=1)], radius_m=3000)
    square = MissionLocation(
        name="AREA",
        points=[GeoPoint(lat=a, lon=b) for a, b in ((0, 0), (0, 0.1), (0.1, 0.1), (0.1, 0))],
    )
    plan = plan_from_mission(mission(locations=[point, square]), defaults=PLACES)
    a, b = plan.route(RouteType.FLIGHT)[0].waypoints
    assert a.loiter is not None and a.loiter.type is LoiterType.CIRCULAR
    assert a.loiter.radius_m == 3000
    assert b.loiter is not None and b.loiter.type is LoiterType.CIRCULAR
    assert b.position.lat == pytest.approx(0.05, abs=1e-4)
    assert b.position.lon == pytest.approx(0.05, abs=1e-4)
    # nearest edge of a 0.1 x 0.1 degree square at the equator: half its height, 5,528.7 m
    assert b.loiter.radius_m == pytest.approx(5_528.7, rel=2e-3)
    dsa = [t for r in plan.tasking.requirements for t in r.tasks if t.target.kind == "DSA"]
    assert [t.task_id for t in dsa] == ["AREA"]


def test_target_waypoint_and_payload_action() -> None:
    plan = plan_from_mission(mission(targets=[TARGET]), defaults=PLACES)
    wp = plan.route(RouteType.FLIGHT)[0].waypoints[0]
    assert wp.position == TARGET.dmpi
    assert wp.arrival_time == TARGET.tot
    (act,) = wp.payload_actions
    assert act.pointing_mode is SensorPointingMode.TARGET_SLAVED
    assert act.starepoint == TARGET.dmpi
    assert act.starepoint_alt_m == pytest.approx(800 * FT)
    assert act.target_ref == "XK001"
    assert wp.loiter is not None and wp.loiter.duration_s == 20 * 60  # NET-NLT window
    assert wp.altitude_m >= 800 * FT + PLACES.target_height_m
    (task,) = plan.tasking.requirements[0].tasks
    assert task.task_id == "XK001" and task.target.positions == [TARGET.dmpi]


def test_times_at_planning_speed_before_and_after_anchors() -> None:
    plan = plan_from_mission(mission(locations=[ORBIT]), defaults=PLACES)
    launch, flight, approach = plan.routes
    climb, orbit = launch.waypoints[1], flight.waypoints[0]
    d = G.inv(climb.position.lon, climb.position.lat, orbit.position.lon, orbit.position.lat)[2]
    assert climb.arrival_time is not None
    got = (orbit.arrival_time - climb.arrival_time).total_seconds()
    assert got == pytest.approx(d / PLACES.speed_mps, abs=1)
    # after the orbit: leaves at the end of its 2 h loiter
    app = approach.waypoints[0]
    d2 = G.inv(orbit.position.lon, orbit.position.lat, app.position.lon, app.position.lat)[2]
    after = (app.arrival_time - orbit.arrival_time).total_seconds()
    assert after == pytest.approx(7200 + d2 / PLACES.speed_mps, abs=1)


def test_infeasible_anchor_is_kept_and_noted() -> None:
    early = Target(name="FAR", id="F1", tot=T0 + timedelta(minutes=1), dmpi=GeoPoint(lat=5, lon=15))
    d = draft_from_mission(mission(locations=[ORBIT], targets=[early]), defaults=PLACES)
    # in time order: the orbit (10:00, then 2 h loiter) and the target ~780 km away at 10:01
    wps = d.plan.route(RouteType.FLIGHT)[0].waypoints
    assert [w.name for w in wps] == ["OBOE", "TGT FAR"]
    assert wps[1].arrival_time == early.tot
    assert any("cannot be made" in n for n in d.notes)


def test_unknown_places_leave_routes_out_with_notes() -> None:
    d = draft_from_mission(mission(locations=[ORBIT]))
    assert [r.type for r in d.plan.routes] == [RouteType.FLIGHT]
    assert any("DEPLOC ETAR" in n for n in d.notes)
    assert any("ARRLOC ETAR" in n for n in d.notes)


def test_places_from_aco_control_points_and_airspace_names() -> None:
    aco = [
        Airspace(
            name="HOLD1",
            acm_type="ROZ",
            shape=Shape.CIRCLE,
            geometry=Circle(centre=GeoPoint(lat=2, lon=2), radius_m=4000),
            control_points=[ControlPoint(type="EP", name="ETAR", position=BASE)],
        )
    ]
    loc = MissionLocation(name="HOLD1", start=T0, altitude_ft=10_000)
    d = draft_from_mission(mission(locations=[loc]), airspaces=aco)
    assert d.plan.routes[0].waypoints[0].position == BASE
    wp = d.plan.route(RouteType.FLIGHT)[0].waypoints[0]
    assert wp.position == GeoPoint(lat=2, lon=2)
    assert wp.loiter is not None and wp.loiter.radius_m == 4000


def test_trace_classification_vehicle() -> None:
    plan = plan_from_mission(mission(targets=[TARGET]), defaults=PLACES)
    assert plan.plan_id == "ATO-1234A"
    assert plan.tasking is not None
    assert plan.tasking.mission_number == "1234A"
    assert plan.tasking.mission_identifier == "AMC77"
    assert plan.tasking.classification is not None
    assert plan.tasking.classification.level is Level.SECRET
    assert plan.classification == plan.tasking.classification
    assert (plan.vehicle_id, plan.vehicle_type) == ("REAPER 11", "MQ9")


def test_untimed_and_start_time() -> None:
    loc = MissionLocation(name="CAP", points=[GeoPoint(lat=1, lon=1)])
    d = draft_from_mission(mission(locations=[loc]), defaults=PLACES)
    assert all(w.arrival_time is None for w in d.plan.waypoints())
    assert any("untimed" in n for n in d.notes)
    start = PlanningDefaults(places={"ETAR": BASE}, start_time=T0)
    plan = plan_from_mission(mission(locations=[loc]), defaults=start)
    assert plan.waypoints()[0].arrival_time == T0
    times = [w.arrival_time for w in plan.waypoints()]
    assert times == sorted(times)


def test_nothing_located_is_a_validation_error() -> None:
    m = mission(departure=Place(), recovery=Place(), locations=[MissionLocation(name="NOWHERE")])
    with pytest.raises(ValidationError) as exc:
        plan_from_mission(m)
    assert exc.value.set_id == "AMSNDAT" and exc.value.got == "1234A"
    with pytest.raises(ValidationError):
        plan_from_mission(mission(), defaults=PlanningDefaults(speed_mps=0))


def test_degenerate_area_gets_a_circle_about_its_middle() -> None:
    line = MissionLocation(
        name="LINE", points=[GeoPoint(lat=0, lon=a) for a in (0.0, 0.05, 0.1)]
    )  # collinear: no area
    plan = plan_from_mission(mission(locations=[line]), defaults=PLACES)
    wp = plan.route(RouteType.FLIGHT)[0].waypoints[0]
    assert wp.position.lon == pytest.approx(0.05, abs=1e-6)
    assert wp.loiter is not None
    assert wp.loiter.radius_m == pytest.approx(11_131.95 / 2, rel=1e-3)
