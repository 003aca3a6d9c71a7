"""Typed ADatP-3 fields: every form, its errors, and parse(format(x)) == x."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.adatp3 import fields as F
from gateway.errors import EncodeError, ParseError
from gateway.model import AltitudeReference, GeoPoint, LengthUnit, VerticalLimit

REF = datetime(2016, 7, 28, 0, 1, tzinfo=UTC)


def warnings_sink() -> tuple[list[tuple[str, str]], F.Warn]:
    got: list[tuple[str, str]] = []
    return got, lambda m, r: got.append((m, r))


# ----------------------------------------------------------------------------- DTG


@pytest.mark.parametrize(
    ("text", "ref", "expected"),
    [
        ("280001ZJUL2016", None, datetime(2016, 7, 28, 0, 1, tzinfo=UTC)),
        ("280950ZJUL", REF, datetime(2016, 7, 28, 9, 50, tzinfo=UTC)),
        ("281429Z", REF, datetime(2016, 7, 28, 14, 29, tzinfo=UTC)),
        ("28142930ZJUL2016", None, datetime(2016, 7, 28, 14, 29, 30, tzinfo=UTC)),
        ("2814293Z", None, None),  # 7 digits: not a DTG
        # month end: day 1 after a 31 December reference is next January, next year
        ("010300Z", datetime(2016, 12, 31, 6, tzinfo=UTC), datetime(2017, 1, 1, 3, tzinfo=UTC)),
        ("010300ZJAN", datetime(2016, 12, 31, 6, tzinfo=UTC), datetime(2017, 1, 1, 3, tzinfo=UTC)),
        # a day before the reference in the previous month
        ("302300Z", datetime(2017, 1, 1, 6, tzinfo=UTC), datetime(2016, 12, 30, 23, tzinfo=UTC)),
        ("291200ZFEB2024", None, datetime(2024, 2, 29, 12, tzinfo=UTC)),
        ("282400ZJUL2016", None, datetime(2016, 7, 29, 0, 0, tzinfo=UTC)),
        # military zone letters: B = UTC+2
        ("281200BJUL2016", None, datetime(2016, 7, 28, 10, 0, tzinfo=UTC)),
        ("281200NJUL2016", None, datetime(2016, 7, 28, 13, 0, tzinfo=UTC)),
    ],
)
def test_dtg_forms(text: str, ref: datetime | None, expected: datetime | None) -> None:
    if expected is None:
        with pytest.raises(ParseError) as ei:
            F.parse_dtg(text, reference=ref)
        assert ei.value.rule == "dtg-format"
        return
    assert F.parse_dtg(text, reference=ref) == expected


@pytest.mark.parametrize(
    ("text", "rule"),
    [
        ("321200ZJUL2016", "dtg-range"),
        ("302500ZJUL2016", "dtg-range"),
        ("301260ZJUL2016", "dtg-range"),
        ("300000ZFOO2016", "dtg-month"),
        ("310000ZJUN2016", "dtg-range"),
        ("290000ZFEB2023", "dtg-range"),
        ("280950ZJUL", "dtg-reference"),
        ("280950Z", "dtg-reference"),
        ("2809", "dtg-format"),
        ("280950ZJUL16", "dtg-year"),
        ("280950JUL2016", "dtg-zone"),
        ("280950J", "dtg-format"),  # J (local time) is no zone
    ],
)
def test_dtg_errors(text: str, rule: str) -> None:
    with pytest.raises(ParseError) as ei:
        F.parse_dtg(text)
    assert ei.value.rule == rule
    assert ei.value.got is not None


def test_dtg_lenient_repairs() -> None:
    got, warn = warnings_sink()
    assert F.parse_dtg("230600FEB2007", warn=warn) == datetime(2007, 2, 23, 6, tzinfo=UTC)
    assert F.parse_dtg("230600ZFEB07", warn=warn) == datetime(2007, 2, 23, 6, tzinfo=UTC)
    assert [r for _, r in got] == ["dtg-zone", "dtg-year"]


def test_dtg_parts_record_what_was_given() -> None:
    p = F.parse_dtg_parts("28095930ZJUL", reference=REF)
    assert (p.has_month, p.has_year, p.has_seconds) == (True, False, True)


def test_format_dtg() -> None:
    t = datetime(2016, 7, 28, 9, 50, tzinfo=UTC)
    assert F.format_dtg(t) == "280950ZJUL2016"
    assert F.format_dtg(t, form="DDHHMMZMON") == "280950ZJUL"
    assert F.format_dtg(t, form="DDHHMMZ") == "280950Z"
    assert F.format_dtg(t.replace(second=7)) == "28095007ZJUL2016"
    with pytest.raises(EncodeError):
        F.format_dtg(t.replace(microsecond=5))
    with pytest.raises(EncodeError):
        F.format_dtg(t.replace(second=7), seconds=False)


@settings(max_examples=300, deadline=None)
@given(
    ref=st.datetimes(
        min_value=datetime(1990, 1, 1), max_value=datetime(2090, 1, 1), timezones=st.just(UTC)
    ),
    delta_s=st.integers(min_value=-13 * 86400, max_value=13 * 86400),
)
def test_dtg_near_reference_round_trip(ref: datetime, delta_s: int) -> None:
    t = (ref + timedelta(seconds=delta_s)).replace(microsecond=0)
    text = F.format_dtg_near(t, ref)
    assert F.parse_dtg(text, reference=ref) == t
    # the short forms resolve to the nearest candidate: also without the month
    if t.second == 0 and abs(delta_s) < 14 * 86400:
        assert F.parse_dtg(F.format_dtg(t, form="DDHHMMZ"), reference=ref) == t


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="0123456789ZJULDECABNMY ", max_size=16))
def test_dtg_any_text_parses_or_raises_parse_error(text: str) -> None:
    try:
        out = F.parse_dtg(text, reference=REF)
    except ParseError as exc:
        assert exc.rule
    else:
        assert out.tzinfo is not None


# ----------------------------------------------------------------------------- positions


def test_positions_by_descriptor() -> None:
    p = F.parse_position("383115N1214434W", descriptor="LATS")
    assert p.lat == pytest.approx(38 + 31 / 60 + 15 / 3600)
    assert p.lon == pytest.approx(-(121 + 44 / 60 + 34 / 3600))
    m = F.parse_position("5720N00720W", descriptor="LATM")
    assert (m.lat, m.lon) == (pytest.approx(57 + 20 / 60), pytest.approx(-(7 + 20 / 60)))
    k = F.parse_position("3822.338N11042.225W", descriptor="DMPIK")
    assert (k.lat, k.lon) == (pytest.approx(38 + 22.338 / 60), pytest.approx(-(110 + 42.225 / 60)))
    t = F.parse_position("3822.3381S11042.2252E", descriptor="DMPIT")
    assert (t.lat, t.lon) == (
        pytest.approx(-(38 + 22.3381 / 60)),
        pytest.approx(110 + 42.2252 / 60),
    )
    s = F.parse_position("382215.5N1104230.25W", descriptor="DMPIS")
    assert s.lat == pytest.approx(38 + 22 / 60 + 15.5 / 3600)
    assert s.lon == pytest.approx(-(110 + 42 / 60 + 30.25 / 3600))
    # bare positions by digit count: seconds, minutes, degrees
    assert F.parse_position("151000N0590900E").lat == pytest.approx(15 + 10 / 60)
    assert F.parse_position("2840N08040W").lon == pytest.approx(-(80 + 40 / 60))
    assert F.parse_position("28N080W") == GeoPoint(lat=28.0, lon=-80.0)


def test_mgrs_and_utm() -> None:
    # MGRS 11SKA1234567890 is in zone 11S: about 36.71N 120.22W (south-west corner of the 1 m square)
    p = F.parse_position("11SKA1234567890")
    assert p.lat == pytest.approx(36.7132, abs=1e-3) and p.lon == pytest.approx(-120.2204, abs=1e-3)
    assert F.parse_mgrs("11S KA 12345 67890") == p
    q = F.parse_position("10S5950004130000", descriptor="UTM")
    assert q.lat == pytest.approx(37.3118, abs=1e-3) and q.lon == pytest.approx(-121.9279, abs=1e-3)
    back = F.parse_utm(F.format_utm(q))
    assert back.lat == pytest.approx(q.lat, abs=1e-5) and back.lon == pytest.approx(q.lon, abs=1e-5)
    m = F.parse_mgrs(F.format_mgrs(q))
    assert m.lat == pytest.approx(q.lat, abs=1e-4) and m.lon == pytest.approx(q.lon, abs=1e-4)
    for bad, rule in (("11SKA123", "mgrs-format"), ("99X5950004130000", "utm-range")):
        with pytest.raises(ParseError) as ei:
            F.parse_position(bad, descriptor="MGRS" if rule.startswith("mgrs") else "UTM")
        assert ei.value.rule == rule


@pytest.mark.parametrize(
    ("text", "descriptor", "rule"),
    [
        ("9122N00000E", "LATM", "position-range"),
        ("0000N18100E", "LATM", "position-range"),
        ("3860N12000W", "LATM", "position-range"),
        ("386100N1200000W", "LATS", "position-range"),
        ("3822.33N11042.225W", "DMPIK", "position-decimals"),
        ("3822N11042W", "LATS", "position-format"),
        ("38N120", None, "position-format"),
        ("LATX", "LATS", "position-format"),
        ("3822N11042W", "FOO", "position-descriptor"),
    ],
)
def test_position_errors(text: str, descriptor: str | None, rule: str) -> None:
    with pytest.raises(ParseError) as ei:
        F.parse_position(text, descriptor=descriptor)
    assert ei.value.rule == rule


def test_sixty_seconds_is_repaired_only_when_lenient() -> None:
    # the ICC ACO sample writes LATS:391960N1172341W (60 seconds)
    with pytest.raises(ParseError) as ei:
        F.parse_position("391960N1172341W", descriptor="LATS")
    assert ei.value.rule == "position-range"
    got, warn = warnings_sink()
    p = F.parse_position("391960N1172341W", descriptor="LATS", warn=warn)
    assert p.lat == pytest.approx(39 + 20 / 60)
    assert got and got[0][1] == "position-range"
    with pytest.raises(ParseError):  # 61 seconds is never repaired
        F.parse_position("391961N1172341W", descriptor="LATS", warn=warn)


def test_format_position_picks_an_exact_form() -> None:
    assert F.format_position(F.parse_position("383115N1214434W", descriptor="LATS")) == (
        "LATS",
        "383115N1214434W",
    )
    assert F.format_position(F.parse_position("3822.338N11042.225W", descriptor="DMPIK")) == (
        "LATM",
        "3822.338N11042.225W",
    )
    assert F.format_position(GeoPoint(lat=-0.5, lon=0.25), descriptor="DMPIK") == (
        "DMPIK",
        "0030.000S00015.000E",
    )


@settings(max_examples=400, deadline=None)
@given(
    lat_s=st.integers(min_value=-90 * 3600, max_value=90 * 3600),
    lon_s=st.integers(min_value=-180 * 3600, max_value=180 * 3600),
)
def test_seconds_positions_round_trip_exactly(lat_s: int, lon_s: int) -> None:
    p = F.parse_position(
        F.format_position(GeoPoint(lat=lat_s / 3600, lon=lon_s / 3600))[1], descriptor="LATS"
    )
    q = GeoPoint(lat=lat_s / 3600, lon=lon_s / 3600)
    d, v = F.format_position(q)
    assert F.parse_position(v, descriptor=d) == q
    assert p == q


@settings(max_examples=300, deadline=None)
@given(
    lat=st.floats(min_value=-90, max_value=90, allow_nan=False),
    lon=st.floats(min_value=-180, max_value=180, allow_nan=False),
)
def test_any_position_formats_within_a_third_of_a_metre(lat: float, lon: float) -> None:
    d, v = F.format_position(GeoPoint(lat=lat, lon=lon))
    p = F.parse_position(v, descriptor=d)
    assert abs(p.lat - lat) <= 0.006 / 3600 and abs(p.lon - lon) <= 0.006 / 3600


@settings(max_examples=300, deadline=None)
@given(
    st.text(alphabet="0123456789.NSEW: LATMSK", max_size=24),
    st.sampled_from([None, "LATS", "LATM", "DMPIK"]),
)
def test_any_position_text_parses_or_raises_parse_error(text: str, descriptor: str | None) -> None:
    try:
        p = F.parse_position(text, descriptor=descriptor)
    except ParseError as exc:
        assert exc.rule
    else:
        assert -90 <= p.lat <= 90 and -180 <= p.lon <= 180


# ----------------------------------------------------------------------------- lengths


@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("5.55KM", 5550.0),
        ("15KM", 15000.0),
        ("5NM", 9260.0),
        ("600FT", 182.88),
        ("300M", 300.0),
        ("2SM", 3218.688),
    ],
)
def test_distances(text: str, metres: float) -> None:
    assert F.parse_distance(text) == pytest.approx(metres, abs=1e-9)


def test_distance_errors_and_format() -> None:
    assert F.parse_distance("5.55KM") == 5550.0  # exact, not 5549.999...
    for bad, rule in (
        ("5.5", "distance-unit"),
        ("5XX", "distance-unit"),
        ("KM", "distance-format"),
    ):
        with pytest.raises(ParseError) as ei:
            F.parse_distance(bad)
        assert ei.value.rule == rule
    assert F.format_distance(5550.0) == "5.55KM"
    assert F.format_distance(0.5) == "0.5M"
    assert F.format_distance(9260.0, unit="NM") == "5NM"
    with pytest.raises(EncodeError):
        F.format_distance(-1.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=0, max_value=1e7, allow_nan=False))
def test_distance_round_trip(m: float) -> None:
    assert F.parse_distance(F.format_distance(m)) == m


def test_altitudes() -> None:
    assert F.parse_altitude("FL230") == VerticalLimit(
        value=230.0, unit=LengthUnit.FL, reference=AltitudeReference.FL
    )
    assert F.parse_altitude("260") == VerticalLimit(
        value=26000.0, unit=LengthUnit.FT, reference=AltitudeReference.MSL
    )
    assert F.parse_altitude("600FT").value == 600.0
    assert F.parse_altitude("5000M") == VerticalLimit(
        value=5000.0, unit=LengthUnit.M, reference=AltitudeReference.MSL
    )
    assert F.parse_altitude("050AGL").reference is AltitudeReference.AGL
    assert F.parse_altitude("GL") == VerticalLimit.surface()
    assert F.parse_altitude("UNL") == VerticalLimit.unlimited()
    assert F.parse_altitude("120", bare="feet").value == 120.0
    for bad in ("FL23X", "FL230AGL", "ABC", ""):
        with pytest.raises(ParseError) as ei:
            F.parse_altitude(bad)
        assert ei.value.rule == "altitude-format"


@pytest.mark.parametrize(
    ("text", "lower", "upper"),
    [
        ("FLFL:FL001-FL060", (1.0, "FL", "FL"), (60.0, "FL", "FL")),
        ("BRRA:GL-220AMSL", (0.0, "ft", "SFC"), (22000.0, "ft", "MSL")),
        ("BRFL:MSL-FL100", (0.0, "ft", "MSL"), (100.0, "FL", "FL")),
        ("RAFL:010AGL-FL200", (1000.0, "ft", "AGL"), (200.0, "FL", "FL")),
        ("RARA:010AGL-050AGL", (1000.0, "ft", "AGL"), (5000.0, "ft", "AGL")),
        ("RARA:300MAGL-1500MAMSL", (300.0, "m", "AGL"), (1500.0, "m", "MSL")),
    ],
)
def test_efflevel_forms(text: str, lower: tuple, upper: tuple) -> None:
    lo, hi = F.parse_efflevel(text)
    assert (lo.value, lo.unit.value, lo.reference.value) == lower
    assert (hi.value, hi.unit.value, hi.reference.value) == upper
    prefix, value = F.format_efflevel(lo, hi)
    assert F.parse_efflevel(value, descriptor=prefix) == (lo, hi)
    assert prefix == text.split(":")[0]


@pytest.mark.parametrize(
    ("text", "rule"),
    [
        ("FL001-FL060", "efflevel-form"),  # no prefix
        ("XXXX:FL001-FL060", "efflevel-form"),
        ("FLFL:GL-FL060", "efflevel-form"),  # base reference where a FL is due
        ("BRRA:FL010-220AMSL", "efflevel-form"),
        ("FLFL:FL001", "efflevel-format"),
        ("FLFL:FL100-FL050", "efflevel-order"),
        ("RARA:010-050AGL", "efflevel-reference"),
        ("FLFL:FL100\u2212FL230", "efflevel-format"),
    ],
)
def test_efflevel_errors_strict(text: str, rule: str) -> None:
    with pytest.raises(ParseError) as ei:
        F.parse_efflevel(text)
    assert ei.value.rule == rule


def test_efflevel_lenient_repairs() -> None:
    got, warn = warnings_sink()
    lo, hi = F.parse_efflevel("FLFL:FL100\u2212FL230", warn=warn)
    assert (lo.value, hi.value) == (100.0, 230.0)
    lo, hi = F.parse_efflevel("RARA:010-050AGL", warn=warn)
    assert lo.reference is AltitudeReference.MSL
    assert [r for _, r in got] == ["efflevel-format", "efflevel-reference"]


def test_efflevel_unwritable_pair() -> None:
    with pytest.raises(EncodeError):
        F.format_efflevel(F.parse_altitude("FL100"), F.parse_altitude("050AGL"))


def test_bearings() -> None:
    assert F.parse_bearing("170T") == 170.0
    assert F.parse_bearing("050T") == 50.0
    assert F.format_bearing(50.0) == "050T"
    assert F.format_bearing(170.5) == "170.5T"
    assert F.parse_bearing(F.format_bearing(359.25)) == 359.25
    for bad, rule in (
        ("360T", "bearing-range"),
        ("17X", "bearing-format"),
        ("170M", "bearing-reference"),
    ):
        with pytest.raises(ParseError) as ei:
            F.parse_bearing(bad)
        assert ei.value.rule == rule
    got, warn = warnings_sink()
    assert F.parse_bearing("170", warn=warn) == 170.0 and got[0][1] == "bearing-reference"


def test_frequencies() -> None:
    assert F.parse_frequency("251.0") == 251e6
    assert F.parse_frequency("3.5KHZ") == 3500.0
    assert F.format_frequency(251e6) == "251.0"
    assert F.format_frequency(121.5e6) == "121.5"
    assert F.parse_frequency(F.format_frequency(243.125e6)) == 243.125e6
    with pytest.raises(ParseError):
        F.parse_frequency("GREEN")
    with pytest.raises(EncodeError):
        F.format_frequency(0.0)


def test_iff_tokens() -> None:
    assert F.parse_iff_token("32202") == (3, "2202")
    assert F.parse_iff_token("20001") == (2, "0001")
    assert F.parse_iff_token("101") == (1, "01")
    assert F.parse_iff_token("38208") is None  # 8 is not octal
    assert F.parse_iff_token("27") is None
    assert F.parse_iff_token("104") is None  # mode 1 second digit 0-3
    assert F.format_iff_token(3, "0111") == "30111"
    assert F.parse_iff_code(5, "1A2F") == "1A2F"
    assert F.iff_shaped("38208") == (3, "8208") and F.iff_shaped("32202") == (3, "2202")
    assert F.iff_shaped("3820") is None
    assert F.format_iff_token(3, "8208") == "38208"  # received so: written as received
    with pytest.raises(EncodeError):
        F.format_iff_token(3, "99999")
    with pytest.raises(EncodeError):
        F.format_iff_token(3, "12A4")
    with pytest.raises(ParseError) as ei:
        F.parse_iff_code(2, "12")
    assert ei.value.rule == "iff-format"


def test_callsigns() -> None:
    assert F.parse_callsign("DEVIL01") == "DEVIL01"
    assert F.parse_callsign("EAGLE 21") == "EAGLE 21"
    with pytest.raises(ParseError) as ei:
        F.parse_callsign("devil01")
    assert ei.value.rule == "callsign-format"
    got, warn = warnings_sink()
    assert F.parse_callsign("devil01", warn=warn) == "DEVIL01" and got
    with pytest.raises(ParseError):
        F.parse_callsign("A" * 39)
    with pytest.raises(EncodeError):
        F.format_callsign("BAD/ONE")


def test_locate_fills_only_what_is_missing() -> None:
    err = ParseError("x", rule="r", field=3)
    F.locate(err, source="f.txt", line=4, column=7, set_id="AMSNLOC", field=9)
    assert (err.source, err.line, err.column, err.set_id, err.field) == (
        "f.txt",
        4,
        7,
        "AMSNLOC",
        3,
    )
    assert str(err).startswith("f.txt:4:7: [AMSNLOC/field 3]")
