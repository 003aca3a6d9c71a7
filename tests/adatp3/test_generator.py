"""Canonical text out of a Message: layout, placeholders, errors and the round trip."""

from __future__ import annotations

import pytest

from gateway.adatp3 import Field, Message, Set, SetKind, format_message, message_key, parse
from gateway.errors import EncodeError


def _f(value: str, descriptor: str | None = None) -> Field:
    return Field(text=value, value=value, descriptor=descriptor)


def _msg(*sets: Set) -> Message:
    return Message(sets=list(sets))


def test_placeholders_and_trailing_fields() -> None:
    s = Set(set_id="MSGID", fields=[_f("ACO"), _f("CAOC2"), _f(""), _f("-"), _f("CHG"), _f("")])
    assert format_message(_msg(s)) == "MSGID/ACO/CAOC2/-/-/CHG//\n"
    empty = Set(set_id="RMKS", kind=SetKind.LINEAR, fields=[])
    assert format_message(_msg(Set(set_id="EXER", fields=[_f("-")]), empty)) == "EXER//\nRMKS///\n"


def test_long_set_breaks_after_slash_and_reads_back() -> None:
    pts = [_f(f"38{i:02d}15N1214434W", "LATS") for i in range(12)]
    s = Set(set_id="POLYGON", fields=pts)
    text = format_message(_msg(s))
    lines = text.splitlines()
    assert len(lines) > 1
    assert all(len(ln) <= 69 for ln in lines)
    assert all(ln.endswith("/") for ln in lines)
    assert lines[-1].endswith("//")
    back = parse(text)
    assert back.warnings == []
    assert [f.value for f in back.sets[0].by_descriptor("LATS")] == [f.value for f in pts]


def test_field_longer_than_a_line_is_split_inside_and_joined_back() -> None:
    value = "A" * 100
    text = format_message(_msg(Set(set_id="NAME", fields=[_f(value), _f("X")])))
    assert all(len(ln) <= 69 for ln in text.splitlines())
    back = parse(text)
    assert back.sets[0].fields[0].value == value
    assert {w.rule for w in back.warnings} == {"ADATP3-WRAP-MID-FIELD"}


def test_no_continuation_line_starts_with_a_header_set() -> None:
    fields = [_f("X" * 30), _f("Y" * 30), _f("MSGID"), _f("Z" * 30)]
    text = format_message(_msg(Set(set_id="REF", fields=fields)))
    assert not any(ln.startswith("MSGID/") for ln in text.splitlines())
    back = parse(text)
    assert len(back.sets) == 1 and [f.value for f in back.sets[0].fields] == [
        f.value for f in fields
    ]


@pytest.mark.parametrize(
    ("value", "rule"),
    [
        ("A/B", "ADATP3-FIELD-SEPARATOR"),
        ("A//B", "ADATP3-FIELD-SEPARATOR"),
        ("caf\u00e9", "ADATP3-FIELD-CLASS"),
        ("TAB\tHERE", "ADATP3-FIELD-CLASS"),
        ("BACK\\SLASH", "ADATP3-FIELD-CLASS"),
        ("LINE\nBREAK", "ADATP3-FIELD-CLASS"),
        ("KEY:VALUE", "ADATP3-DESCRIPTOR"),
    ],
)
def test_unwritable_field_values_raise(value: str, rule: str) -> None:
    s = Set(set_id="REF", fields=[_f("A"), _f(value)])
    with pytest.raises(EncodeError) as exc:
        format_message(_msg(s))
    assert exc.value.rule == rule
    assert exc.value.set_id == "REF" and exc.value.field == 2


def test_descriptor_written_as_key_value() -> None:
    s = Set(set_id="ACMID", fields=[_f("ROZ", "ACM"), _f("BEAR", "NAME"), _f("POLYGON")])
    assert format_message(_msg(s)) == "ACMID/ACM:ROZ/NAME:BEAR/POLYGON//\n"
    with pytest.raises(EncodeError) as exc:
        format_message(_msg(Set(set_id="ACMID", fields=[_f("ROZ", "acm")])))
    assert exc.value.rule == "ADATP3-DESCRIPTOR"


def test_free_text_may_hold_slash_and_colon_but_not_double_slash() -> None:
    s = Set(set_id="AMPN", kind=SetKind.FREE_TEXT, free_text="CLASSIFICATION:NATO/UNCLAS")
    assert format_message(_msg(s)) == "AMPN/CLASSIFICATION:NATO/UNCLAS//\n"
    bad = Set(set_id="NARR", kind=SetKind.FREE_TEXT, free_text="SEE HTTP://EXAMPLE")
    with pytest.raises(EncodeError) as exc:
        format_message(_msg(bad))
    assert exc.value.rule == "ADATP3-FIELD-SEPARATOR" and exc.value.set_id == "NARR"


def test_free_text_is_wrapped_at_blanks() -> None:
    words = " ".join(f"WORD{i}" for i in range(40))
    s = Set(set_id="GENTEXT", kind=SetKind.FREE_TEXT, fields=[_f("REMARKS")], free_text=words)
    text = format_message(_msg(s))
    assert text.startswith("GENTEXT/REMARKS/WORD0 WORD1")
    assert all(len(ln) <= 69 for ln in text.splitlines())
    back = parse(text).sets[0]
    assert back.fields[0].value == "REMARKS"
    assert back.free_text is not None and back.free_text.split() == words.split()
    assert message_key(parse(text)) == message_key(_msg(s))


