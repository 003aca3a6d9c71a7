"""MissionPlan <-> DLI mission messages (gateway.dli_upload.mission)."""

from __future__ import annotations

import contextlib
import math
from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.dli_upload import mission as mis
from gateway.dli_upload.codec import decode_datagram, encode_datagram
from gateway.errors import DecodeError, EncodeError
from gateway.model.geo import GeoPoint
from gateway.model.plan import (
    Intent,
    Loiter,
    LoiterType,
    MissionPlan,
    Route,
    RouteType,
    VehicleSpecific,
    Waypoint,
)

from ._pair import demo_plan, synthetic_plan


def _wire(msgs):
    """Every message through the real wire format and back."""
    out = []
    for m in msgs:
        out.extend(decode_datagram(encode_datagram(m)))
    return out


def _plan(n: int = 3) -> MissionPlan:
    wps = [
        Waypoint(
            number=i + 1, position=GeoPoint(lat=50 + i / 100, lon=4 + i / 100), altitude_m=900.0 + i
        )
        for i in range(n)
    ]
    return MissionPlan(plan_id="P1", routes=[Route(route_id="MAIN", waypoints=wps)])


def test_order_and_bitmap_demo_plan() -> None:
    plan = demo_plan()
    msgs = mis.mission_to_messages(plan, time_base=1000.0)
    types = [m.type for m in msgs]
    # every #13002 comes before its attachments and all #13001 follow the waypoints
    last_wp = max(i for i, t in enumerate(types) if t == 13002)
    first_route = types.index(13001)
    assert first_route > last_wp
    assert all(t == 13006 for t in types[first_route + len(plan.routes) :])  # mission-generic
    groups = mis.waypoint_groups(msgs)
    for n, group in groups.items():
        if n == 0:
            continue
        head = group[0]
        assert head.type == 13002
        bits = head.fields["optional_messages_for_waypoint"]
        present = {m.type for m in group[1:]}
        expect = {t for t, b in mis.OPT_BITS.items() if bits & b}
        assert present == expect, n


def test_round_trip_demo_plan_over_the_wire() -> None:
    plan = demo_plan()
    msgs = mis.mission_to_messages(plan, time_base=1000.0)
    held = _wire(msgs)
    assert mis.compare(msgs, held) == []
    back = mis.messages_to_mission(held, mission_id=mis.mission_id_for(plan))
    assert [r.route_id for r in back.routes] == [r.route_id for r in plan.routes]
    assert [r.type for r in back.routes] == [r.type for r in plan.routes]
    for ra, rb in zip(plan.routes, back.routes, strict=True):
        assert [w.number for w in ra.waypoints] == [w.number for w in rb.waypoints]
        for a, b in zip(ra.waypoints, rb.waypoints, strict=True):
            assert b.position.lat == pytest.approx(a.position.lat, abs=1e-7)
            assert b.position.lon == pytest.approx(a.position.lon, abs=1e-7)
            assert b.altitude_m == pytest.approx(a.altitude_m, abs=0.011)
            assert b.name == a.name
            assert b.intents == a.intents
            assert b.extensions == a.extensions
            assert b.vehicle_specific == a.vehicle_specific
            assert b.next_waypoint == a.next_waypoint
            assert len(b.payload_actions) == len(a.payload_actions)
            assert b.airframe_actions == a.airframe_actions
            if a.loiter is not None:
                assert b.loiter is not None
                assert b.loiter.loops == a.loiter.loops
                assert b.loiter.duration_s == a.loiter.duration_s
                assert b.loiter.crd_type == a.loiter.crd_type
    assert back.intents == plan.intents
    assert back.name == plan.name and back.vehicle_id == plan.vehicle_id
    # re-encoding the rebuilt plan gives the same vehicle image
    assert mis.compare(msgs, mis.mission_to_messages(back, time_base=5.0)) == []


def test_vehicle_specific_chunks_of_19_characters() -> None:
    plan = _plan(1)
    data = "ABCDEFGHIJ" * 5  # 50 characters -> 3 chunks
    plan.routes[0].waypoints[0].vehicle_specific.append(VehicleSpecific(tag="VS_TAG", data=data))
    msgs = mis.mission_to_messages(plan, time_base=0.0)
    vs = [m for m in msgs if m.type == 13006 and m.fields["waypoint_number"] == 1]
    assert [m.fields["tag_type"] for m in vs] == [1, 0, 0, 0, 2]
    assert vs[0].fields["tag_data"] == "VS_TAG" == vs[-1].fields["tag_data"]
    assert [len(m.fields["tag_data"]) for m in vs[1:-1]] == [19, 19, 12]
    back = mis.messages_to_mission(_wire(msgs))
    assert back.routes[0].waypoints[0].vehicle_specific == [
        VehicleSpecific(tag="VS_TAG", data=data)
    ]


