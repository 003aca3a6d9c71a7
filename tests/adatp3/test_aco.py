"""ACO to airspaces: every shape, EFFLEVEL, periods, control points, status sets, the newer
CMID/PERIOD generation, the ICC sample's defects (lenient and strict), and round trips."""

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
from gateway.errors import ParseError, ValidationError
from gateway.model import (
    Airspace,
    AirspaceControlOrder,
    AltitudeReference,
    Circle,
    Corridor,
    GeoPoint,
    Line,
    MessageHeader,
    Orbit,
    Point,
    PolyArc,
    Polygon,
    RadArc,
    Shape,
    TimeWindow,
    VerticalLimit,
)
from gateway.model.geo import LengthUnit

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
HEAD = ("MSGID/ACO/CAOC7/41/DEC/INI//", "ACOID/SLNTHAWK/13A//", "GEODATUM/W84//",
        "PERIOD/130600ZDEC2026/140559ZDEC2026//")  # fmt: skip
T0 = datetime(2026, 12, 13, 6, 0, tzinfo=UTC)


def aco(*sets: str, strict: bool = False) -> AirspaceControlOrder:
    out = decode(M(*HEAD, *sets), strict=strict)
    assert isinstance(out, AirspaceControlOrder)
    return out


def one(*sets: str) -> Airspace:
    a = aco(*sets)
    assert len(a.airspaces) == 1
    return a.airspaces[0]


def test_header_of_the_aco() -> None:
    a = aco("GENTEXT/ACO MANAGEMENT INFORMATION/DAY 1//")
    assert (a.area, a.aco_serial, a.datum) == ("SLNTHAWK", "13A", "W84")
    assert a.header.period_start == T0 and a.general_text == [
        ("ACO MANAGEMENT INFORMATION", "DAY 1")
    ]
    assert [r.set_id for r in a.raw_sets] == ["MSGID", "ACOID", "GEODATUM", "PERIOD", "GENTEXT"]


def test_polygon_and_vertical_band() -> None:
    a = one(
        "ACMID/ACM:ROZ/NAME:CAMP ROBERTS/POLYGON/USE:AAR/USE:BDZ/USE:EC//",
        "GEODATUM/W84//",
        "POLYGON/LATS:383115N1214434W/LATS:382330N1214204W/LATM:3805N12208W//",
        "EFFLEVEL/FLFL:FL001-FL060//",
        "APERIOD/DISCRETE/130700ZDEC/131100ZDEC//",
        "APERIOD/DISCRETE/131400ZDEC/132000ZDEC//",
        "NARR/--------//",
    )
    assert (a.acm_type, a.name, a.identifier_kind, a.usages) == (
        "ROZ",
        "CAMP ROBERTS",
        "NAME",
        ["AAR", "BDZ", "EC"],
    )
    assert a.shape is Shape.POLYGON and a.datum == "W84" and a.admits("ec")
    assert isinstance(a.geometry, Polygon) and len(a.geometry.points) == 3
    assert a.geometry.points[2] == GeoPoint(lat=38 + 5 / 60, lon=-(122 + 8 / 60))
    assert a.lower == VerticalLimit(value=1.0, unit=LengthUnit.FL, reference=AltitudeReference.FL)
    assert a.upper is not None and a.upper.metres == pytest.approx(6000 * 0.3048)
    assert a.efflevel == "FLFL:FL001-FL060"
    assert [(w.start, w.end) for w in a.periods] == [
        (datetime(2026, 12, 13, 7, tzinfo=UTC), datetime(2026, 12, 13, 11, tzinfo=UTC)),
        (datetime(2026, 12, 13, 14, tzinfo=UTC), datetime(2026, 12, 13, 20, tzinfo=UTC)),
    ]
    assert a.remarks == []  # a dash separator is no remark
    assert [r.set_id for r in a.raw_sets] == [
        "ACMID",
        "GEODATUM",
        "POLYGON",
        "EFFLEVEL",
        "APERIOD",
        "APERIOD",
        "NARR",
    ]


