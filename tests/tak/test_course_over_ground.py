"""The CoT track's course is the course over ground (the direction of the ground velocity,
#3009 U/V_Ground or #4000 U/V_Speed: along true north and east), not the heading: in a cross
wind they differ by the drift angle. At a hover the heading stands for it; without #3009 the
speed is that of #4000's inertial velocity."""

from __future__ import annotations

import math
from datetime import UTC, datetime

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.app.tak import cot_items, vehicle_events
from gateway.klv.dli_mapping import MappingOptions
from gateway.klv.telemetry import TelemetryState

takproto = pytest.importorskip("takproto")

OPT = MappingOptions(geoid_offset_m=0.0)


def _track(inertial: dict, air: dict | None = None):  # type: ignore[no-untyped-def]
    msgs = {4000: {"latitude": 0.9, "longitude": 0.1, "altitude": 1500.0} | inertial}
    ages = {4000: 0.0}
    if air is not None:
        msgs[3009] = air
        ages[3009] = 0.0
    items = cot_items(TelemetryState(1.0e9, msgs, ages), OPT)
    ev = vehicle_events(items, uid="u", callsign="C", when=datetime.now(UTC))[0]
    return takproto.parse_proto(takproto.xml2proto(ev.xml().decode())).cotEvent.detail.track


@settings(max_examples=100, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi * 0.999),
    track=st.floats(0, 2 * math.pi * 0.999),
    speed=st.floats(1.0, 300.0),
)
def test_course_is_the_direction_of_the_ground_velocity(heading, track, speed) -> None:  # type: ignore[no-untyped-def]
    vn, ve = speed * math.cos(track), speed * math.sin(track)
    for inertial, air in (
        ({"psi": heading}, {"u_ground": vn, "v_ground": ve}),  # #3009
        ({"psi": heading, "u_speed": vn, "v_speed": ve}, None),  # #4000 only
    ):
        t = _track(inertial, air)
        d = (t.course - math.degrees(track) + 180.0) % 360.0 - 180.0
        assert abs(d) < 0.01, (t.course, math.degrees(track))
        assert t.speed == pytest.approx(speed, abs=0.01)


def test_a_crab_into_the_wind_is_not_the_course() -> None:
    # heading 090 with a north wind pushing it: the ground track is 100 deg, not 90
    track = math.radians(100.0)
    t = _track(
        {"psi": math.radians(90.0)},
        {"u_ground": 50 * math.cos(track), "v_ground": 50 * math.sin(track)},
    )
    assert t.course == pytest.approx(100.0, abs=0.01)


def test_at_a_hover_the_heading_stands_for_the_course() -> None:
    t = _track({"psi": math.radians(45.0)}, {"u_ground": 0.1, "v_ground": -0.1})
    assert t.course == pytest.approx(45.0, abs=0.01)
    t = _track({"psi": math.radians(45.0)})  # no velocity at all
    assert t.course == pytest.approx(45.0, abs=0.01)
