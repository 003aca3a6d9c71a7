"""Airspace shapes against legs: one case per shape with hand-computed crossings.

Near the equator one degree of longitude is 111,319.49 m (WGS-84), so a crossing at x metres
east of the origin is at longitude x / 111,319.49. Circle and arc outlines are circumscribed
(at most 0.1 % larger than the true curve), hence the 0.0003 degree (~33 m) tolerances.
"""

from __future__ import annotations

import math

import pytest

from gateway.model import (
    Circle,
    ConflictSeverity,
    Corridor,
    GeoPoint,
    Line,
    Orbit,
    Point,
    PolyArc,
    Polygon,
    RadArc,
    Shape,
)
from gateway.planning.deconflict import check_plan, deconflict
from gateway.planning.geometry import LocalProjection, airspace_shape

from ._builders import M_PER_DEG_EQ, airspace, leg_plan

TOL = 3e-4
ORIGIN = GeoPoint(lat=0.0, lon=0.0)


def lon_of(x_m: float) -> float:
    return x_m / M_PER_DEG_EQ


def crossings(plan, space) -> list[tuple[float, float]]:  # type: ignore[no-untyped-def]
    out = []
    for c in check_plan(plan, [space]):
        assert c.entry is not None and c.exit is not None
        out.append((c.entry.lon, c.exit.lon))
    return sorted(out)


def test_circle_entry_and_exit() -> None:
    space = airspace(Circle(centre=ORIGIN, radius_m=10_000), Shape.CIRCLE)
    got = crossings(leg_plan((0, -1), (0, 1)), space)
    assert len(got) == 1
    assert got[0][0] == pytest.approx(-lon_of(10_000), abs=TOL)
    assert got[0][1] == pytest.approx(lon_of(10_000), abs=TOL)


@pytest.mark.parametrize(("offset_km", "hit"), [(9.5, True), (10.5, False)])
def test_circle_miss_distance(offset_km: float, hit: bool) -> None:
    lat = offset_km * 1000 / 110_574.0  # metres per degree of latitude at the equator
    space = airspace(Circle(centre=ORIGIN, radius_m=10_000), Shape.CIRCLE)
    assert bool(check_plan(leg_plan((lat, -1), (lat, 1)), [space])) is hit


def test_polygon_square() -> None:
    sq = [GeoPoint(lat=a, lon=b) for a, b in ((0, 0), (0, 1), (1, 1), (1, 0))]
    space = airspace(Polygon(points=sq), Shape.POLYGON)
    (c,) = check_plan(leg_plan((0.5, -1), (0.5, 2), minutes=180), [space])
    assert c.entry is not None and c.exit is not None
    assert c.entry.lon == pytest.approx(0.0, abs=1e-6)  # edges are meridians: exact
    assert c.exit.lon == pytest.approx(1.0, abs=1e-6)
    # constant ground speed: the leg is inside from about 1/3 to 2/3 of its three hours
    assert c.time_start is not None and c.time_end is not None
    start_min = c.time_start - leg_plan((0, 0), (0, 0)).routes[0].waypoints[0].arrival_time
    assert start_min.total_seconds() / 60 == pytest.approx(60, abs=1)
    assert (c.time_end - c.time_start).total_seconds() / 60 == pytest.approx(60, abs=1)


def test_corridor_half_width_each_side() -> None:
    line = [GeoPoint(lat=-1, lon=0), GeoPoint(lat=1, lon=0)]
    space = airspace(Corridor(points=line, width_m=10_000), Shape.CORRIDOR)
    (got,) = crossings(leg_plan((0, -1), (0, 1)), space)
    assert got[0] == pytest.approx(-lon_of(5_000), abs=TOL)
    assert got[1] == pytest.approx(lon_of(5_000), abs=TOL)


@pytest.mark.parametrize(
    ("align", "west_km", "east_km"), [("C", -5, 5), ("L", -10, 0), ("R", 0, 10)]
)
def test_orbit_alignment(align: str, west_km: float, east_km: float) -> None:
    # a northbound orbit line: left is west, right is east
    orbit = Orbit(
        start=GeoPoint(lat=0, lon=0), end=GeoPoint(lat=1, lon=0), width_m=10_000, alignment=align
    )
    (got,) = crossings(leg_plan((0.5, -1), (0.5, 1)), airspace(orbit, Shape.ORBIT))
    k = 1 / math.cos(math.radians(0.5))  # longitude degrees per equatorial degree at lat 0.5
    assert got[0] == pytest.approx(lon_of(west_km * 1000) * k, abs=TOL)
    assert got[1] == pytest.approx(lon_of(east_km * 1000) * k, abs=TOL)


def _annulus_x(y: float, r: float) -> float:
    return math.sqrt(r * r - y * y)


def test_radarc_quadrant() -> None:
    lat = 0.05
    y = lat * 110_574.0
    arc = RadArc(
        origin=ORIGIN,
        start_bearing_deg=0,
        end_bearing_deg=90,
        inner_radius_m=10_000,
        outer_radius_m=20_000,
    )
    got = crossings(leg_plan((lat, -1), (lat, 1)), airspace(arc, Shape.RADARC))
    assert len(got) == 1  # only the north-east quadrant
    assert got[0][0] == pytest.approx(lon_of(_annulus_x(y, 10_000)), abs=TOL)
    assert got[0][1] == pytest.approx(lon_of(_annulus_x(y, 20_000)), abs=TOL)


