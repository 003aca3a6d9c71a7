"""KML export parses back with lxml: structure, styles, extruded volumes, conflicts."""

from __future__ import annotations

import itertools

import pytest
from lxml import etree

from gateway.exports.kml import KML_NS, dump_kml

from ._scene import scene

NS = {"k": KML_NS}


@pytest.fixture(scope="module")
def root():  # type: ignore[no-untyped-def]
    plan, spaces, conflicts = scene()
    data = dump_kml(plan, spaces, conflicts)
    assert data.startswith(b"<?xml")
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    return etree.fromstring(data, parser)


def coords(el) -> list[tuple[float, float, float]]:  # type: ignore[no-untyped-def]
    out = []
    for tok in el.text.split():
        lon, lat, alt = (float(v) for v in tok.split(","))
        assert -180 <= lon <= 180 and -90 <= lat <= 90
        out.append((lon, lat, alt))
    return out


def test_document_marking_and_styles(root) -> None:  # type: ignore[no-untyped-def]
    name = root.find("k:Document/k:name", NS).text
    assert name.startswith("NATO SECRET")
    ids = {s.get("id") for s in root.iterfind("k:Document/k:Style", NS)}
    assert {"route-launch", "route-flight", "airspace-blocking", "conflict-blocking"} <= ids


def test_routes_are_absolute_3d_lines(root) -> None:  # type: ignore[no-untyped-def]
    plan_folder = root.find("k:Document/k:Folder", NS)
    lines = plan_folder.findall("k:Placemark/k:LineString", NS)
    assert len(lines) == 2
    for ls in lines:
        assert ls.find("k:altitudeMode", NS).text == "absolute"
    launch = coords(lines[0].find("k:coordinates", NS))
    assert launch[0] == pytest.approx((-0.5, 0.0, 100.0))
    assert launch[-1][:2] == pytest.approx((0.0, 0.0))  # hands over to waypoint 3
    names = [p.find("k:name", NS).text for p in plan_folder.findall("k:Folder/k:Placemark", NS)]
    assert [n.split()[0] for n in names if "loiter" not in n] == ["1", "2", "3", "4"]
    assert [n for n in names if "loiter" in n] == ["loiter CIRCULAR @ 3"]


def test_airspace_volumes_span_their_band(root) -> None:  # type: ignore[no-untyped-def]
    folders = root.findall("k:Document/k:Folder", NS)
    air = next(f for f in folders if f.find("k:name", NS).text == "Airspaces")
    pms = {p.find("k:name", NS).text: p for p in air.findall("k:Placemark", NS)}
    assert set(pms) == {"RED CIRCLE (ROA)", "GREEN ROZ (ROZ)", "HIGH CORR (CORRTE)", "ARC (ROA)"}
    circle = pms["RED CIRCLE (ROA)"]
    assert circle.find("k:styleUrl", NS).text == "#airspace-blocking"
    alts = {round(a, 1) for c in circle.iterfind(".//k:coordinates", NS) for _, _, a in coords(c)}
    assert alts == {0.0, round(15000 * 0.3048, 1)}  # SFC to FL150
    polys = circle.findall("k:MultiGeometry/k:Polygon", NS)
    assert len(polys) > 10  # floor, roof and walls
    high = pms["HIGH CORR (CORRTE)"]
    top = max(a for c in high.iterfind(".//k:coordinates", NS) for _, _, a in coords(c))
    assert top == 20000.0  # unlimited drawn at the display ceiling


def test_conflicts_folder(root) -> None:  # type: ignore[no-untyped-def]
    _, _, conflicts = scene()
    folders = root.findall("k:Document/k:Folder", NS)
    cf = next(f for f in folders if f.find("k:name", NS).text.startswith("Conflicts"))
    pms = cf.findall("k:Placemark", NS)
    assert len(pms) == len(conflicts)
    styles = [p.find("k:styleUrl", NS).text for p in pms]
    assert styles == [f"#conflict-{c.severity}" for c in conflicts]
    assert "#conflict-blocking" in styles and "#conflict-admitted" in styles


