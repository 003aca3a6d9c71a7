"""Property test: any mission either gives a plan that survives a CRD round trip, or raises
the project's ValidationError."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gateway.crd import dump_string, load_string
from gateway.errors import ValidationError
from gateway.model import GeoPoint, Mission, MissionLocation, Place, Target
from gateway.planning.from_tasking import PlanningDefaults, plan_from_mission

T0 = datetime(2026, 7, 1, tzinfo=UTC)
pt = st.builds(
    GeoPoint,
    lat=st.floats(min_value=-89.9, max_value=89.9),
    lon=st.floats(min_value=-180, max_value=180),
)
when = st.none() | st.integers(min_value=0, max_value=72 * 60).map(
    lambda m: T0 + timedelta(minutes=m)
)
place = st.builds(
    Place,
    name=st.none() | st.sampled_from(["KINS", "ETAR", "XXXX"]),
    position=st.none() | pt,
    time=when,
)
loc = st.builds(
    MissionLocation,
    name=st.none() | st.sampled_from(["ALPHA", "BRAVO"]),
    start=when,
    stop=when,
    altitude_ft=st.none() | st.floats(min_value=0, max_value=60_000),
    upper_altitude_ft=st.none() | st.floats(min_value=0, max_value=60_000),
    points=st.lists(pt, max_size=5) | st.lists(st.just(GeoPoint(lat=1, lon=1)), max_size=4),
    radius_m=st.none() | st.floats(min_value=1, max_value=50_000),
)
tgt = st.builds(
    Target,
    name=st.none() | st.just("TGT"),
    id=st.none() | st.just("XK1"),
    tot=when,
    net=when,
    nlt=when,
    dmpi=st.none() | pt,
    elevation_ft=st.none() | st.floats(min_value=-1000, max_value=20_000),
)
missions = st.builds(
    Mission,
    mission_number=st.just("M1"),
    departure=place,
    recovery=place,
    locations=st.lists(loc, max_size=3),
    targets=st.lists(tgt, max_size=3),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(missions, st.booleans())
def test_any_mission_plans_or_raises_validation_error(m: Mission, start: bool) -> None:
    d = PlanningDefaults(
        places={"KINS": GeoPoint(lat=36.58, lon=-115.67)}, start_time=T0 if start else None
    )
    try:
        plan = plan_from_mission(m, defaults=d)
    except ValidationError:
        return
    nums = [w.number for w in plan.waypoints()]
    assert nums == list(range(1, len(nums) + 1))
    times = [w.arrival_time for w in plan.waypoints() if w.arrival_time is not None]
    assert all(t.tzinfo is not None for t in times)
    assert load_string(dump_string(plan)) == plan