def test_radarc_through_north_is_two_pieces() -> None:
    lat = 0.05
    y = lat * 110_574.0
    arc = RadArc(
        origin=ORIGIN,
        start_bearing_deg=270,
        end_bearing_deg=90,
        inner_radius_m=10_000,
        outer_radius_m=20_000,
    )
    got = crossings(leg_plan((lat, -1), (lat, 1)), airspace(arc, Shape.RADARC))
    assert len(got) == 2
    assert got[0][0] == pytest.approx(-lon_of(_annulus_x(y, 20_000)), abs=TOL)
    assert got[0][1] == pytest.approx(-lon_of(_annulus_x(y, 10_000)), abs=TOL)
    assert got[1][0] == pytest.approx(lon_of(_annulus_x(y, 10_000)), abs=TOL)


def test_radarc_full_annulus_has_a_hole() -> None:
    arc = RadArc(
        origin=ORIGIN,
        start_bearing_deg=0,
        end_bearing_deg=0,
        inner_radius_m=10_000,
        outer_radius_m=20_000,
    )
    got = crossings(leg_plan((0, -1), (0, 1)), airspace(arc, Shape.RADARC))
    assert len(got) == 2
    assert got[1][0] == pytest.approx(lon_of(10_000), abs=TOL)
    assert got[1][1] == pytest.approx(lon_of(20_000), abs=TOL)


def test_polyarc_sector_without_points() -> None:
    lat = 0.05
    y = lat * 110_574.0
    pa = PolyArc(origin=ORIGIN, start_bearing_deg=0, end_bearing_deg=90, radius_m=20_000)
    (got,) = crossings(leg_plan((lat, -1), (lat, 1)), airspace(pa, Shape.POLYARC))
    assert got[0] == pytest.approx(0.0, abs=TOL)
    assert got[1] == pytest.approx(lon_of(_annulus_x(y, 20_000)), abs=TOL)


def test_polyarc_closed_by_points_either_order() -> None:
    # arc 0..90 at 20 km, closed through a point 20 km south-east-ish: a valid ring one way only
    pts = [GeoPoint(lat=-0.1, lon=0.18), GeoPoint(lat=-0.1, lon=0.0)]
    proj = LocalProjection(0, 0)
    a = airspace(
        PolyArc(
            origin=ORIGIN, start_bearing_deg=0, end_bearing_deg=90, radius_m=20_000, points=pts
        ),
        Shape.POLYARC,
    )
    b = airspace(
        PolyArc(
            origin=ORIGIN,
            start_bearing_deg=0,
            end_bearing_deg=90,
            radius_m=20_000,
            points=pts[::-1],
        ),
        Shape.POLYARC,
    )
    ga, gb = airspace_shape(a, proj).geometry, airspace_shape(b, proj).geometry
    assert ga is not None and gb is not None and ga.is_valid and gb.is_valid
    assert ga.area == pytest.approx(gb.area, rel=1e-6)
    assert ga.contains(proj_point(proj, -0.05, 0.09))


def proj_point(proj: LocalProjection, lat: float, lon: float):  # type: ignore[no-untyped-def]
    import shapely

    return shapely.Point(*proj.point(GeoPoint(lat=lat, lon=lon)))


def test_line_without_width_is_advisory_crossing() -> None:
    line = Line(points=[GeoPoint(lat=-1, lon=0.2), GeoPoint(lat=1, lon=0.2)])
    (c,) = check_plan(leg_plan((0, -1), (0, 1)), [airspace(line, Shape.LINE)])
    assert c.severity is ConflictSeverity.ADVISORY
    assert c.entry is not None and c.entry.lon == pytest.approx(0.2, abs=1e-6)


def test_point_and_deleted_airspaces_are_skipped_with_reasons() -> None:
    pt = airspace(Point(point=ORIGIN), Shape.POINT, name="P")
    gone = airspace(Circle(centre=ORIGIN, radius_m=5000), Shape.CIRCLE, name="GONE")
    gone.status = "DELETE"
    rep = deconflict(leg_plan((0, -1), (0, 1)), [pt, gone])
    assert rep.conflicts == []
    assert dict(rep.skipped) == {"P": "point ACM has no extent", "GONE": "ACM status DELETE"}


def test_legs_are_geodesics_not_rhumb_lines() -> None:
    # lat 60, 40 degrees of longitude apart: the great circle passes ~1.3 degrees north of the
    # parallel at mid-span (spherical: atan(tan 60 / cos 20) = 61.34 N).
    mid_lat = math.degrees(math.atan(math.tan(math.radians(60)) / math.cos(math.radians(20))))
    plan = leg_plan((60, 0), (60, 40))
    on_gc = airspace(Circle(centre=GeoPoint(lat=mid_lat, lon=20), radius_m=20_000), Shape.CIRCLE)
    on_parallel = airspace(
        Circle(centre=GeoPoint(lat=60, lon=20), radius_m=20_000), Shape.CIRCLE, name="B"
    )
    got = check_plan(plan, [on_gc, on_parallel])
    assert [c.airspace_name for c in got] == ["A1"]


def test_lateral_buffer_widens_shapes() -> None:
    space = airspace(Circle(centre=GeoPoint(lat=0.1, lon=0), radius_m=10_000), Shape.CIRCLE)
    plan = leg_plan((0, -1), (0, 1))  # passes 11.06 km south of the centre
    assert check_plan(plan, [space]) == []
    assert len(check_plan(plan, [space], buffer_m=2_000)) == 1


def test_airspace_at_the_antipode_is_skipped_not_a_crash() -> None:
    far = airspace(Circle(centre=GeoPoint(lat=0.0, lon=180.0), radius_m=50_000), Shape.CIRCLE)
    near = airspace(Circle(centre=ORIGIN, radius_m=10_000), Shape.CIRCLE, name="NEAR")
    rep = deconflict(leg_plan((0, -1), (0, 1)), [far, near])
    assert [c.airspace_name for c in rep.conflicts] == ["NEAR"]
    assert rep.skipped == [("A1", "too far from the plan for its local projection")]
