"""GeoJSON export parses back (json + shapely) and says what the plan and check say."""

from __future__ import annotations

import json
import math

import pytest
import shapely
from pyproj import Geod
from shapely.geometry import shape

from gateway.exports.geojson import dump_geojson

from ._scene import scene


@pytest.fixture(scope="module")
def doc() -> dict:  # type: ignore[type-arg]
    plan, spaces, conflicts = scene()
    return json.loads(dump_geojson(plan, spaces, conflicts))


def kinds(doc, kind):  # type: ignore[no-untyped-def]
    return [f for f in doc["features"] if f["properties"]["kind"] == kind]


def test_collection_and_valid_geometries(doc) -> None:  # type: ignore[no-untyped-def]
    assert doc["type"] == "FeatureCollection"
    assert doc["plan"]["plan_id"] == "EXP-1"
    assert doc["plan"]["classification"] == "NATO SECRET"
    for f in doc["features"]:
        g = shape(f["geometry"])
        assert g.is_valid, f["id"]
        lon, lat = g.centroid.x, g.centroid.y
        assert -180 <= lon <= 180 and -90 <= lat <= 90


def test_routes_waypoints_loiters(doc) -> None:  # type: ignore[no-untyped-def]
    routes = {f["properties"]["route_id"]: f for f in kinds(doc, "route")}
    assert set(routes) == {"L1", "F1"}
    # the launch route hands over to waypoint 3: its line ends there
    assert routes["L1"]["geometry"]["coordinates"][-1][:2] == [0.0, 0.0]
    assert [f["properties"]["number"] for f in kinds(doc, "waypoint")] == [1, 2, 3, 4]
    (lo,) = kinds(doc, "loiter")
    g = shape(lo["geometry"])
    area = abs(Geod(ellps="WGS84").geometry_area_perimeter(g)[0])
    assert area == pytest.approx(math.pi * 3000**2, rel=0.01)


def test_airspaces_right_hand_rule_and_status(doc) -> None:  # type: ignore[no-untyped-def]
    by_name = {f["properties"]["name"]: f for f in kinds(doc, "airspace")}
    assert set(by_name) == {"RED CIRCLE", "GREEN ROZ", "HIGH CORR", "ARC"}
    for f in by_name.values():
        g = shape(f["geometry"])
        polys = [g] if g.geom_type == "Polygon" else list(g.geoms)
        assert all(p.exterior.is_ccw for p in polys)
    circle = shape(by_name["RED CIRCLE"]["geometry"])
    area = abs(Geod(ellps="WGS84").geometry_area_perimeter(circle)[0])
    assert area == pytest.approx(math.pi * 5000**2, rel=0.01)
    assert by_name["RED CIRCLE"]["properties"]["conflict"] == "blocking"
    assert by_name["GREEN ROZ"]["properties"]["conflict"] == "admitted"
    assert by_name["HIGH CORR"]["properties"]["conflict"] is None  # above the plan
    assert by_name["HIGH CORR"]["properties"]["upper_m"] is None  # unlimited


def test_conflicts_match_the_check(doc) -> None:  # type: ignore[no-untyped-def]
    _, _, conflicts = scene()
    feats = kinds(doc, "conflict")
    assert len(feats) == len(conflicts) >= 2
    for f, c in zip(feats, conflicts, strict=True):
        p = f["properties"]
        assert (p["airspace"], p["severity"]) == (c.airspace_name, str(c.severity))
        if c.leg.kind == "leg":
            coords = f["geometry"]["coordinates"]
            assert coords[0] == pytest.approx([c.entry.lon, c.entry.lat], abs=1e-6)
            assert coords[-1] == pytest.approx([c.exit.lon, c.exit.lat], abs=1e-6)
    assert shapely.is_valid(shape(feats[0]["geometry"]))