@pytest.mark.parametrize(
    ("sets", "shape", "check"),
    [
        (("ACMID/ACM:ADAREA/NAME:C1/CIRCLE/USE:BDZ//", "CIRCLE/LATS:372145N1151140W/5.55KM//"), Shape.CIRCLE,
         lambda g: isinstance(g, Circle) and g.radius_m == 5550.0),
        (("ACMID/ACM:CORRTE/NAME:BEAR/CORRIDOR/USE:AIRRTE//", "CORRIDOR/5.5KM/LATS:343125N1193525W/LATS:343746N1180536W//"),
         Shape.CORRIDOR, lambda g: isinstance(g, Corridor) and g.width_m == 5500.0 and len(g.points) == 2),
        (("ACMID/ACM:CORRTE/NAME:SAFE LANE/LINE/USE:SL//", "GEOLINE/10KM/LATS:363112N1215614W/LATS:362719N1215247W//"),
         Shape.LINE, lambda g: isinstance(g, Line) and g.width_m == 10000.0 and len(g.points) == 2),
        (("ACMID/ACM:CORRTE/NAME:L2/LINE/USE:SL//", "GEOLINE/LATS:363112N1215614W/LATS:362719N1215247W//"),
         Shape.LINE, lambda g: isinstance(g, Line) and g.width_m is None),
        (("ACMID/ACM:REFPT/NAME:IP1/POINT/USE:UAV//", "APOINT/LATS:364200N1155500W//"), Shape.POINT,
         lambda g: isinstance(g, Point) and g.point == GeoPoint(lat=36.7, lon=-(115 + 55 / 60))),
        (("ACMID/ACM:ROZ/NAME:O1/ORBIT/USE:UAV//", "AORBIT/LATS:151000N0590900E/LATM:1610N06010E/235KM/C//"),
         Shape.ORBIT, lambda g: isinstance(g, Orbit) and g.width_m == 235000.0 and g.alignment == "C"),
        (("ACMID/ACM:ROA/NAME:R1/RADARC/USE:UAV//", "RADARC/151000N0590900E/170T/050T/150KM/350KM//"), Shape.RADARC,
         lambda g: isinstance(g, RadArc) and (g.start_bearing_deg, g.end_bearing_deg, g.inner_radius_m, g.outer_radius_m)
         == (170.0, 50.0, 150000.0, 350000.0)),
        (("ACMID/ACM:ADAREA/NAME:P1/POLYARC/USE:BDZ//", "POLYARC/LATS:363000N1170000W/045T/135T/15KM/LATS:364000N1164000W//"),
         Shape.POLYARC, lambda g: isinstance(g, PolyArc) and g.radius_m == 15000.0 and len(g.points) == 1),
    ],
)  # fmt: skip
def test_shapes(sets, shape, check) -> None:  # type: ignore[no-untyped-def]
    a = one(*sets, "EFFLEVEL/FLFL:FL010-FL020//")
    assert a.shape is shape and check(a.geometry)


def test_track_is_kept_raw() -> None:
    msg = M(*HEAD, "CMID/ACM:AIRCOR/NAME:T1/TRACK/USE:TR//", "AIRTRACK/X/Y/Z//")
    a = decode(msg)
    assert isinstance(a, AirspaceControlOrder)
    s = a.airspaces[0]
    assert s.shape is Shape.TRACK and s.geometry is None and s.raw_sets[1].fields == ["X", "Y", "Z"]
    assert [w.rule for w in msg.warnings] == ["ADATP3-SEM-SHAPE-RAW"]
    # not a defect: strict decoding keeps it too (and notes it)
    msg = M(*HEAD, "CMID/ACM:AIRCOR/NAME:T1/TRACK/USE:TR//", "AIRTRACK/X/Y/Z//")
    assert decode(msg, strict=True).airspaces[0].shape is Shape.TRACK  # type: ignore[union-attr]
    assert [w.rule for w in msg.warnings] == ["ADATP3-SEM-SHAPE-RAW"]


