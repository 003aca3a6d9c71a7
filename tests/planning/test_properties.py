"""Property tests: the vectorised check agrees with a brute-force reference, and its conflicts
respect the bands and activations they report."""

from __future__ import annotations

import itertools
from datetime import timedelta

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gateway.model import (
    Circle,
    GeoPoint,
    MissionPlan,
    Orbit,
    Polygon,
    RadArc,
    Route,
    Shape,
    TimeWindow,
    Waypoint,
)
from gateway.planning.deconflict import deconflict
from gateway.planning.geometry import LocalProjection, VerticalFrame, airspace_shape
from gateway.planning.periods import active_spans

from ._builders import T0, airspace, fl

coord = st.floats(min_value=-0.5, max_value=0.5, allow_nan=False)
alt = st.floats(min_value=0, max_value=8000, allow_nan=False)


@st.composite
def plans(draw) -> MissionPlan:  # type: ignore[no-untyped-def]
    n = draw(st.integers(min_value=2, max_value=6))
    wps = []
    t = T0
    for i in range(n):
        wps.append(
            Waypoint(
                number=i + 1,
                position=GeoPoint(lat=draw(coord), lon=draw(coord)),
                altitude_m=draw(alt),
                arrival_time=t,
            )
        )
        t += timedelta(minutes=draw(st.integers(min_value=1, max_value=60)))
    return MissionPlan(plan_id="H", routes=[Route(route_id="R", waypoints=wps)])


@st.composite
def spaces(draw):  # type: ignore[no-untyped-def]
    out = []
    for i in range(draw(st.integers(min_value=1, max_value=5))):
        c = GeoPoint(lat=draw(coord), lon=draw(coord))
        kind = draw(st.sampled_from(["circle", "polygon", "orbit", "radarc"]))
        if kind == "circle":
            g, s = Circle(centre=c, radius_m=draw(st.floats(500, 30_000))), Shape.CIRCLE
        elif kind == "polygon":
            pts = [GeoPoint(lat=draw(coord), lon=draw(coord)) for _ in range(4)]
            g, s = Polygon(points=pts), Shape.POLYGON
        elif kind == "orbit":
            g = Orbit(
                start=c,
                end=GeoPoint(lat=draw(coord), lon=draw(coord)),
                width_m=draw(st.floats(500, 20_000)),
                alignment=draw(st.sampled_from("CLR")),
            )
            s = Shape.ORBIT
        else:
            inner = draw(st.floats(0, 10_000))
            g = RadArc(
                origin=c,
                start_bearing_deg=draw(st.floats(0, 359)),
                end_bearing_deg=draw(st.floats(0, 359)),
                inner_radius_m=inner,
                outer_radius_m=inner + draw(st.floats(1_000, 30_000)),
            )
            s = Shape.RADARC
        lo = draw(st.integers(min_value=0, max_value=150))
        start = T0 + timedelta(minutes=draw(st.integers(min_value=-60, max_value=300)))
        periods = (
            [TimeWindow(start=start, end=start + timedelta(minutes=draw(st.integers(1, 240))))]
            if draw(st.booleans())
            else []
        )
        out.append(
            airspace(
                g,
                s,
                name=f"A{i}",
                lower=fl(lo),
                upper=fl(lo + draw(st.integers(10, 200))),
                periods=periods,
            )
        )
    return out


def _reference_pairs(plan, spaces_, proj, frame, samples=400, timed=False):  # type: ignore[no-untyped-def]
    """(from, to, airspace) triples found by sampling each leg densely (3-D, or 4-D when
    ``timed``: the airspace must be active at the sample's time)."""
    found = set()
    wps = plan.routes[0].waypoints
    for a, b in itertools.pairwise(wps):
        from gateway.planning.geometry import geodesic_path

        lon, lat = geodesic_path([a.position, b.position], step_m=5000)
        x, y = proj.fwd(lon, lat)
        line = shapely.LineString(np.column_stack([x, y]))
        f = np.linspace(0, 1, samples)
        pts = shapely.line_interpolate_point(line, f, normalized=True)
        z = a.altitude_m + f * (b.altitude_m - a.altitude_m)
        for sp in spaces_:
            g = airspace_shape(sp, proj).geometry
            if g is None:
                continue
            lo, hi, _ = frame.band(sp)
            inside = shapely.contains_xy(g, shapely.get_x(pts), shapely.get_y(pts))
            hit = inside & (z >= lo) & (z <= hi)
            if timed and sp.periods:
                dt = (b.arrival_time - a.arrival_time).total_seconds()
                ts = [a.arrival_time + timedelta(seconds=float(x) * dt) for x in f]
                hit &= np.array([any(p.contains(t) for p in sp.periods) for t in ts])
            if np.any(hit):
                found.add((a.number, b.number, sp.name))
    return found


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plans(), spaces())
def test_check_agrees_with_brute_force_and_respects_bands(plan, spaces_) -> None:  # type: ignore[no-untyped-def]
    frame = VerticalFrame()
    proj = LocalProjection.around([w.position for w in plan.waypoints()])
    # untimed comparison: drop the periods for the reference, keep a copy with them
    rep = deconflict(plan, spaces_, proj=proj)
    timed_ref = _reference_pairs(plan, spaces_, proj, frame, timed=True)
    timed_got = {(c.leg.from_waypoint, c.leg.to_waypoint, c.airspace_name) for c in rep.conflicts}
    assert timed_ref <= timed_got
    by_name = {s.name: s for s in spaces_}
    for c in rep.conflicts:
        lo, hi, _ = frame.band(by_name[c.airspace_name])
        assert lo - 1e-6 <= c.lower_m <= c.upper_m <= hi + 1e-6
        spans, _ = active_spans(by_name[c.airspace_name], c.time_start, c.time_end)
        assert spans, c  # the reported overlap lies in an activation
        assert c.time_start is not None and c.time_end is not None
        assert c.time_start <= c.time_end
        # no spurious conflicts: where the leg enters and leaves is in (or on) the airspace
        g = airspace_shape(by_name[c.airspace_name], proj).geometry
        assert g is not None
        for p in (c.entry, c.exit):
            assert p is not None
            assert g.buffer(1.0).contains(shapely.Point(*proj.point(p))), c
    for s in spaces_:
        s.periods = []
    got = {
        (c.leg.from_waypoint, c.leg.to_waypoint, c.airspace_name)
        for c in deconflict(plan, spaces_, proj=proj).conflicts
    }
    ref = _reference_pairs(plan, spaces_, proj, frame)
    # sampling can only miss grazing contacts: everything it finds, the check finds
    assert ref <= got, (plan, spaces_)
