"""hypothesis strategies for MissionPlans that the CRD writer can hold exactly."""

from __future__ import annotations

from datetime import UTC, datetime

from hypothesis import strategies as st

from gateway.model.classification import Classification, Level
from gateway.model.geo import GeoPoint
from gateway.model.plan import (
    AirframeAction,
    AirframeFunction,
    AirframeState,
    AltitudeType,
    CollectionRequirement,
    CollectionTask,
    Intent,
    Loiter,
    LoiterDirection,
    LoiterType,
    MissionPlan,
    PayloadAction,
    Route,
    RouteType,
    SensorPointingMode,
    SpeedType,
    TargetData,
    TaskingTrace,
    TurnType,
    VehicleSpecific,
    Waypoint,
)

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
lat = st.floats(-90, 90, allow_nan=False)
lon = st.floats(-180, 180, allow_nan=False)
nonneg = st.floats(0, 1e7, allow_nan=False)
word = (
    st.text(
        alphabet=st.characters(codec="utf-8", categories=("L", "N"), include_characters="-_ ."),
        min_size=1,
        max_size=12,
    )
    .map(str.strip)
    .filter(bool)
)
upper = st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ", min_size=1, max_size=8)
times = st.datetimes(
    min_value=datetime(2000, 1, 1), max_value=datetime(2099, 12, 31), timezones=st.just(UTC)
)
points = st.builds(GeoPoint, lat=lat, lon=lon)
dec2 = st.integers(0, 18000).map(lambda n: n / 100)  # exact in the custom ANGLE_TYPE

loiters = st.builds(
    Loiter,
    type=st.sampled_from(LoiterType),
    radius_m=st.none() | nonneg,
    length_m=st.none() | nonneg,
    bearing_deg=st.none() | st.floats(-360, 360, allow_nan=False),
    direction=st.sampled_from(LoiterDirection),
    duration_s=st.none() | nonneg,
    loops=st.none() | st.integers(1, 40000),
    crd_type=st.sampled_from([None, "FAA_HOLD", "SPIRAL_HOLD"]),
)

payload_actions = st.builds(
    PayloadAction,
    station_mask=st.integers(0, 2**32 - 1),
    sensor1_mode=st.none() | st.integers(0, 3),
    sensor2_mode=st.none() | st.integers(0, 3),
    sensor_output=st.none() | st.integers(0, 255),
    pointing_mode=st.none() | st.sampled_from(SensorPointingMode),
    starepoint=st.none() | points,
    starepoint_alt_m=st.none() | st.floats(-500, 9000, allow_nan=False),
    starepoint_alt_type=st.none() | st.sampled_from(AltitudeType),
    azimuth_deg=st.none() | dec2 | st.floats(-180, 360, allow_nan=False),
    elevation_deg=st.none() | dec2 | st.floats(-90, 90, allow_nan=False),
    rotation_deg=st.none() | st.floats(-180, 180, allow_nan=False),
    fov_h_deg=st.none() | dec2,
    fov_v_deg=st.none() | dec2,
    operation_mode=st.none() | st.sampled_from(["ACTIVATE", "STANDBY"]),
    payload=st.none() | st.sampled_from(["EO_IR_1", "SAR"]),
    target_ref=st.none() | word,
)

airframe_actions = st.builds(
    AirframeAction, function=st.sampled_from(AirframeFunction), state=st.sampled_from(AirframeState)
)