def test_periods_forms() -> None:
    a = one(
        "ACMID/ACM:ROZ/NAME:P/POLYGON/USE:UAV//",
        "APERIOD/INTERVAL/130600ZDEC/UFN/DAILY/12HR//",
        "APERIOD/DISCRETE/130600ZDEC/NLT/131200ZDEC//",
        "APERIOD/DISCRETE/130600ZDEC/UNK//",
    )
    w1, w2, w3 = a.periods
    assert (w1.mode, w1.end, w1.stop_qualifier, w1.interval, w1.duration) == (
        "INTERVAL",
        None,
        "UFN",
        "DAILY",
        "12HR",
    )
    assert (w2.stop_qualifier, w2.end) == ("NLT", datetime(2026, 12, 13, 12, tzinfo=UTC))
    assert (w3.stop_qualifier, w3.end) == ("UNK", None)


def test_newer_generation_and_status() -> None:
    a = aco(
        "CMSTAT/ADD//",
        "CMID/ACM:ROZ/DESIG:R12/CIRCLE/USE:UAV//",
        "CIRCLE/3000N01000E/5NM//",
        "EFFLEVEL/RARA:010AGL-050AGL//",
        "PERIOD/131000ZDEC/131200ZDEC//",
        "RPERIOD/140600ZDEC/UFN/DAILY/2HR//",
        "CNTRLPT/EP/ENTRY1/LATS:365300N1174800W/FLFL:FL100-FL120//",
        "GENTEXT/PURPOSE/UAS TRAINING//",
        "CMSTAT/DELETE/ROZ OLD/DESIG:X9//",
    )
    r, d1, d2 = a.airspaces
    assert (r.identifier_kind, r.name, r.status, r.shape) == ("DESIG", "R12", "ADD", Shape.CIRCLE)
    assert (
        r.lower is not None
        and r.lower.reference is AltitudeReference.AGL
        and r.lower.value == 1000.0
    )
    assert [(w.mode, w.start) for w in r.periods] == [
        ("DISCRETE", datetime(2026, 12, 13, 10, tzinfo=UTC)),
        ("INTERVAL", datetime(2026, 12, 14, 6, tzinfo=UTC)),
    ]
    cp = r.control_points[0]
    assert (cp.type, cp.name, cp.altitude) == ("EP", "ENTRY1", "FLFL:FL100-FL120")
    assert cp.position is not None and cp.position.lat == pytest.approx(36 + 53 / 60)
    assert r.remarks == ["PURPOSE/UAS TRAINING"]
    assert [(d.name, d.identifier_kind, d.status) for d in (d1, d2)] == [
        ("ROZ OLD", "NAME", "DELETE"),
        ("X9", "DESIG", "DELETE"),
    ]


ICC_DEFECTS = (
    ("ACMID/ACM:ADAREA/NAME:ISABELLA (XA)CIRCLE/USE:BDZ//", "CIRCLE/LATS:355924N1180449W/10.55KM//"),
    ("ACMID/ACM:ROZ/NAME:ABEL EAST MOA, CA/LATS:330200N1144503W/LATS:325100N1144503W/LATS:325100N1150533W//",
     "EFFLEVEL/FLFL:FL001-FL080//"),
    ("ACMID/ACM:ROZ/NAME:A1/POLYGON/USE:DZ//", "POLYGON//LATS:333130N1153203W/LATS:333115N1152648W/LATS:332800N1152003W//"),
    ("ACMID/ACM:ROZ/NAME:A2/POLYGON/USE:DZ//",
     "POLYGON/LATS:333130N1153203W/LATS:344200N1204022WLATS:344200N1203434W/LATS:332800N1152003W//"),
    ("ACMID/ACM:ROZ/NAME:A3/POLYGON/USE:DZ//", "POLYGON/LATS:391960N1172341W/LATS:333115N1152648W/LATS:332800N1152003W//"),
)  # fmt: skip


