"""Vertical, time and usage rules of the 4-D check, with hand-computed expectations."""

from __future__ import annotations

from datetime import timedelta

import pytest

from gateway.model import (
    AltitudeReference,
    AltitudeType,
    Circle,
    ConflictSeverity,
    GeoPoint,
    LengthUnit,
    Loiter,
    LoiterType,
    MissionPlan,
    Polygon,
    Route,
    Shape,
    TimeWindow,
    VerticalLimit,
    Waypoint,
)
from gateway.planning.deconflict import check_plan, deconflict
from gateway.planning.geometry import VerticalFrame

from ._builders import T0, airspace, fl, ft, leg_plan

BIG = Polygon(points=[GeoPoint(lat=a, lon=b) for a, b in ((-5, -5), (-5, 5), (5, 5), (5, -5))])
FL50_M, FL100_M = 5000 * 0.3048, 10000 * 0.3048


def big(**kw):  # type: ignore[no-untyped-def]
    return airspace(BIG, Shape.POLYGON, **kw)


# ----------------------------------------------------------------------------- vertical


def test_climbing_leg_is_cut_to_the_band() -> None:
    # climbs 0 -> 6096 m (FL200) evenly: in FL050-FL100 from 1/4 to 1/2 of the leg
    plan = leg_plan((0, -1), (0, 1), alt_a=0.0, alt_b=20000 * 0.3048, minutes=60)
    (c,) = check_plan(plan, [big(lower=fl(50), upper=fl(100))])
    assert c.lower_m == pytest.approx(FL50_M, abs=0.01)
    assert c.upper_m == pytest.approx(FL100_M, abs=0.01)
    assert c.time_start == T0 + timedelta(minutes=15)
    assert c.time_end == T0 + timedelta(minutes=30)
    assert c.entry is not None and c.entry.lon == pytest.approx(-0.5, abs=1e-3)
    assert "flight level as pressure altitude ~ MSL (ISA)" in c.notes


@pytest.mark.parametrize(
    ("alt", "hit"),
    [(FL50_M - 1, False), (FL50_M, True), (2000.0, True), (FL100_M, True), (FL100_M + 1, False)],
)
def test_level_leg_band_edges_are_inclusive(alt: float, hit: bool) -> None:
    plan = leg_plan((0, -1), (0, 1), alt_a=alt)
    assert bool(check_plan(plan, [big(lower=fl(50), upper=fl(100))])) is hit


def test_agl_limits_use_the_assumed_terrain() -> None:
    space = big(lower=VerticalLimit.surface(), upper=ft(1000, AltitudeReference.AGL))
    plan = leg_plan((0, -1), (0, 1), alt_a=700.0)  # 700 m MSL
    assert check_plan(plan, [space]) == []  # terrain 0: ceiling 304.8 m
    (c,) = check_plan(plan, [space], frame=VerticalFrame(terrain_m=500.0))
    assert any("AGL" in n for n in c.notes)


def test_agl_waypoints_use_the_assumed_terrain() -> None:
    space = big(lower=ft(2000), upper=ft(3000))  # 609.6 - 914.4 m MSL
    plan = leg_plan((0, -1), (0, 1), alt_a=300.0, altitude_type=AltitudeType.AGL)
    assert check_plan(plan, [space]) == []
    assert len(check_plan(plan, [space], frame=VerticalFrame(terrain_m=400.0))) == 1


def test_wgs84_heights_use_the_geoid_undulation() -> None:
    space = big(
        lower=ft(0),
        upper=VerticalLimit(value=1000, unit=LengthUnit.M, reference=AltitudeReference.MSL),
    )
    plan = leg_plan((0, -1), (0, 1), alt_a=1040.0, altitude_type=AltitudeType.WGS84)
    assert check_plan(plan, [space]) == []
    assert len(check_plan(plan, [space], frame=VerticalFrame(geoid_undulation_m=50.0))) == 1


def test_unlimited_upper_and_vertical_margin() -> None:
    plan = leg_plan((0, -1), (0, 1), alt_a=20_000.0)
    assert len(check_plan(plan, [big(lower=fl(100), upper=VerticalLimit.unlimited())])) == 1
    near = big(lower=fl(50), upper=fl(100))
    plan = leg_plan((0, -1), (0, 1), alt_a=FL100_M + 50)
    assert check_plan(plan, [near]) == []
    assert len(check_plan(plan, [near], frame=VerticalFrame(margin_m=60))) == 1