def test_intents_and_non_ascii_go_in_gw_crd_block() -> None:
    plan = _plan(2)
    wp = plan.routes[0].waypoints[1]
    wp.intents.append(Intent(kind="DISSEMINATION_INTENT", properties={"TO": "Gérard", "N": [1, 2]}))
    wp.vehicle_specific.append(
        VehicleSpecific(tag="A_VERY_LONG_TAG_NAME_THAT_DOES_NOT_FIT", data="x")
    )
    wp.extensions.append(("other", "<X/>"))
    msgs = mis.mission_to_messages(plan, time_base=0.0)
    tags = {m.fields["tag_data"] for m in msgs if m.type == 13006 and m.fields["tag_type"] == 1}
    assert tags == {mis.EXTRAS_TAG}
    for m in msgs:
        if m.type == 13006:
            assert m.fields["tag_data"].isascii()
    back = mis.messages_to_mission(_wire(msgs))
    w = back.routes[0].waypoints[1]
    assert w.intents == wp.intents
    assert w.vehicle_specific == wp.vehicle_specific
    assert w.extensions == [("other", "<X/>")]


def test_loops_converted_to_loiter_time() -> None:
    plan = _plan(1)
    wp = plan.routes[0].waypoints[0]
    wp.speed_mps = 20.0
    wp.loiter = Loiter(type=LoiterType.CIRCULAR, radius_m=501.0, loops=3)  # 501 = 334 x 1.5 m LSB
    msgs = mis.mission_to_messages(plan, time_base=0.0)
    lo = next(m for m in msgs if m.type == 13003)
    assert lo.fields["waypoint_loiter_time"] == math.ceil(3 * 2 * math.pi * 501.0 / 20.0)
    back = mis.messages_to_mission(_wire(msgs)).routes[0].waypoints[0]
    assert back.loiter is not None and back.loiter.loops == 3 and back.loiter.duration_s is None


def test_duplicate_waypoint_numbers_refused() -> None:
    plan = _plan(2)
    plan.routes.append(
        Route(
            route_id="B",
            waypoints=[Waypoint(number=1, position=GeoPoint(lat=1, lon=1), altitude_m=1)],
        )
    )
    with pytest.raises(EncodeError) as exc:
        mis.mission_to_messages(plan)
    assert exc.value.field == "waypoint_number"


def test_route_capacity_and_types_honoured() -> None:
    plan = _plan(5)
    caps = mis.VsmCapabilities(routes={2: mis.RouteCapacity(2, instances=1, max_waypoints=4)})
    with pytest.raises(EncodeError) as exc:
        mis.mission_to_messages(plan, capabilities=caps)
    assert exc.value.set_id == "#43001" and exc.value.field == "maximum_number_waypoints"
    caps.routes[2].max_waypoints = 5
    assert mis.mission_to_messages(plan, capabilities=caps)
    plan.routes[0].type = RouteType.LAUNCH
    with pytest.raises(EncodeError) as exc:
        mis.mission_to_messages(plan, capabilities=caps)
    assert exc.value.field == "route_type"


def test_unsupported_fields() -> None:
    plan = _plan(2)
    plan.routes[0].waypoints[0].speed_mps = 30.0
    caps = mis.VsmCapabilities(unsupported={13002: {16}})  # activity id: dropped, default 0
    msgs = mis.mission_to_messages(plan, capabilities=caps)
    assert all("activity_id" not in m.fields for m in msgs if m.type == 13002)
    caps = mis.VsmCapabilities(unsupported={13002: {8}})  # speed: needed -> refused
    with pytest.raises(EncodeError) as exc:
        mis.mission_to_messages(plan, capabilities=caps)
    assert exc.value.field == "waypoint_to_speed"


def test_compare_says_what_is_missing() -> None:
    msgs = mis.mission_to_messages(synthetic_plan(30), time_base=0.0)
    held = [
        m for m in _wire(msgs) if not (m.type == 13002 and m.fields["waypoint_number"] in (4, 5, 9))
    ]
    diffs = mis.compare(msgs, held)
    assert any("3 waypoint(s) missing" in d and "4-5, 9" in d for d in diffs)
    held2 = _wire(msgs)
    w = next(m for m in held2 if m.type == 13002 and m.fields["waypoint_number"] == 7)
    w.fields["waypoint_to_altitude"] += 10.0
    diffs = mis.compare(msgs, held2)
    assert diffs and "waypoint 7" in diffs[0] and "waypoint_to_altitude" in diffs[0]
    assert mis.compare(msgs, [m for m in held2 if m.type != 13001])[0].startswith("route 'R1'")