@pytest.mark.parametrize(
    ("sets", "rules", "check"),
    [
        (ICC_DEFECTS[0], ["ADATP3-SEM-ACMID-SHAPE-JOINED"],
         lambda a: a.name == "ISABELLA (XA)" and a.shape is Shape.CIRCLE and isinstance(a.geometry, Circle)),
        (ICC_DEFECTS[1], ["ADATP3-SEM-ACMID-INLINE-GEOMETRY", "ADATP3-SEM-ACMID-USAGE"],
         lambda a: a.name == "ABEL EAST MOA, CA" and a.shape is Shape.POLYGON and len(a.geometry.points) == 3),
        (ICC_DEFECTS[2], ["ADATP3-SEM-EMPTY-POINT"], lambda a: len(a.geometry.points) == 3),
        (ICC_DEFECTS[3], ["ADATP3-SEM-JOINED-POINTS"], lambda a: len(a.geometry.points) == 4),
        (ICC_DEFECTS[4], ["position-range"], lambda a: a.geometry.points[0].lat == pytest.approx(39 + 20 / 60)),
    ],
)  # fmt: skip
def test_icc_defects_are_repaired_when_lenient(sets, rules, check) -> None:  # type: ignore[no-untyped-def]
    msg = M(*HEAD, *sets)
    a = decode(msg)
    assert isinstance(a, AirspaceControlOrder)
    assert [w.rule for w in msg.warnings] == rules
    assert all(w.line == 5 or w.line == 6 for w in msg.warnings)
    assert check(a.airspaces[0])
    with pytest.raises(ParseError) as ei:
        decode(M(*HEAD, *sets), strict=True)
    assert ei.value.rule == rules[0] and ei.value.set_id in ("ACMID", "POLYGON")


def test_malformed_acm_is_rejected_in_both_modes() -> None:
    for strict in (False, True):
        with pytest.raises(ValidationError) as ei:
            aco("ACMID/ACM:ROZ/POLYGON/USE:UAV//", strict=strict)
        assert ei.value.rule == "ADATP3-SEM-MANDATORY"
        with pytest.raises(ValidationError):
            aco(
                "ACMID/ACM:ROZ/NAME:C/CIRCLE/USE:UAV//",
                "CIRCLE/LATS:355924N1180449W//",
                strict=strict,
            )
        with pytest.raises(ParseError) as ei:
            aco(
                "ACMID/ACM:ROZ/NAME:C/CIRCLE/USE:UAV//",
                "CIRCLE/LATS:35XX24N1180449W/5KM//",
                strict=strict,
            )
        assert (ei.value.line, ei.value.field, ei.value.rule) == (6, 1, "position-format")
        with pytest.raises(ParseError) as ei:
            aco("ACMID/ACM:ROZ/NAME:C/CIRCLE/USE:UAV//", "EFFLEVEL/FLFL:FL010//", strict=strict)
        assert ei.value.rule == "efflevel-format"


@pytest.mark.parametrize("name", ["demo_aco.txt", "demo_aco_chg.txt"])
def test_examples_decode_strictly_and_round_trip(name: str) -> None:
    msg = parse((EXAMPLES / name).read_text(), source=name, strict=True)
    a = decode(msg, strict=True)
    assert isinstance(a, AirspaceControlOrder) and msg.warnings == []
    validate_strict(msg)  # the catalogue's strict rules (NATO code lists)
    b = round_trip(a)
    assert comparable(b) == comparable(a) and kept_sets(b) == kept_sets(a)


def test_demo_aco_values() -> None:
    a = decode(parse((EXAMPLES / "demo_aco.txt").read_text(), strict=True))
    assert isinstance(a, AirspaceControlOrder)
    got = [(s.name, s.acm_type, s.shape.value, s.usages) for s in a.airspaces]
    assert got == [
        ("HAWK", "ROZ", "POLYGON", ["UAV"]),
        ("FALCON", "ROZ", "CIRCLE", ["UAV", "RECCE"]),
        ("VIPER", "CORRTE", "CORRIDOR", ["UAV"]),
        ("ORBIT BRAVO", "ROZ", "ORBIT", ["UAV"]),
        ("RADAR NORTH", "ROZ", "RADARC", ["UAV"]),
        ("RANGE GATE", "ADAREA", "POLYARC", ["BDZ"]),
        ("IP KILO", "REFPT", "POINT", ["UAV"]),
        ("SAFE LANE", "CORRTE", "LINE", ["SL"]),
        ("TEXACO", "ROZ", "ORBIT", ["AAR"]),
    ]
    hawk = a.airspaces[0]
    assert (
        hawk.lower == VerticalLimit.surface()
        and hawk.upper is not None
        and hawk.upper.value == 25000.0
    )
    chg = decode(parse((EXAMPLES / "demo_aco_chg.txt").read_text(), strict=True))
    assert isinstance(chg, AirspaceControlOrder)
    assert chg.header.qualifier is not None and chg.header.qualifier.value == "CHG"
    assert chg.header.key == a.header.key
    assert [(s.name, s.status) for s in chg.airspaces] == [
        ("HAWK", "CHANGE"),
        ("EAGLE", "ADD"),
        ("RANGE GATE", "DELETE"),
    ]