# Waypoint intents valid under the repaired custom-tag schema (element order = schema order).
iff = st.fixed_dictionaries(
    {},
    optional={
        "MODE1_CODE": st.integers(0, 32767).map(str),
        "MODE3_CODE": st.integers(0, 7777).map(str),
        "MODE3A_DURATION": st.floats(0, 1e6, allow_nan=False).map(
            lambda v: {"@UNITS": "seconds", "#text": repr(v)}
        ),
        "MODE4_ENABLE": st.sampled_from(["true", "false"]),
        "OPERATION_MODE": st.sampled_from(["OFF", "STANDBY", "NORMAL", "EMERGENCY"]),
    },
).map(lambda d: Intent(kind="IFF_INTENT", properties=d))
comms = st.builds(
    lambda mode, rx, n: Intent(
        kind="COMMS_INTENT",
        properties={"COMMS_MODE": mode, "FREQ_RECEIVE": repr(rx), "ID": str(n)},
    ),
    st.sampled_from(["RX_TX", "RX", "TX", "STANDBY"]),
    st.floats(1e6, 1e10, allow_nan=False),
    st.integers(0, 2**31 - 1),
)
emergency = st.builds(
    lambda entry, rid: Intent(
        kind="EMERGENCY_INTENT",
        properties={
            "EMERGENCY_RECOVERY_SETTINGS": "ARM",
            "EMERGENCY_ROUTE_ENTRY_ID": entry,
            "EMERGENCY_ROUTE_ID": rid,
        },
    ),
    st.just("E1"),
    st.just("R1"),
)
# Custom intents that map onto no model action, so they stay generic at a waypoint.
spiral = st.integers(0, 2**31 - 1).map(
    lambda n: Intent(
        kind="COLLECTION_INTENT",
        properties={
            "ID": str(n),
            "PATTERN": {
                "PATTERN_TYPE": "SPIRAL",
                "TRACK_SPACING": {"@UNITS": "feet", "#text": "500"},
            },
        },
    )
)
lights_mode_only = st.sampled_from(["ON", "OFF"]).map(
    lambda m: Intent(kind="LIGHTS_INTENT", properties={"@mode": m})
)
dissemination = st.integers(0, 2**31 - 1).map(
    lambda n: Intent(
        kind="DISSEMINATION_INTENT",
        properties={"ID": str(n), "OUTPUT_DESTINATION": {"@ITEM_ID": "R1", "#text": "RECORDER"}},
    )
)
intents = st.one_of(iff, comms, spiral, lights_mode_only, dissemination)
OTHER = "urn:example:other"


@st.composite
def waypoints(draw: st.DrawFn, number: int) -> Waypoint:
    return Waypoint(
        number=number,
        position=draw(points),
        altitude_m=draw(st.floats(-1000, 30000, allow_nan=False)),
        altitude_type=draw(st.sampled_from(AltitudeType)),
        speed_mps=draw(st.none() | st.floats(0, 400, allow_nan=False)),
        speed_type=draw(st.sampled_from(SpeedType)),
        arrival_time=draw(st.none() | times),
        turn_type=draw(st.sampled_from(TurnType)),
        next_waypoint=draw(st.none() | st.integers(0, 65535)),
        contingency_a=draw(st.integers(0, 65535)),
        contingency_b=draw(st.integers(0, 65535)),
        name=draw(st.none() | word),
        loiter=draw(st.none() | loiters),
        payload_actions=draw(st.lists(payload_actions, max_size=2)),
        airframe_actions=draw(st.lists(airframe_actions, max_size=3)),
        vehicle_specific=draw(
            st.lists(st.builds(VehicleSpecific, tag=word, data=word), max_size=1)
        ),
        intents=draw(st.lists(intents, max_size=2)),
        extensions=draw(
            st.lists(
                st.sampled_from(
                    [
                        ("crd", '<x:note xmlns:x="urn:example:other">kept</x:note>'),
                        ("crd/transition", '<x:hint xmlns:x="urn:example:other" k="1"/>'),
                        ("crd/intent", '<x:why xmlns:x="urn:example:other"><x:a>1</x:a></x:why>'),
                    ]
                ),
                max_size=2,
                unique=True,
            ).map(lambda xs: sorted(xs, key=lambda e: _EXT_ORDER.index(e[0])))
        ),
    )


# Extensions come back grouped by where they sit in a STATE (INTENT, TRANSITION, end).
_EXT_ORDER = ("crd/intent", "crd/transition", "crd")