# ----------------------------------------------------------------------------- time


def test_time_overlap_is_cut_to_the_activation() -> None:
    # inside from 10:00 to 11:00 (the whole leg); active 10:30-12:00
    period = TimeWindow(start=T0 + timedelta(minutes=30), end=T0 + timedelta(hours=2))
    (c,) = check_plan(leg_plan((0, -1), (0, 1)), [big(periods=[period])])
    assert (c.time_start, c.time_end) == (T0 + timedelta(minutes=30), T0 + timedelta(hours=1))
    assert c.entry is not None and c.entry.lon == pytest.approx(0.0, abs=1e-3)  # half way


@pytest.mark.parametrize(
    ("start_min", "end_min", "hit"),
    [(-120, -1, False), (-120, 0, True), (60, 120, True), (61, 120, False), (20, 30, True)],
)
def test_time_edges(start_min: int, end_min: int, hit: bool) -> None:
    period = TimeWindow(
        start=T0 + timedelta(minutes=start_min), end=T0 + timedelta(minutes=end_min)
    )
    assert bool(check_plan(leg_plan((0, -1), (0, 1)), [big(periods=[period])])) is hit


def test_open_ended_activation() -> None:
    period = TimeWindow(start=T0 + timedelta(minutes=45), end=None, stop_qualifier="UFN")
    (c,) = check_plan(leg_plan((0, -1), (0, 1)), [big(periods=[period])])
    assert (c.time_start, c.time_end) == (T0 + timedelta(minutes=45), T0 + timedelta(hours=1))


def test_daily_interval_activation() -> None:
    day1 = T0.replace(hour=8)
    period = TimeWindow(
        start=day1,
        end=day1 + timedelta(hours=1),
        mode="INTERVAL",
        interval="DAILY",
        duration="7DAY",
    )
    space = big(periods=[period])
    on_day3 = leg_plan((0, -1), (0, 1), t_a=day1 + timedelta(days=2, minutes=30), minutes=60)
    (c,) = check_plan(on_day3, [space])
    assert c.time_end == day1 + timedelta(days=2, hours=1)
    off_hours = leg_plan((0, -1), (0, 1), t_a=day1 + timedelta(days=2, hours=3))
    assert check_plan(off_hours, [space]) == []
    after = leg_plan((0, -1), (0, 1), t_a=day1 + timedelta(days=8, minutes=10))
    assert check_plan(after, [space]) == []


def test_untimed_leg_takes_the_plan_window() -> None:
    wps = [
        Waypoint(number=1, position=GeoPoint(lat=0, lon=-1), altitude_m=1000, arrival_time=T0),
        Waypoint(number=2, position=GeoPoint(lat=0, lon=1), altitude_m=1000),  # no time
        Waypoint(
            number=3,
            position=GeoPoint(lat=0, lon=3),
            altitude_m=1000,
            arrival_time=T0 + timedelta(hours=3),
        ),
    ]
    plan = MissionPlan(plan_id="T", routes=[Route(route_id="R", waypoints=wps)])
    period = TimeWindow(start=T0 + timedelta(hours=2), end=T0 + timedelta(hours=5))
    got = check_plan(plan, [big(periods=[period])])
    assert {(c.leg.from_waypoint, c.leg.to_waypoint) for c in got} == {(1, 2), (2, 3)}
    for c in got:
        assert (c.time_start, c.time_end) == (T0 + timedelta(hours=2), T0 + timedelta(hours=3))
        assert "leg has no times: the plan window is used" in c.notes


def test_untimed_plan_counts_every_activation() -> None:
    plan = leg_plan((0, -1), (0, 1), t_a=None)
    period = TimeWindow(start=T0, end=T0 + timedelta(hours=1))
    (c,) = check_plan(plan, [big(periods=[period])])
    assert (c.time_start, c.time_end) == (T0, T0 + timedelta(hours=1))
    assert "plan has no times: every activation counts" in c.notes


# ----------------------------------------------------------------------------- usage