def test_columnar_layout_padded() -> None:
    s = Set(
        set_id="9PKGDAT",
        kind=SetKind.COLUMNAR,
        heading=["PKGID", "MSNNO", "CS"],
        rows=[[_f("AA"), _f("A1001"), _f("VIPER11")], [_f("AA"), _f("A1002"), _f("")]],
    )
    text = format_message(_msg(s))
    assert text.splitlines() == [
        "9PKGDAT",
        "/PKGID/MSNNO/CS",
        "/AA   /A1001/VIPER11",
        "/AA   /A1002//",
    ]
    back = parse(text)
    assert back.warnings == []
    assert message_key(back) == message_key(_msg(s))


def test_columnar_row_too_wide_raises() -> None:
    s = Set(
        set_id="5REFUEL",
        kind=SetKind.COLUMNAR,
        heading=["A", "B"],
        rows=[[_f("X" * 40), _f("Y" * 40)]],
    )
    with pytest.raises(EncodeError) as exc:
        format_message(_msg(s))
    assert exc.value.rule == "ADATP3-LINE-LENGTH"


def test_invalid_set_id_raises() -> None:
    with pytest.raises(EncodeError) as exc:
        format_message(_msg(Set(set_id="bad id", fields=[_f("A")])))
    assert exc.value.rule == "ADATP3-SET-ID"


def test_envelope_written_before_sets() -> None:
    msg = parse("R 121200Z DEC 26\nFM HQ\nBT\nMSGID/GENADMIN/HQ//\nRMKS/OK//\nBT\n")
    text = format_message(msg)
    assert text == "R 121200Z DEC 26\nFM HQ\nBT\nMSGID/GENADMIN/HQ//\nRMKS/OK//\nBT\n"
    assert message_key(parse(text)) == message_key(msg)


ROUND_TRIP_FIXTURE = """\
EXER/BLUE FLAG 26/-//
MSGID/ATO/CAOC1/12/DEC/INI//
AMPN/GENERATED FOR TEST: ONE/TWO/
THREE//
REF/B/DOC/OPNAV WASHINGTON DC//APR96/-//
TIMEFRAM/FROM:130600ZDEC2026/TO:140559ZDEC2026//
5REFUEL
/RCVR CS  /NO/TYP
/DEVIL01  /2 /F16//
GENTEXT/UNIT REMARKS/lower case text, with: colons / and slashes
spread over lines//
ROUTE/-/ICAO:KMRY/-/-/NAME:BEAR/-/-/NAME:TIGER/-/-/NAME:XYM043/-/-/NAME:TIGER/-/-/
NAME:BEAR/-/-/ICAO:KMRY/-//
"""


def test_round_trip_fixture() -> None:
    msg = parse(ROUND_TRIP_FIXTURE)
    text = format_message(msg)
    assert all(len(ln) <= 69 for ln in text.splitlines())
    again = parse(text)
    assert message_key(again) == message_key(msg)
    assert again.warnings == []
    assert format_message(again) == text  # canonical text is a fixed point


# --- property: any Message built in code formats and reads back, or raises EncodeError ----

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_VALUES = st.text("ABZ09 -.,:/()a\u00e9\t", max_size=80)
_IDS = st.sampled_from(["MSGID", "REF", "ACMID", "POLYGON", "X1", "5REFUEL", "GENTEXT", "NARR"])


@st.composite
def _sets(draw: st.DrawFn) -> Set:
    sid = draw(_IDS)
    if sid in ("GENTEXT", "NARR"):
        heading = [_f(draw(st.text("ABC -", max_size=20)))] if sid == "GENTEXT" else []
        return Set(
            set_id=sid,
            kind=SetKind.FREE_TEXT,
            fields=heading,
            free_text=draw(st.text("AB c:/-\n.", max_size=200)),
        )
    if sid[0].isdigit() and draw(st.booleans()):
        width = draw(st.integers(1, 4))
        return Set(
            set_id=sid,
            kind=SetKind.COLUMNAR,
            heading=[draw(st.text("ABC", min_size=1, max_size=6)) for _ in range(width)],
            rows=[
                [_f(draw(st.text("AB1 -", max_size=8))) for _ in range(width)]
                for _ in range(draw(st.integers(0, 3)))
            ],
        )
    fields = [
        _f(draw(_VALUES), draw(st.sampled_from([None, None, "LATS", "USE", "bad"])))
        for _ in range(draw(st.integers(0, 12)))
    ]
    return Set(set_id=sid, fields=fields)


@settings(max_examples=300, deadline=None)
@given(st.lists(_sets(), min_size=1, max_size=6))
def test_built_messages_format_or_refuse(sets: list[Set]) -> None:
    msg = Message(sets=sets)
    try:
        text = format_message(msg)
    except EncodeError as exc:
        assert exc.rule and exc.rule.startswith("ADATP3-") and exc.set_id, exc
        return
    lines = text.splitlines()
    assert all(len(ln) <= 69 for ln in lines), text
    back = parse(text)
    assert message_key(back) == message_key(msg), text
    # only warnings the built message itself calls for: a field longer than a line, a second
    # MSGID, a digit-led set given as fields
    allowed = {"ADATP3-WRAP-MID-FIELD", "ADATP3-MULTI-MESSAGE", "ADATP3-COLUMNAR-LAYOUT"}
    assert not {w.rule for w in back.warnings} - allowed, back.warnings