classifications = st.builds(
    Classification,
    level=st.sampled_from(Level),
    marking=st.sampled_from(["NATO SECRET", "UNCLASSIFIED", "NATO RESTRICTED"]),
    releasable_to=st.lists(st.sampled_from(["NATO", "USA", "GBR", "FRA"]), max_size=3, unique=True),
    caveats=st.lists(upper, max_size=2),
    system=st.none() | st.sampled_from(["NATO", "USA", "GBR"]),
)

targets = st.one_of(
    st.builds(
        TargetData,
        kind=st.just("POINT"),
        name=word,
        be_number=st.sampled_from(["0123456789", "0123456789ABCDE"]),
        category_code=st.none() | st.integers(0, 99999),
        positions=st.lists(points, max_size=1),
        elevation_m=st.none() | st.floats(-400, 9000, allow_nan=False),
        properties=st.dictionaries(upper, word, max_size=2),
        sector_blanking=st.none() | word,
    ),
    st.builds(
        TargetData,
        kind=st.sampled_from(["DSA", "LOC"]),
        name=word,
        positions=st.lists(points, min_size=2, max_size=4),
    ),
)
tasks = st.builds(
    CollectionTask,
    task_id=word,
    priority=st.integers(0, 999),
    eei_ids=st.lists(st.integers(1, 50).map(lambda n: f"EEI_{n}"), max_size=2, unique=True),
    target=targets,
)
requirements = st.builds(
    CollectionRequirement,
    requirement_id=upper,
    name=st.none() | word,
    priority=st.integers(0, 999),
    requestor_id=st.none() | word,
    tasks=st.lists(tasks, min_size=1, max_size=2),
    control_date=times,
)
taskings = st.builds(
    TaskingTrace,
    mission_number=st.sampled_from(["AB05122026", "9Y12012030", "4501A", None]),
    mission_identifier=st.none() | word,
    project_code=st.sampled_from(["AB", "ZY", None]),
    classification=st.none() | classifications,
    dissemination_controls=st.lists(st.sampled_from(["FOUO", "NF"]), max_size=2, unique=True),
    requirements=st.lists(requirements, max_size=2),
    source_message_id=st.none() | st.integers(1, 10**9),
    created=st.none() | times,
    originator=st.none() | word,
    declassification=st.none() | word,
    sci_controls=st.none() | upper,
)


@st.composite
def plans(draw: st.DrawFn, max_waypoints: int = 6) -> MissionPlan:
    n_routes = draw(st.integers(0, 3))
    numbers = iter(draw(st.lists(st.integers(0, 65535), unique=True, min_size=20, max_size=20)))
    routes = []
    for i in range(n_routes):
        count = draw(st.integers(0, max_waypoints // 2))
        routes.append(
            Route(
                route_id=f"R{i}",
                type=draw(st.sampled_from(RouteType)),
                waypoints=[draw(waypoints(next(numbers))) for _ in range(count)],
                extensions=draw(
                    st.lists(st.just(("crd", f'<y:leg xmlns:y="{OTHER}" n="{i}"/>')), max_size=1)
                ),
            )
        )
    return MissionPlan(
        plan_id=draw(word),
        name=draw(st.none() | word),
        vehicle_id=draw(st.none() | word),
        vehicle_type=draw(st.none() | word),
        routes=routes,
        intents=draw(
            st.lists(st.one_of(iff, comms, emergency), max_size=3, unique_by=lambda i: i.kind)
        ),
        tasking=draw(st.none() | taskings),
        classification=draw(st.none() | classifications),
        created=draw(st.none() | times),
        extensions=draw(
            st.lists(
                st.sampled_from(
                    [
                        ("crd/intent", f'<z:i xmlns:z="{OTHER}"/>'),
                        ("crd/vehicle", f'<z:v xmlns:z="{OTHER}">fuel 80%</z:v>'),
                        ("crd", f'<z:m xmlns:z="{OTHER}" a="b"><z:c/></z:m>'),
                    ]
                ),
                max_size=3,
                unique=True,
            ).map(lambda xs: sorted(xs, key=lambda e: _PLAN_EXT_ORDER.index(e[0])))
        ),
    )


_PLAN_EXT_ORDER = ("crd/intent", "crd/vehicle", "crd")