def test_roz_for_uav_is_admitted_not_blocking() -> None:
    plan = leg_plan((0, -1), (0, 1))
    roz = big(acm="ROZ", usages=["UAV"])
    other = big(acm="ROA", name="B")
    rep = deconflict(plan, [roz, other])
    by_name = {c.airspace_name: c for c in rep.conflicts}
    assert by_name["A1"].severity is ConflictSeverity.ADMITTED
    assert by_name["A1"].usage_admits_uav and not by_name["A1"].blocking
    assert by_name["B"].severity is ConflictSeverity.BLOCKING
    assert [c.airspace_name for c in rep.blocking] == ["B"]
    # another vehicle usage word: the same ROZ now blocks
    (c, _) = sorted(check_plan(plan, [roz, other], uav_usage="RPAS"), key=lambda c: c.airspace_name)
    assert c.blocking and not c.usage_admits_uav


# ----------------------------------------------------------------------------- loiters, links


def _loiter_plan(radius: float) -> MissionPlan:
    wp = Waypoint(
        number=1,
        position=GeoPoint(lat=0, lon=0),
        altitude_m=1000,
        arrival_time=T0,
        loiter=Loiter(type=LoiterType.CIRCULAR, radius_m=radius, duration_s=1800),
    )
    return MissionPlan(plan_id="L", routes=[Route(route_id="R", waypoints=[wp])])


@pytest.mark.parametrize(("radius", "hit"), [(5_000.0, True), (4_000.0, False)])
def test_loiter_footprint(radius: float, hit: bool) -> None:
    # circle centre 0.06 deg east = 6,679 m: it reaches 4,679 m from the loiter point
    space = airspace(Circle(centre=GeoPoint(lat=0, lon=0.06), radius_m=2_000), Shape.CIRCLE)
    got = check_plan(_loiter_plan(radius), [space])
    assert bool(got) is hit
    if hit:
        (c,) = got
        assert c.leg.kind == "loiter" and c.leg.from_waypoint == c.leg.to_waypoint == 1
        assert (c.time_start, c.time_end) == (T0, T0 + timedelta(minutes=30))


def test_racetrack_footprint_along_its_bearing() -> None:
    wp = Waypoint(
        number=1,
        position=GeoPoint(lat=0, lon=0),
        altitude_m=1000,
        loiter=Loiter(type=LoiterType.RACETRACK, radius_m=2_000, length_m=20_000, bearing_deg=90),
    )
    plan = MissionPlan(plan_id="L", routes=[Route(route_id="R", waypoints=[wp])])
    east = airspace(Circle(centre=GeoPoint(lat=0, lon=0.1), radius_m=1_000), Shape.CIRCLE)
    north = airspace(
        Circle(centre=GeoPoint(lat=0.03, lon=0), radius_m=1_000), Shape.CIRCLE, name="N"
    )
    assert [c.airspace_name for c in check_plan(plan, [east, north])] == ["A1"]


def test_next_waypoint_link_makes_the_leg() -> None:
    wps = [
        Waypoint(number=1, position=GeoPoint(lat=0, lon=-1), altitude_m=1000, next_waypoint=3),
        Waypoint(number=2, position=GeoPoint(lat=5, lon=5), altitude_m=1000),
        Waypoint(number=3, position=GeoPoint(lat=0, lon=1), altitude_m=1000, next_waypoint=0),
    ]
    plan = MissionPlan(plan_id="T", routes=[Route(route_id="R", waypoints=wps)])
    space = airspace(Circle(centre=GeoPoint(lat=0, lon=0), radius_m=5_000), Shape.CIRCLE)
    rep = deconflict(plan, [space])
    assert rep.legs == 2  # 1->3 and 2->3 (2 follows nothing by link but 3 after it)
    assert [str(c.leg) for c in rep.conflicts] == ["R:1->3"]


def test_zero_length_leg_is_a_point_in_place() -> None:
    # a climb in place from 0 to 3000 m inside a circle with band FL050-FL100
    plan = leg_plan((0, 0), (0, 0), alt_a=0.0, alt_b=3000.0, minutes=10)
    space = airspace(Circle(centre=GeoPoint(lat=0, lon=0), radius_m=500), Shape.CIRCLE)
    space.lower, space.upper = fl(50), fl(100)
    (c,) = check_plan(plan, [space])
    assert c.entry == c.exit == GeoPoint(lat=0.0, lon=0.0)
    assert c.lower_m == pytest.approx(FL50_M) and c.upper_m == pytest.approx(3000.0)
