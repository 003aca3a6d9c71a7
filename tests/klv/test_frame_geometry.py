"""Frame centre / corners / slant range from platform and sensor pointing, against hand
computations and pyproj's geodesics (flat-terrain cases on the WGS-84 ellipsoid)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod, Transformer

from gateway.klv.frame_geometry import (
    ecef_to_geodetic,
    euler_321,
    frame_geometry,
    geodetic_to_ecef,
    ray_ellipsoid,
)

GEOD = Geod(ellps="WGS84")


def _dist(lat1, lon1, lat2, lon2):
    return GEOD.inv(lon1, lat1, lon2, lat2)[2]


@pytest.mark.parametrize(
    ("lat", "lon", "h"),
    [(45.0, 7.0, 1000.0), (-33.9, 151.2, 3500.0), (80.0, -179.99, 250.0), (0.0, 0.0, 12000.0)],
)
@pytest.mark.parametrize("heading", [0.0, 123.0])
def test_nadir_sees_the_platform_position(lat, lon, h, heading):
    g = frame_geometry(lat, lon, h, heading, 0.0, 0.0, 0.0, -90.0)
    assert g.centre is not None
    assert g.centre.lat == pytest.approx(lat, abs=1e-9)
    assert _dist(lat, lon, g.centre.lat, g.centre.lon) < 1e-3
    assert g.centre.range_m == pytest.approx(h, abs=1e-3)  # along the ellipsoid normal
    assert g.centre.height == pytest.approx(0.0, abs=1e-3)
    assert g.ground_range_m == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize("heading", [0.0, 30.0, 200.0, 359.0])
@pytest.mark.parametrize("az", [0.0, 90.0, 270.0])
def test_45_degree_depression_ground_range_is_the_height(heading, az):
    lat, lon, h = 45.0, 7.0, 1000.0
    g = frame_geometry(lat, lon, h, heading, 0.0, 0.0, az, -45.0, 0.0, 20.0, 15.0)
    assert g.centre is not None
    # hand: flat earth -> ground range h, slant range h * sqrt(2); curvature adds < 0.1 m
    assert g.ground_range_m == pytest.approx(h, abs=0.2)
    assert g.centre.range_m == pytest.approx(h * math.sqrt(2), abs=0.2)
    lon2, lat2, _ = GEOD.fwd(lon, lat, (heading + az) % 360, h)
    assert _dist(lat2, lon2, g.centre.lat, g.centre.lon) < 0.3
    assert g.target_width_m == pytest.approx(2 * g.centre.range_m * math.tan(math.radians(10)))


def test_platform_roll_tilts_a_body_fixed_sensor_to_the_left():
    # right wing down by 10 deg, sensor straight down in body axes: the boresight swings left
    lat, lon, h = 50.0, 4.0, 2000.0
    g = frame_geometry(lat, lon, h, 0.0, 0.0, 10.0, 0.0, -90.0)
    assert g.centre is not None
    d = h * math.tan(math.radians(10))
    lon2, lat2, _ = GEOD.fwd(lon, lat, 270.0, d)
    assert _dist(lat2, lon2, g.centre.lat, g.centre.lon) < 0.5
    assert g.centre.range_m == pytest.approx(h / math.cos(math.radians(10)), abs=0.5)


def test_platform_pitch_up_tilts_a_nadir_sensor_forwards():
    # nose up: the belly (body z) turns towards the front
    lat, lon, h = 50.0, 4.0, 2000.0
    g = frame_geometry(lat, lon, h, 90.0, 5.0, 0.0, 0.0, -90.0)  # heading east, nose up 5
    assert g.centre is not None
    lon2, lat2, _ = GEOD.fwd(lon, lat, 90.0, h * math.tan(math.radians(5)))
    assert _dist(lat2, lon2, g.centre.lat, g.centre.lon) < 0.5


def test_sensor_roll_rotates_corners_not_the_centre():
    args = (50.0, 4.0, 1500.0, 0.0, 0.0, 0.0, 0.0, -60.0)
    a = frame_geometry(*args, 0.0, 20.0, 10.0)
    b = frame_geometry(*args, 30.0, 20.0, 10.0)
    assert a.centre is not None and b.centre is not None
    assert _dist(a.centre.lat, a.centre.lon, b.centre.lat, b.centre.lon) < 1e-3
    ca = a.corners[0]
    cb = b.corners[0]
    assert ca is not None and cb is not None
    assert _dist(ca.lat, ca.lon, cb.lat, cb.lon) > 10


def test_nadir_corners_by_hand():
    lat, lon, h = 45.0, 7.0, 1000.0
    hfov, vfov = 40.0, 30.0
    g = frame_geometry(lat, lon, h, 0.0, 0.0, 0.0, 0.0, -90.0, 0.0, hfov, vfov)
    ul, ur, lr, ll = g.corners
    assert None not in (ul, ur, lr, ll)
    # heading north, looking down: image up = north, image right = east
    dx = h * math.tan(math.radians(hfov / 2))
    dy = h * math.tan(math.radians(vfov / 2))
    lon_ne, lat_ne, _ = GEOD.fwd(lon, lat, math.degrees(math.atan2(dx, dy)), math.hypot(dx, dy))
    assert _dist(lat_ne, lon_ne, ur.lat, ur.lon) < 0.5  # type: ignore[union-attr]
    assert ul.lat > lat and ul.lon < lon  # type: ignore[union-attr]
    assert ur.lat > lat and ur.lon > lon  # type: ignore[union-attr]
    assert lr.lat < lat and lr.lon > lon  # type: ignore[union-attr]
    assert ll.lat < lat and ll.lon < lon  # type: ignore[union-attr]
    # slant range to a corner: h / (cos of the angle off nadir)
    assert ur.range_m == pytest.approx(math.sqrt(h * h + dx * dx + dy * dy), abs=0.5)  # type: ignore[union-attr]


def test_constant_terrain_height():
    g = frame_geometry(45.0, 7.0, 1500.0, 0.0, 0.0, 0.0, 0.0, -90.0, terrain_m=500.0)
    assert g.centre is not None
    assert g.centre.range_m == pytest.approx(1000.0, abs=0.01)
    assert g.centre.height == pytest.approx(500.0, abs=0.01)
    # geoid offset: MSL altitude + offset = ellipsoid height
    g2 = frame_geometry(45.0, 7.0, 1500.0, 0.0, 0.0, 0.0, 0.0, -90.0, geoid_offset_m=48.0)
    assert g2.centre is not None and g2.centre.range_m == pytest.approx(1548.0, abs=0.01)


def test_above_the_horizon_sees_no_ground():
    g = frame_geometry(45.0, 7.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 20.0, 15.0)
    assert g.centre is None and g.target_width_m is None and g.ground_range_m is None
    # the horizon from 1000 m is ~1 deg below level: 0.5 deg down misses, 2 deg down hits
    assert frame_geometry(45.0, 7.0, 1000.0, 0.0, 0.0, 0.0, 0.0, -0.5).centre is None
    hit = frame_geometry(45.0, 7.0, 1000.0, 0.0, 0.0, 0.0, 0.0, -2.0).centre
    assert hit is not None and 20_000 < hit.range_m < 60_000


def test_underground_sensor_has_no_view():
    p = geodetic_to_ecef(0.0, 0.0, -10.0)
    assert ray_ellipsoid(p, np.array([-1.0, 0.0, 0.0])) is None


def test_euler_321_is_a_rotation():
    r = euler_321(33.0, -12.0, 71.0)
    assert np.allclose(r @ r.T, np.eye(3))
    assert np.linalg.det(r) == pytest.approx(1.0)
    # yaw 90: forward -> east
    assert np.allclose(euler_321(90, 0, 0) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # pitch up: forward -> up (-down)
    assert np.allclose(euler_321(0, 90, 0) @ [1, 0, 0], [0, 0, -1], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(-89.9, 89.9), st.floats(-180, 180), st.floats(-500, 40_000))
def test_ecef_matches_pyproj(lat, lon, h):
    tr = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    x, y, z = tr.transform(lon, lat, h)
    p = geodetic_to_ecef(lat, lon, h)
    assert np.allclose(p, [x, y, z], atol=1e-3)
    lat2, lon2, h2 = ecef_to_geodetic(p)
    assert lat2 == pytest.approx(lat, abs=1e-9)
    assert (lon2 - lon + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-9)
    assert h2 == pytest.approx(h, abs=1e-3)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-70, 70),
    st.floats(-180, 180),
    st.floats(100, 5000),
    st.floats(0, 360),
    st.floats(0, 360),
    st.floats(-89, -20),
)
def test_level_platform_matches_geodesic_forward(lat, lon, h, heading, az, el):
    """Level platform, any pointing with depression >= 20 deg: the frame centre lies at ground
    range ~ h / tan(depression) along heading + azimuth, farther by the curvature drop."""
    g = frame_geometry(lat, lon, h, heading, 0.0, 0.0, az, el)
    assert g.centre is not None
    d = h / math.tan(math.radians(-el))
    lon2, lat2, _ = GEOD.fwd(lon, lat, (heading + az) % 360, d)
    # the Earth drops d^2 / 2R below the tangent plane, which moves the hit by drop / tan(dep)
    tol = 0.5 + 1.2 * d * d / (2 * 6.371e6) / math.tan(math.radians(-el))
    assert _dist(lat2, lon2, g.centre.lat, g.centre.lon) < tol


def test_without_the_ground_range_the_rest_is_the_same() -> None:
    """``ground_range=False`` (the TAK output: CoT draws no tag 57) leaves out the geodesic
    and nothing else; complete_geometry then sets no tag 57 and the same other items."""
    from gateway.klv.dli_mapping import MappingOptions, complete_geometry

    a = (52.52, 5.29, 2400.0, 314.6, 1.5, -2.0, 12.35, -9.66, 0.0, 10.0, 7.5)
    full = frame_geometry(*a, geoid_offset_m=45.0)
    part = frame_geometry(*a, geoid_offset_m=45.0, ground_range=False)
    assert full.ground_range_m is not None and part.ground_range_m is None
    assert repr(part.centre) == repr(full.centre) and repr(part.corners) == repr(full.corners)
    assert part.target_width_m == full.target_width_m and part.surface == full.surface
    items = {13: 52.52, 14: 5.29, 15: 2400.0, 5: 314.6, 18: 12.35, 19: -9.66, 16: 10.0, 17: 7.5}
    opt = MappingOptions(geoid_offset_m=45.0)
    with_57 = complete_geometry(dict(items), opt)
    without = complete_geometry(dict(items), opt, ground_range=False)
    assert 57 in with_57 and 57 not in without
    assert without == {k: v for k, v in with_57.items() if k != 57}