# ----------------------------------------------------------------------------- hypothesis

_pt = st.builds(
    lambda la, lo: GeoPoint(lat=la / 3600, lon=lo / 3600),
    st.integers(-80 * 3600, 80 * 3600),
    st.integers(-179 * 3600, 179 * 3600),
)
_dist = st.integers(1, 400).map(lambda k: k * 250.0)
_brg = st.integers(0, 359).map(float)
_geom = st.one_of(
    st.builds(lambda p: (Shape.POLYGON, Polygon(points=p)), st.lists(_pt, min_size=3, max_size=8)),
    st.builds(lambda c, r: (Shape.CIRCLE, Circle(centre=c, radius_m=r)), _pt, _dist),
    st.builds(lambda p, w: (Shape.CORRIDOR, Corridor(points=p, width_m=w)), st.lists(_pt, min_size=2, max_size=4), _dist),
    st.builds(lambda p, w: (Shape.LINE, Line(points=p, width_m=w)), st.lists(_pt, min_size=2, max_size=4), st.none() | _dist),
    st.builds(lambda p: (Shape.POINT, Point(point=p)), _pt),
    st.builds(lambda a, b, w, al: (Shape.ORBIT, Orbit(start=a, end=b, width_m=w, alignment=al)), _pt, _pt, _dist, st.sampled_from("CLR")),
    st.builds(
        lambda o, b1, b2, r1, r2: (Shape.RADARC, RadArc(origin=o, start_bearing_deg=b1, end_bearing_deg=b2,
                                                        inner_radius_m=min(r1, r2), outer_radius_m=max(r1, r2))),
        _pt, _brg, _brg, _dist, _dist,
    ),
    st.builds(lambda o, b1, b2, r, p: (Shape.POLYARC, PolyArc(origin=o, start_bearing_deg=b1, end_bearing_deg=b2, radius_m=r, points=p)),
              _pt, _brg, _brg, _dist, st.lists(_pt, max_size=3)),
)  # fmt: skip
_fl = st.integers(0, 600).map(
    lambda v: VerticalLimit(value=float(v), unit=LengthUnit.FL, reference=AltitudeReference.FL)
)
_ra = st.builds(
    lambda h, r: VerticalLimit(value=h * 100.0, unit=LengthUnit.FT, reference=r),
    st.integers(1, 600),
    st.sampled_from([AltitudeReference.MSL, AltitudeReference.AGL]),
)
_band = st.one_of(
    st.tuples(_fl, _fl).map(
        lambda t: (min(t, key=lambda v: v.value), max(t, key=lambda v: v.value))
    ),
    st.tuples(st.just(VerticalLimit.surface()), _ra),
    st.tuples(_ra, _fl),
)
_win = st.builds(
    lambda s, d: TimeWindow(start=T0 + timedelta(minutes=s), end=T0 + timedelta(minutes=s + d)),
    st.integers(0, 1200),
    st.integers(1, 600),
) | st.builds(
    lambda s: TimeWindow(start=T0 + timedelta(minutes=s), end=None, stop_qualifier="UFN"),
    st.integers(0, 1200),
)
_word = st.text(alphabet="ABCDEFGHJKLMNPQRSTUVWXYZ0123456789", min_size=1, max_size=10)