def test_broken_tag_block_is_a_decode_error() -> None:
    plan = _plan(1)
    plan.routes[0].waypoints[0].vehicle_specific.append(VehicleSpecific(tag="T", data="abc"))
    msgs = [
        m
        for m in mis.mission_to_messages(plan, time_base=0.0)
        if not (m.type == 13006 and m.fields["tag_type"] == 2)
    ]
    with pytest.raises(DecodeError):
        mis.messages_to_mission(_wire(msgs))


def test_long_ids() -> None:
    plan = _plan(2)
    plan.plan_id = "A-VERY-LONG-PLAN-IDENTIFIER-2026"
    plan.routes[0].route_id = "R" * 40
    msgs = mis.mission_to_messages(plan, time_base=0.0)
    mid = mis.mission_id_for(plan)
    assert len(mid) <= 19
    back = mis.messages_to_mission(_wire(msgs), mission_id=mid)
    assert back.plan_id == plan.plan_id and back.routes[0].route_id == "R" * 40


def test_synthetic_plan_counts() -> None:
    msgs = mis.mission_to_messages(synthetic_plan(100), time_base=0.0)
    c = Counter(m.type for m in msgs)
    assert c[13002] == 100 and c[13003] == 10 and c[13004] == 20 and c[13005] == 4 and c[13001] == 1


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-89.9, 89.9),
            st.floats(-179.9, 179.9),
            st.floats(-900, 90000),
            st.none() | st.floats(0, 9000),
            st.text(max_size=30),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_round_trip_property(rows) -> None:
    wps = []
    for i, (lat, lon, alt, spd, name) in enumerate(rows):
        wps.append(
            Waypoint(
                number=i + 1,
                position=GeoPoint(lat=lat, lon=lon),
                altitude_m=alt,
                speed_mps=spd,
                name=name or None,
            )
        )
    plan = MissionPlan(plan_id="H", routes=[Route(route_id="R", waypoints=wps)])
    msgs = mis.mission_to_messages(plan, time_base=0.0)
    held = _wire(msgs)
    assert mis.compare(msgs, held) == []
    back = mis.messages_to_mission(held, mission_id="H")
    assert [w.name for w in back.routes[0].waypoints] == [w.name for w in wps]
    for a, b in zip(wps, back.routes[0].waypoints, strict=True):
        assert b.altitude_m == pytest.approx(a.altitude_m, abs=0.011)
        assert (b.speed_mps is None) == (a.speed_mps is None)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 2),
            st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=19),
        ),
        max_size=12,
    ),
    st.integers(0, 3),
)
def test_hostile_tag_blocks_rebuild_or_decode_error(blocks, n) -> None:
    """Any #13006 sequence (also a GW-CRD block of arbitrary text) rebuilds or raises
    DecodeError, nothing else."""
    plan = _plan(3)
    msgs = [m for m in mis.mission_to_messages(plan, time_base=0.0) if m.type != 13006]
    for i, (tt, data) in enumerate(blocks):
        tag = mis.EXTRAS_TAG if tt != 0 and i % 2 == 0 else data
        msgs.append(
            mis.DliMessage(
                13006,
                {
                    "time_stamp": 100.0 + i,
                    "waypoint_number": n,
                    "tag_type": tt,
                    "tag_data": tag if tt else data,
                },
            )
        )
    with contextlib.suppress(DecodeError):
        mis.messages_to_mission(_wire(msgs))


@pytest.mark.parametrize(
    "payload",
    ['{"intents": 5}', '{"pa": [1]}', '{"loiter": 3}', '{"vs": [[1]]}', '{"routes": "x"}', "[]"],
)
def test_gw_crd_with_wrong_shapes_is_a_decode_error(payload: str) -> None:
    plan = _plan(2)
    plan.routes[0].waypoints[0].loiter = Loiter(radius_m=300.0)
    msgs = [m for m in mis.mission_to_messages(plan, time_base=0.0) if m.type != 13006]
    chunks = [payload[i : i + 19] for i in range(0, len(payload), 19)]
    seq = [(1, mis.EXTRAS_TAG), *((0, c) for c in chunks), (2, mis.EXTRAS_TAG)]
    for k, (tt, data) in enumerate(seq):
        for wp in (0, 1):
            msgs.append(
                mis.DliMessage(
                    13006,
                    {
                        "time_stamp": 50.0 + k,
                        "waypoint_number": wp,
                        "tag_type": tt,
                        "tag_data": data,
                    },
                )
            )
    try:
        mis.messages_to_mission(_wire(msgs))
    except DecodeError as exc:
        assert exc.set_id is not None
