"""ATO to missions: tasking tree (both generations), AMSNDAT shapes, MSNACFT, AMSNLOC, GTGTLOC,
ROUTE/6ROUTE, remarks, raw sets, lenient warnings; and model -> text -> model round trips."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from _semantics_util import M, comparable, kept_sets, round_trip
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gateway.adatp3.decode import decode
from gateway.adatp3.encode import encode
from gateway.adatp3.generator import format_message
from gateway.adatp3.outbound import validate_strict
from gateway.adatp3.parser import parse
from gateway.errors import EncodeError, ParseError
from gateway.model import (
    Aircraft,
    AirTaskingOrder,
    GeoPoint,
    IffCodes,
    MessageHeader,
    Mission,
    MissionLocation,
    Place,
    RoutePointRef,
    Target,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
T0 = datetime(2026, 12, 13, 6, 0, tzinfo=UTC)
HEAD = ("MSGID/ATO/CAOC7/42/DEC/INI//", "TIMEFRAM/FROM:130600ZDEC2026/TO:140559ZDEC2026//")


def ato(*sets: str) -> AirTaskingOrder:
    out = decode(M(*HEAD, *sets))
    assert isinstance(out, AirTaskingOrder)
    return out


def test_older_generation_tree() -> None:
    a = ato(
        "TSKCNTRY/GB//",
        "SVCTASK/F//",
        "TASKUNIT/39SQN/ICAO:EGXW//",
        "AMSNDAT/A1/-/-/-/ISR//",
        "TASKUNIT/13SQN/MARHAM//",
        "AMSNDAT/A2/-/-/-/ISR//",
        "SVCTASK/N//",
        "AMSNDAT/A3/-/-/-/ASW//",
        "TSKCNTRY/US//",
        "SVCTASK/F//",
        "TASKUNIT/432WG//",
        "AMSNDAT/A4/-/-/-/RECCE//",
    )
    got = [(m.mission_number, m.country, m.service, m.unit, m.unit_location) for m in a.missions]
    assert got == [
        ("A1", "GB", "F", "39SQN", "ICAO:EGXW"),
        ("A2", "GB", "F", "13SQN", "MARHAM"),
        ("A3", "GB", "N", None, None),
        ("A4", "US", "F", "432WG", None),
    ]
    assert all(m.task_grouping is None for m in a.missions)


def test_newer_generation_tree() -> None:
    a = ato(
        "TSKGRPG/UNIT/USF0001//",
        "TASKUNIT/US/F/UIC:USF0001/MONTEREY/-//",
        "AMSNDAT/N/M1/-/001/MC/ABC-123/AI/-/12H/DCA/DEPLOC:KMRY/-/ARRLOC:KMRY/-//",
        "TSKGRPG/UNIT/UKF0001//",
        "TASKUNIT/UK/F/UIC:UKF0001/MONTEREY/-//",
        "AMSNDAT/N/M2/-/007/MC/ERE-765/AI/-/12H/DCA/DEPLOC:KMRY/-/ARRLOC:KMRY/-//",
    )
    m1, m2 = a.missions
    assert (m1.task_grouping, m1.country, m1.service, m1.unit, m1.unit_location) == (
        ("UNIT", "USF0001"),
        "US",
        "F",
        "USF0001",
        "MONTEREY",
    )
    assert (m2.country, m2.unit) == ("UK", "UKF0001")


def test_amsndat_shapes() -> None:
    a = ato(
        "AMSNDAT/0121C/-/AAF/MC/BARCAP/-/-/DEPLOC:LBNA/ARRLOC:LLKA//",
        "AMSNDAT/N/D123HB/-/-/-/SEAD/-/-/DEPLOC:KGZ6/131200ZDEC/ARRLOC:KDZ7/131300ZDEC//",
        "AMSNDAT/N/Mission 01/-/001/MC/ABC-123/AI/-/12H/DCA/DEPLOC:KMRY/-/ARRLOC:KMRY/-//",
        "AMSNDAT/R/X9/AMC9/P1/-/CAS/XCAS/15//",  # 12-field, trailing fields left out
    )
    m9, m12, m14, m12b = a.missions
    assert (m9.mission_number, m9.package_id, m9.mission_commander, m9.primary_mission_type) == (
        "0121C",
        "AAF",
        "MC",
        "BARCAP",
    )
    assert (m9.departure.name, m9.departure.kind, m9.recovery.name, m9.residual_indicator) == (
        "LBNA",
        "ICAO",
        "LLKA",
        None,
    )
    assert (m12.residual_indicator, m12.mission_number, m12.primary_mission_type) == (
        "N",
        "D123HB",
        "SEAD",
    )
    assert m12.departure.time == datetime(2026, 12, 13, 12, tzinfo=UTC)
    assert m12.recovery.time == datetime(2026, 12, 13, 13, tzinfo=UTC)
    assert (m14.mission_number, m14.package_id, m14.comao_id, m14.primary_mission_type) == (
        "Mission 01",
        "001",
        "ABC-123",
        "AI",
    )
    assert (m14.alert_status, m14.mission_role, m14.departure.name) == ("12H", "DCA", "KMRY")
    assert (m12b.amc_mission_number, m12b.secondary_mission_type, m12b.alert_status) == (
        "AMC9",
        "XCAS",
        "15",
    )


def test_amsndat_position_departure() -> None:
    m = ato("AMSNDAT/N/U1/-/-/-/ISR/-/-/DEPLOC:3630N11600W/131800ZDEC/ARRLOC:KINS/-//").missions[0]
    assert m.departure.kind == "POSITION" and m.departure.position == GeoPoint(lat=36.5, lon=-116.0)


@pytest.mark.parametrize(
    ("text", "count", "type_", "desc", "callsign", "iff", "datalink"),
    [
        ("MSNACFT/2/ACTYP:F16A/DEVIL01/2HARM/-/-/-/32202//", 2, "F16A", "ACTYP", "DEVIL01", (None, None, "2202"), []),
        ("MSNACFT/2/ACTYP:A10/HOG07/4A652A2S2/-/101/-/32007//", 2, "A10", "ACTYP", "HOG07", ("01", None, "2007"), []),
        (
            "MSNACFT/4/ACTYP:F15C/EAGLE 21/2IR6RK/BEST/-/27/-/20001/30111//",
            4, "F15C", "ACTYP", "EAGLE 21", (None, "0001", "0111"), ["-", "27"],
        ),
        ("MSNACFT/1/OTHAC:HERMES900/STAR 31//", 1, "HERMES900", "OTHAC", "STAR 31", (None, None, None), []),
    ],
)  # fmt: skip
def test_msnacft_forms(text, count, type_, desc, callsign, iff, datalink) -> None:  # type: ignore[no-untyped-def]
    ac = ato("AMSNDAT/A1/-/-/-/ISR//", text).missions[0].aircraft[0]
    assert (ac.count, ac.type, ac.type_descriptor, ac.callsign) == (count, type_, desc, callsign)
    assert (ac.iff.mode1, ac.iff.mode2, ac.iff.mode3) == iff
    assert ac.datalink == datalink


def test_amsnloc() -> None:
    m = ato(
        "AMSNDAT/A1/-/-/-/ISR//",
        "AMSNLOC/011000ZOCT/011200ZOCT/SEIRAQ/260/1//",
        "AMSNLOC/130800ZDEC/131200ZDEC/ORBIT ALPHA/180-220/2/ORBIT/LATS:363000N1161500W/LATM:3630N11600W/10NM//",
    ).missions[0]
    a, b = m.locations
    assert a.start == datetime(2026, 10, 1, 10, tzinfo=UTC)  # October resolved to the nearest year
    assert (a.name, a.altitude_ft, a.priority, a.points) == ("SEIRAQ", 26000.0, 1, [])
    assert (b.kind, b.altitude_ft, b.upper_altitude_ft, b.radius_m) == (
        "ORBIT",
        18000.0,
        22000.0,
        18520.0,
    )
    assert b.points == [GeoPoint(lat=36.5, lon=-116.25), GeoPoint(lat=36.5, lon=-116.0)]
    assert b.stop == datetime(2026, 12, 13, 12, tzinfo=UTC)


def test_gtgtloc_by_descriptor() -> None:
    t = (
        ato(
            "AMSNDAT/A1/-/-/-/AI//",
            "GTGTLOC/P/TOT:131050ZDEC/NET:131048ZDEC/NLT:131053ZDEC/HANKSVILLE POWER PLANT/ID:XKM021/"
            "NONSHIP:PWRFAC/TGT001/GENERATOR/DMPIK:3822.338N11042.225W/W84/600FT/-/-/2/DESTROY/-//",
        )
        .missions[0]
        .targets[0]
    )
    assert (t.designator, t.name, t.id, t.category) == (
        "P",
        "HANKSVILLE POWER PLANT",
        "XKM021",
        "PWRFAC",
    )
    assert (t.tot, t.net, t.nlt) == (
        datetime(2026, 12, 13, 10, 50, tzinfo=UTC),
        datetime(2026, 12, 13, 10, 48, tzinfo=UTC),
        datetime(2026, 12, 13, 10, 53, tzinfo=UTC),
    )
    assert (t.dmpi_id, t.dmpi_description, t.datum, t.elevation_ft) == (
        "TGT001",
        "GENERATOR",
        "W84",
        600.0,
    )
    assert t.dmpi is not None
    assert t.dmpi.lat == pytest.approx(38 + 22.338 / 60) and t.dmpi.lon == pytest.approx(
        -(110 + 42.225 / 60)
    )
    assert (t.priority, t.objective) == (2, "DESTROY")


def test_target_window_order_is_a_warning_or_an_error() -> None:
    sets = ("AMSNDAT/A1/-/-/-/AI//", "GTGTLOC/P/TOT:131150ZDEC/NET:131148ZDEC/NLT:131123ZDEC/B//")
    msg = M(*HEAD, *sets)
    decode(msg)
    assert [(w.rule, w.line, w.field) for w in msg.warnings] == [("ADATP3-SEM-TGT-WINDOW", 4, 4)]
    with pytest.raises(ParseError) as ei:
        decode(M(*HEAD, *sets), strict=True)
    assert ei.value.rule == "ADATP3-SEM-TGT-WINDOW" and ei.value.line == 4


def test_route_points_and_closing_sets() -> None:
    a = ato(
        "AMSNDAT/A1/-/-/-/AI//",
        "ROUTE/-/ICAO:KMRY/-/-/NAME:BEAR/131000ZDEC/250/363000N1161500W/-/-/ICAO:KMRY/-//",
        "CONTROLA/AWAC/DARKSTAR/PFREQ:251.0/-/NAME:ACP10//",
        "GENTEXT/UNIT REMARKS/NOT A MISSION SET//",
        "NARR/NOT A MISSION SET EITHER//",
    )
    m = a.missions[0]
    assert [(p.kind, p.name) for p in m.route] == [
        ("ICAO", "KMRY"),
        ("NAME", "BEAR"),
        ("POSITION", None),
        ("ICAO", "KMRY"),
    ]
    assert (
        m.route[1].time == datetime(2026, 12, 13, 10, tzinfo=UTC)
        and m.route[1].altitude_ft == 25000.0
    )
    assert m.route[2].position == GeoPoint(lat=36.5, lon=-116.25)
    assert [r.set_id for r in m.raw_sets] == ["AMSNDAT", "ROUTE", "CONTROLA"]
    assert m.raw_sets[2].fields == ["AWAC", "DARKSTAR", "PFREQ:251.0", "-", "NAME:ACP10"]
    assert a.general_text == [("UNIT REMARKS", "NOT A MISSION SET")]
    assert m.remarks == []
    assert [r.set_id for r in a.raw_sets][-2:] == ["GENTEXT", "NARR"]


def test_demo_ato_from_text() -> None:
    msg = parse((EXAMPLES / "demo_ato.txt").read_text(), source="demo_ato.txt", strict=True)
    a = decode(msg, strict=True)
    assert isinstance(a, AirTaskingOrder) and msg.warnings == []
    validate_strict(msg)
    assert [m.mission_number for m in a.missions] == ["UA101", "UA102", "UA201", "UA202"]
    assert a.header.acknowledge and a.header.classification is not None
    m1, m2, m3, m4 = a.missions
    assert m1.remarks == [
        "MAINTAIN ORBIT WITHIN ROZ HAWK. REPORT ON CHANNEL 7/ LINK 16 NET\n12: ACTIVE"
    ]
    assert (m1.aircraft[0].iff.mode1, m1.aircraft[0].iff.mode2, m1.aircraft[0].iff.mode3) == (
        "01",
        "0001",
        "0111",
    )
    assert [loc.name for loc in m1.locations] == ["ORBIT ALPHA", "ORBIT BRAVO"]
    # columnar 6ROUTE: PN / ROUTEPT / TYP / ATIME / TAS / ALT
    assert [(p.name, p.kind) for p in m2.route] == [
        ("ENTRY1", "EP"),
        (None, "POSITION"),
        ("EXIT1", "EP"),
    ]
    assert m2.route[1].altitude_ft == 16000.0 and m2.route[2].time == datetime(
        2026, 12, 13, 14, 30, tzinfo=UTC
    )
    assert m2.targets[0].tot == datetime(2026, 12, 13, 10, 30, tzinfo=UTC)
    assert (m3.country, m3.unit, m3.locations[0].kind, len(m3.locations[0].points)) == (
        "US",
        "432WG",
        "TGTAR",
        4,
    )
    assert m4.aircraft[0].type_descriptor == "OTHAC" and m4.locations[0].radius_m == 9260.0
    assert m4.recovery.time == datetime(2026, 12, 14, 4, tzinfo=UTC)


@pytest.mark.parametrize("name", ["demo_ato.txt"])
def test_example_round_trip(name: str) -> None:
    a = decode(parse((EXAMPLES / name).read_text(), strict=True))
    b = round_trip(a)
    assert comparable(b) == comparable(a)
    assert kept_sets(b) == kept_sets(a)
    c = round_trip(b)
    assert comparable(c) == comparable(b) and kept_sets(c) == kept_sets(b)


def test_encode_refuses_unwritable_data() -> None:
    h = MessageHeader(identifier="ATO", originator="CAOC7", serial="1")
    bad = AirTaskingOrder(header=h, missions=[Mission(mission_number="A/1")])
    with pytest.raises(EncodeError) as ei:
        encode(bad)
    assert ei.value.rule == "ADATP3-GEN-SEPARATOR"
    bad = AirTaskingOrder(
        header=h,
        missions=[
            Mission(
                mission_number="A1", aircraft=[Aircraft(count=1, type="MQ9", callsign="devil 1")]
            )
        ],
    )
    with pytest.raises(EncodeError):
        encode(bad)
    bad = AirTaskingOrder(
        header=h,
        missions=[
            Mission(
                mission_number="A1",
                aircraft=[Aircraft(count=1, type="MQ9", iff=IffCodes(mode3="99999"))],
            )
        ],
    )
    with pytest.raises(EncodeError):
        encode(bad)


# ----------------------------------------------------------------------------- hypothesis

_word = st.text(alphabet="ABCDEFGHJKLMNPQRSTUVWXYZ0123456789", min_size=1, max_size=8)
_name = st.builds(lambda a, b: f"{a} {b}", _word, _word) | _word
_opt = st.none() | _word
_times = st.integers(min_value=0, max_value=24 * 60 - 1).map(lambda m: T0 + timedelta(minutes=m))
_points = st.builds(
    lambda la, lo: GeoPoint(lat=la / 3600, lon=lo / 3600),
    st.integers(-80 * 3600, 80 * 3600),
    st.integers(-179 * 3600, 179 * 3600),
)
_octal4 = st.text(alphabet="01234567", min_size=4, max_size=4)
_iff = st.builds(
    IffCodes,
    mode1=st.none()
    | st.builds(lambda a, b: a + b, st.sampled_from("01234567"), st.sampled_from("0123")),
    mode2=st.none() | _octal4,
    mode3=st.none() | _octal4,
)
_aircraft = st.builds(
    Aircraft,
    count=st.integers(1, 12),
    type=_word,
    type_descriptor=st.sampled_from(["ACTYP", "OTHAC"]),
    callsign=st.none() | _name,
    primary_config=_opt,
    secondary_config=_opt,
    iff=_iff,
)
_location = st.builds(
    MissionLocation,
    kind=st.none() | st.sampled_from(["ORBIT", "TGTAR", "CAPPT"]),
    name=st.none() | _name,
    start=st.none() | _times,
    stop=st.none() | _times,
    altitude_ft=st.none() | st.integers(0, 600).map(lambda h: h * 100.0),
    priority=st.none() | st.integers(1, 9),
    points=st.lists(_points, max_size=4),
    radius_m=st.none() | st.integers(1, 90).map(lambda k: k * 500.0),
)
_target = st.builds(
    Target,
    designator=st.none() | st.sampled_from(["P", "A"]),
    name=st.none() | _name,
    id=_opt,
    category=_opt,
    tot=st.none() | _times,
    dmpi_id=_opt,
    dmpi_description=st.none() | _name,
    dmpi=st.none() | _points,
    datum=st.none() | st.just("W84"),
    elevation_ft=st.none() | st.integers(0, 12000).map(float),
    priority=st.none() | st.integers(1, 3),
    objective=st.none() | _name,
)
_route = st.lists(
    st.builds(
        RoutePointRef,
        kind=st.just("NAME"),
        name=_word,
        time=st.none() | _times,
        altitude_ft=st.none() | st.integers(1, 400).map(lambda h: h * 100.0),
    )
    | st.builds(RoutePointRef, kind=st.just("POSITION"), position=_points),
    max_size=4,
)
_place = st.builds(
    Place, name=st.none() | st.sampled_from(["KINS", "EGXW"]), time=st.none() | _times
).map(
    lambda p: Place(name=p.name, kind="ICAO" if p.name else None, time=p.time if p.name else None)
)


@st.composite
def _missions(draw: st.DrawFn) -> list[Mission]:
    out = []
    newer = draw(st.booleans())  # TSKGRPG/TASKUNIT (newer) or TSKCNTRY/SVCTASK/TASKUNIT
    for i in range(draw(st.integers(1, 4))):
        m = Mission(
            mission_number=f"M{i}{draw(_word)}",
            amc_mission_number=draw(_opt),
            package_id=draw(_opt),
            primary_mission_type=draw(st.sampled_from(["ISR", "RECCE", "CAS"])),
            secondary_mission_type=draw(_opt),
            residual_indicator=draw(st.none() | st.sampled_from(["N", "R"])),
            comao_id=draw(_opt),
            country=draw(st.sampled_from(["GB", "US"])),
            service="F",
            unit=draw(st.sampled_from(["39SQN", "432WG"])),
            departure=draw(_place),
            recovery=draw(_place),
            aircraft=draw(st.lists(_aircraft, min_size=1, max_size=2)),
            locations=draw(st.lists(_location, max_size=2)),
            targets=draw(st.lists(_target, max_size=2)),
            route=draw(_route),
            remarks=draw(st.lists(_name, max_size=2)),
        )
        m.unit_location = draw(st.none() | st.sampled_from(["MONTEREY", "ICAO:KINS"]))
        if newer:
            m.task_grouping = ("UNIT", m.unit or "")
        out.append(m)
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(missions=_missions(), ack=st.booleans())
def test_hypothesis_ato_round_trip(missions: list[Mission], ack: bool) -> None:
    h = MessageHeader(
        identifier="ATO",
        originator="CAOC7",
        serial="42",
        month="DEC",
        acknowledge=ack,
        period_start=T0,
        period_end=T0 + timedelta(hours=23, minutes=59),
    )
    a = AirTaskingOrder(header=h, missions=missions)
    text = format_message(encode(a))
    b = decode(parse(text, strict=True), strict=False)
    assert isinstance(b, AirTaskingOrder)
    # every typed value survives (the decoded model also keeps the sets, which `a` had not)
    assert comparable(b)["missions"] == comparable(a)["missions"]
    assert comparable(b.header) == comparable(a.header)
    c = round_trip(b)
    assert comparable(c) == comparable(b) and kept_sets(c) == kept_sets(b)


def test_newer_header_generation_and_airtask_round_trip() -> None:
    text = "\n".join(
        [
            "OPER/NOBLE EAGLE//",
            "MSGID/ATO/CAOC7/43/DEC/CHG/2//",
            "AKNLDG/YES//",
            "PERIOD/130600ZDEC2026/140559ZDEC2026//",
            "TSKGRPG/UNIT/GBF0039//",
            "TASKUNIT/GB/F/UIC:GBF0039/WADDINGTON//",
            "AMSNDAT/N/UA301/-/-/-/ISR/-/-/DEPLOC:EGXW/131000ZDEC/ARRLOC:EGXW/",
            "131800ZDEC//",
            "MSNACFT/1/ACTYP:MQ9B/PROTECTOR 1/EOIR//",
            "AMSNLOC/131100ZDEC/131700ZDEC/ORBIT DELTA/200/1/ORBIT/",
            "LATS:530000N0003000W//",
        ]
    )
    msg = parse(text + "\n", strict=True)
    a = decode(msg, strict=True)
    assert isinstance(a, AirTaskingOrder)
    assert a.header.operation == "NOBLE EAGLE" and a.header.qualifier_serial == 2
    assert a.header.period_start == T0 and a.missions[0].unit_location == "WADDINGTON"
    out = format_message(encode(a))
    assert "\nPERIOD/130600ZDEC2026/140559ZDEC2026//\n" in out and "TIMEFRAM" not in out
    assert comparable(round_trip(a)) == comparable(a)
    task = decode(parse(text.replace("MSGID/ATO/", "MSGID/FRAGO/") + "\n", strict=True))
    assert type(task).__name__ == "AirTask" and task.missions[0].mission_number == "UA301"
    back = round_trip(task)
    assert comparable(back) == comparable(task) and kept_sets(back) == kept_sets(task)


def test_lenient_notes_on_unusual_layouts() -> None:
    msg = M(
        *HEAD,
        "MSNACFT/1/ACTYP:MQ9B/STRAY 1//",  # before any AMSNDAT
        "TASKCNTRY/GB//",  # the ADT sample's non-standard set name
        "AMSNDAT/X1/-/-/-/ISR/-/-/-/-/-//",  # 11 fields: no known shape
        "MSNACFT/1/MQ9B/HAWK 1/-/-/38208/32202//",  # no ACTYP:, an IFF mode twice, 8 in a code
        "AMSNLOC/131000ZDEC/130900ZDEC/A/200/1/FOO BAR//",  # stop before start, unknown field
        "ROUTE/-/131000ZDEC/NAME:A//",  # a time before any point
    )
    a = decode(msg)
    assert isinstance(a, AirTaskingOrder)
    rules = [w.rule for w in msg.warnings]
    assert rules == [
        "ADATP3-SEM-SEGMENT",
        "ADATP3-SEM-SETNAME",
        "ADATP3-SEM-AMSNDAT-SHAPE",
        "ADATP3-SEM-ACTYP",
        "ADATP3-SEM-IFF-OCTAL",
        "ADATP3-SEM-IFF-REPEAT",
        "ADATP3-SEM-TIME-ORDER",
        "ADATP3-SEM-AMSNLOC-FIELD",
        "ADATP3-SEM-ROUTE",
    ]
    m = a.missions[0]
    assert (m.country, m.mission_number) == ("GB", "X1")
    assert m.aircraft[0].iff.mode3 == "2202"  # the last token of a mode wins
    assert [r.set_id for r in a.raw_sets][-2:] == ["MSNACFT", "TASKCNTRY"]
    for w in msg.warnings:
        assert w.line is not None and w.set_id is not None
