"""Terrain source (issue 16 §1): synthetic hill and valley tiles written as DTED and GeoTIFF."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.errors import ValidationError
from gateway.terrain import NO_GEOID, Geoid, TerrainSource, default_geoid
from gateway.terrain.synthetic import HillValley

from .conftest import MODEL


def test_dted_and_geotiff_agree_with_the_analytic_surface(dted_dir: Path, gtiff_dir: Path) -> None:
    rng = np.random.default_rng(1)
    lat = rng.uniform(50.01, 50.99, 5000)
    lon = rng.uniform(8.01, 8.99, 5000)
    want = np.asarray(MODEL.height(lat, lon))
    for d, tol in ((dted_dir, 1.5), (gtiff_dir, 1.0)):  # DTED posts are whole metres
        got = TerrainSource(d).elevation(lat, lon)
        assert np.abs(got - want).max() < tol, d
    t = TerrainSource(dted_dir)
    assert t.tiles[0].driver == "DTED"
    assert t.elevation(MODEL.hill_lat, MODEL.hill_lon) == pytest.approx(1000.0, abs=1.0)
    assert t.elevation(MODEL.valley_lat, MODEL.valley_lon) == pytest.approx(50.0, abs=1.0)


def test_outside_the_tiles_is_nan_and_scalars_stay_scalars(terrain: TerrainSource) -> None:
    assert math.isnan(terrain.elevation(49.5, 8.5))
    v = terrain.elevation(np.array([[49.5, 50.5]]), np.array([[8.5, 8.5]]))
    assert v.shape == (1, 2) and math.isnan(v[0, 0]) and v[0, 1] > 200
    assert isinstance(terrain.elevation(50.5, 8.5), float)


@settings(max_examples=200, deadline=None)
@given(st.floats(50.0, 51.0), st.floats(8.0, 9.0))
def test_bilinear_is_bounded_by_the_surrounding_posts(
    terrain: TerrainSource, lat: float, lon: float
) -> None:
    k = terrain.tiles[0]
    a = k.posts()
    r = min(int((k.north - lat) / k.dlat), k.rows - 2)
    c = min(int((lon - k.west) / k.dlon), k.cols - 2)
    box = a[r : r + 2, c : c + 2]
    v = terrain.elevation(lat, lon)
    assert box.min() - 1e-6 <= v <= box.max() + 1e-6


def test_hae_adds_the_geoid(terrain: TerrainSource) -> None:
    g = default_geoid()
    n = g.undulation(50.5, 8.5)
    assert terrain.elevation_hae(50.5, 8.5) == pytest.approx(terrain.elevation(50.5, 8.5) + n)
    if not g.approximate:
        assert 45.0 < n < 52.0  # EGM96 over the Taunus
    assert NO_GEOID.undulation(50.5, 8.5) == 0.0 and NO_GEOID.max_error_m == 107.0


_GRID = Geoid(
    name="random 1 deg grid",
    _grid=np.random.default_rng(7).normal(0.0, 40.0, (181, 360)),
    _lat0=90.0,
    _lon0=-180.0,
    _step=1.0,
)


@settings(max_examples=300)
@given(
    st.floats(-100.0, 100.0) | st.sampled_from([-90.0, 90.0, 0.0, -0.0, 89.5, -89.5, 1e300]),
    st.floats(-1e6, 1e6) | st.sampled_from([-180.0, 180.0, 179.5, -1e-20, 360.0, 720.25]),
)
def test_a_point_is_the_same_float_as_the_array_form(lat: float, lon: float) -> None:
    """The scalar path (plain floats) gives the array path's bits, everywhere on the grid:
    clamped latitudes, wrapped longitudes, posts, the antimeridian."""
    n = _GRID.undulation(lat, lon)
    assert type(n) is float
    assert n == float(_GRID.undulation(np.array([lat]), np.array([lon]))[0])
    assert _GRID.undulation(np.float64(lat), lon) == n


def test_a_point_that_is_not_a_number_has_no_undulation() -> None:
    for lat, lon in ((math.nan, 5.0), (5.0, math.nan), (5.0, math.inf)):
        assert math.isnan(_GRID.undulation(lat, lon))
    assert _GRID.undulation(math.inf, 5.0) == _GRID.undulation(90.0, 5.0)


def test_bad_folders_and_tiles_are_refused_with_the_path(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="not found"):
        TerrainSource(tmp_path / "nope")
    with pytest.raises(ValidationError, match="no terrain tiles"):
        TerrainSource(tmp_path)
    (tmp_path / "n50.dt1").write_bytes(b"UHL1 not really dted")
    with pytest.raises(ValidationError) as e:
        TerrainSource(tmp_path)
    assert "n50.dt1" in str(e.value)


def test_cli_terrain_info(dted_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from gateway.cli import main

    assert main(["terrain", "info", str(dted_dir), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["tiles"] == 1 and d["bounds"]["south"] == pytest.approx(50.0)
    assert main(["terrain", "height", str(dted_dir), "50.5", "8.5", "--json"]) == 0
    h = json.loads(capsys.readouterr().out)
    assert h["msl_m"] == pytest.approx(1000.0, abs=1.0)
    assert main(["terrain", "info", str(dted_dir / "missing")]) == 1  # error, no traceback


def test_hill_model_is_what_the_tiles_say() -> None:
    m = HillValley(hill_m=500.0)
    assert m.height(m.hill_lat, m.hill_lon) == pytest.approx(m.base_m + 500.0, abs=0.5)


def test_plan_check_and_show_with_terrain(
    dted_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch
) -> None:
    """`plan check --terrain DIR`: a leg through the hill is a blocking TERRAIN conflict (exit
    1); without terrain the same plan is clear and says there was no terrain check."""
    import json
    from datetime import UTC, datetime, timedelta

    from gateway.cli import main
    from gateway.crd import dump_string
    from gateway.model import GeoPoint, MissionPlan, Route, Waypoint

    monkeypatch.setenv("GATEWAY_USER", "alice")
    monkeypatch.delenv("GATEWAY_TERRAIN_DIR", raising=False)
    t = datetime(2026, 12, 13, 10, 0, tzinfo=UTC)
    wps = [
        Waypoint(number=1, position=GeoPoint(lat=50.5, lon=8.3), altitude_m=900, arrival_time=t),
        Waypoint(
            number=2,
            position=GeoPoint(lat=50.5, lon=8.7),
            altitude_m=900,
            arrival_time=t + timedelta(minutes=20),
        ),
    ]
    plan = MissionPlan(plan_id="H1", name="hill", routes=[Route(route_id="R1", waypoints=wps)])
    crd = tmp_path / "hill.xml"
    crd.write_text(dump_string(plan), encoding="utf-8")
    db = f"sqlite:///{tmp_path / 'g.db'}"

    def run(*argv: str) -> tuple[int, dict]:
        capsys.readouterr()
        rc = main(["--db", db, *argv])
        return rc, json.loads(capsys.readouterr().out)

    rc, ref = run("plan", "import", str(crd), "--json")
    assert rc == 0
    pid = str(ref["plan_id"])
    rc, rep = run("plan", "check", pid, "--json")
    assert rc == 0 and rep["blocking"] == 0 and rep["terrain"]["terrain_dir"] is None
    assert "no terrain clearance check" in rep["terrain"]["note"]
    rc, rep = run("plan", "check", pid, "--terrain", str(dted_dir), "--json")
    assert rc == 1 and rep["blocking"] == 1
    (c,) = rep["conflicts"]
    assert c["airspace_name"] == "TERRAIN" and "< 150 m" in c["notes"][0]
    rc, shown = run("plan", "show", pid, "--terrain", str(dted_dir), "--json")
    assert rc == 0 and [g["waypoint"] for g in shown["ground"]] == [1, 2]
    assert all(g["clear"] for g in shown["ground"])  # both ends are low ground: the hill is between
    # exports: ground and clearance per waypoint, the TERRAIN conflict highlighted
    gj = tmp_path / "p.geojson"
    rc, _ = run("plan", "export", pid, "-f", "geojson", "-o", str(gj), "--terrain",
                str(dted_dir), "--json")  # fmt: skip
    assert rc == 0
    doc = json.loads(gj.read_text())
    wps = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    assert [round(f["properties"]["ground_msl_m"]) for f in wps] == [
        round(g["ground_msl_m"]) for g in shown["ground"]
    ]
    assert any("TERRAIN" in json.dumps(f["properties"]) for f in doc["features"])
    km = tmp_path / "p.kml"
    rc, _ = run("plan", "export", pid, "-f", "kml", "-o", str(km), "--terrain", str(dted_dir),
                "--json")  # fmt: skip
    assert rc == 0 and "clearance" in km.read_text()


def test_two_tiles_answer_each_for_its_own_area(tmp_path: Path) -> None:
    """The index with more than one tile (the one-tile fast path aside): a query across two
    adjacent tiles gets each point from its tile, NaN outside both, the finer tile first."""
    from gateway.terrain.synthetic import write_tile

    south, north = HillValley(), HillValley(lat0=51.0, hill_lat=51.5, base_m=400.0)
    write_tile(tmp_path, south, level=1)
    write_tile(tmp_path, north, level=0)
    t = TerrainSource(tmp_path)
    assert len(t.tiles) == 2 and t.tiles[0].dlat < t.tiles[1].dlat  # finest first
    lat = np.array([50.5, 51.5, 52.5, 50.2])
    lon = np.array([8.5, 8.5, 8.5, 8.9])
    got = t.elevation(lat, lon)
    assert got[0] == pytest.approx(south.height(50.5, 8.5), abs=1.5)
    assert got[1] == pytest.approx(north.height(51.5, 8.5), abs=40.0)  # level 0: 30" posts
    assert math.isnan(got[2])
    assert got[3] == pytest.approx(south.height(50.2, 8.9), abs=1.5)