@st.composite
def _airspaces(draw: st.DrawFn) -> list[Airspace]:
    out = []
    for i in range(draw(st.integers(1, 5))):
        shape, geom = draw(_geom)
        lo, hi = draw(_band)
        out.append(
            Airspace(
                name=f"A{i} {draw(_word)}",
                acm_type=draw(st.sampled_from(["ROZ", "CORRTE", "ROA", "ADAREA"])),
                usages=draw(
                    st.lists(
                        st.sampled_from(["UAV", "NFA", "RECCE", "BDZ"]), min_size=1, max_size=3
                    )
                ),
                shape=shape,
                geometry=geom,
                lower=lo,
                upper=hi,
                periods=draw(st.lists(_win, min_size=1, max_size=3)),
                remarks=draw(st.lists(_word, max_size=1)),
                datum=draw(st.none() | st.just("W84")),
            )
        )
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(airspaces=_airspaces())
def test_hypothesis_aco_round_trip(airspaces: list[Airspace]) -> None:
    h = MessageHeader(
        identifier="ACO",
        originator="CAOC7",
        serial="41",
        period_start=T0,
        period_end=T0 + timedelta(hours=23),
    )
    a = AirspaceControlOrder(
        header=h, area="SLNTHAWK", aco_serial="13A", datum="W84", airspaces=airspaces
    )
    b = decode(parse(format_message(encode(a)), strict=True), strict=True)
    assert isinstance(b, AirspaceControlOrder)
    ca, cb = comparable(a), comparable(b)
    for x in (ca, cb):
        for s in x["airspaces"]:
            s.pop("efflevel")  # the decoded model also keeps the field text as given
    assert cb["airspaces"] == ca["airspaces"]
    assert (b.area, b.aco_serial, b.datum) == (a.area, a.aco_serial, a.datum)
    c = round_trip(b)
    assert comparable(c) == comparable(b) and kept_sets(c) == kept_sets(b)


def test_newer_generation_round_trip_keeps_its_set_names() -> None:
    text = "\n".join(
        [
            "MSGID/ACO/CAOC7/44/DEC//",
            "ACOID/SLNTHAWK/13B//",
            "PERIOD/130600ZDEC2026/140559ZDEC2026//",
            "CMSTAT/ADD//",
            "CMID/ACM:ROZ/NAME:KESTREL/CIRCLE/USE:UAV//",
            "CIRCLE/LATS:362000N1154000W/10NM//",
            "EFFLEVEL/BRRA:GL-100AGL//",
            "PERIOD/131000ZDEC/131200ZDEC//",
            "RPERIOD/140600ZDEC/UFN/DAILY/2HR//",
            "GENTEXT/PURPOSE/UAS LAUNCH AND RECOVERY//",
        ]
    )
    a = decode(parse(text + "\n", strict=True), strict=True)
    assert isinstance(a, AirspaceControlOrder)
    [k] = a.airspaces
    assert (k.status, k.upper, len(k.periods)) == (
        "ADD",
        VerticalLimit(value=10000.0, unit=LengthUnit.FT, reference=AltitudeReference.AGL),
        2,
    )
    out = format_message(encode(a))
    for line in ("CMSTAT/ADD//", "CMID/ACM:ROZ/NAME:KESTREL/CIRCLE/USE:UAV//", "PERIOD/131000ZDEC/131200ZDEC//",
                 "RPERIOD/140600ZDEC/UFN/DAILY/2HR//"):  # fmt: skip
        assert line in out.splitlines()
    b = round_trip(a)
    assert comparable(b) == comparable(a) and kept_sets(b) == kept_sets(a)


def test_sixty_second_repairs_are_reported_once_per_set() -> None:
    msg = M(*HEAD, "ACMID/ACM:ROZ/NAME:A3/POLYGON/USE:DZ//",
            "POLYGON/LATS:391960N1172341W/LATS:333115N1152660W/LATS:332860N1152003W//")  # fmt: skip
    decode(msg)
    [w] = msg.warnings
    assert (w.rule, w.line, w.field, w.set_id) == ("position-range", 6, 1, "POLYGON")
    assert w.message.startswith("3 positions of POLYGON have 60 seconds")