def test_conflicts_carry_their_time_span(root) -> None:  # type: ignore[no-untyped-def]
    _, _, conflicts = scene()
    spans = root.findall(".//k:Folder/k:Placemark/k:TimeSpan", NS)
    assert len(spans) == len(conflicts)
    first = conflicts[0]
    assert spans[0].find("k:begin", NS).text == first.time_start.isoformat().replace("+00:00", "Z")


def test_conflict_pieces_follow_the_leg_altitude() -> None:
    """On a climbing or descending leg the conflict line runs from where the leg enters the
    band to where it leaves it (``lower_m`` to ``upper_m`` or back), not at one altitude; on a
    level leg it stays at the leg's altitude."""
    from datetime import UTC, datetime, timedelta

    from gateway.model import (
        Airspace,
        AltitudeReference,
        GeoPoint,
        LengthUnit,
        MissionPlan,
        Polygon,
        Route,
        Shape,
        VerticalLimit,
        Waypoint,
    )
    from gateway.planning.deconflict import check_plan

    t0 = datetime(2026, 7, 1, 10, 0, tzinfo=UTC)
    wps = [
        Waypoint(number=n, position=GeoPoint(lat=0.0, lon=lon), altitude_m=h,
                 arrival_time=t0 + timedelta(minutes=m))
        for n, lon, h, m in ((1, -0.5, 500.0, 0), (2, 0.5, 6000.0, 30), (3, 1.5, 500.0, 60),
                             (4, 2.5, 500.0, 90))
    ]  # fmt: skip
    box = Airspace(
        name="BOX",
        acm_type="ROZ",
        shape=Shape.POLYGON,
        geometry=Polygon(
            points=[GeoPoint(lat=a, lon=b) for a, b in ((-0.2, -1), (-0.2, 3), (0.2, 3), (0.2, -1))]
        ),
        lower=VerticalLimit(value=2000, unit=LengthUnit.M, reference=AltitudeReference.MSL),
        upper=VerticalLimit(value=4000, unit=LengthUnit.M, reference=AltitudeReference.MSL),
    )
    plan = MissionPlan(plan_id="K", routes=[Route(route_id="R", waypoints=wps)])
    lowbox = Airspace(
        name="LOW",
        acm_type="ROZ",
        shape=Shape.POLYGON,
        geometry=Polygon(
            points=[
                GeoPoint(lat=a, lon=b)
                for a, b in ((-0.2, 1.8), (-0.2, 2.2), (0.2, 2.2), (0.2, 1.8))
            ]
        ),
        lower=VerticalLimit(value=0, unit=LengthUnit.M, reference=AltitudeReference.MSL),
        upper=VerticalLimit(value=1000, unit=LengthUnit.M, reference=AltitudeReference.MSL),
    )
    conflicts = check_plan(plan, [box, lowbox])
    doc = etree.fromstring(dump_kml(plan, [box, lowbox], conflicts))
    folders = doc.findall("k:Document/k:Folder", NS)
    cf = next(f for f in folders if f.find("k:name", NS).text.startswith("Conflicts"))
    got = {}
    for pm, c in zip(cf.findall("k:Placemark", NS), conflicts, strict=True):
        zs = [z for _, _, z in coords(pm.find("k:LineString/k:coordinates", NS))]
        got[(c.leg.from_waypoint, c.airspace_name)] = (zs, c)
    assert set(got) == {(1, "BOX"), (2, "BOX"), (3, "LOW")}
    for key, (start, end) in {(1, "BOX"): (2000, 4000), (2, "BOX"): (4000, 2000)}.items():
        zs, c = got[key]
        assert (c.lower_m, c.upper_m) == pytest.approx((2000, 4000), abs=1)
        assert zs[0] == pytest.approx(start, abs=1) and zs[-1] == pytest.approx(end, abs=1)
        assert all((y - x) * (end - start) >= 0 for x, y in itertools.pairwise(zs))
    assert got[(3, "LOW")][0] == pytest.approx([500.0] * len(got[(3, "LOW")][0]), abs=0.1)
