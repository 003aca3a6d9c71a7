"""Property tests: any input parses or raises the grammar's own errors; what parses round-trips.

Inputs are generated set-shaped text and mutations of the real messages of
../shared/corpora/adatp3 (those tests skip when the folder is absent).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import CORPORA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gateway.adatp3 import format_message, message_key, parse, split_messages
from gateway.adatp3.validate import validate
from gateway.errors import EncodeError, LimitError, ParseError, ValidationError

ALLOWED = (ParseError, ValidationError, LimitError)

SET_IDS = ["MSGID", "EXER", "OPER", "AMPN", "NARR", "GENTEXT", "HEADING", "RMKS", "REF"]
SET_IDS += ["ACMID", "POLYGON", "AMSNDAT", "5REFUEL", "9PKGDAT", "x", "1", "TSKGRPG"]
FIELD_ALPHABET = "ABCZ019 -.,:()/\t\u00e9`\\aq"


def _corpus_texts() -> list[str]:
    folder = CORPORA / "adatp3"
    if not folder.is_dir():
        return []
    return [p.read_text() for p in sorted(Path(folder).glob("*.txt"))]


CORPUS = _corpus_texts()
needs_corpus = pytest.mark.skipif(not CORPUS, reason="corpora/adatp3 is absent")


@st.composite
def set_lines(draw: st.DrawFn) -> str:
    sid = draw(st.sampled_from(SET_IDS))
    fields = draw(st.lists(st.text(FIELD_ALPHABET, max_size=12), max_size=6))
    body = "/".join(fields)
    end = draw(st.sampled_from(["//", "//", "//", "/", "", "// ", "///"]))
    text = f"{sid}/{body}{end}" if fields or end else sid
    if draw(st.booleans()) and len(text) > 4:
        cut = draw(st.integers(1, len(text) - 1))
        text = text[:cut] + draw(st.sampled_from(["\n", "\n     ", "\r\n"])) + text[cut:]
    return text


@st.composite
def messages(draw: st.DrawFn) -> str:
    parts = draw(st.lists(set_lines(), min_size=0, max_size=12))
    if draw(st.booleans()):
        parts.insert(0, draw(st.sampled_from(["R 121200Z DEC 26", "FM HQ\nBT", "UNCLAS //N1//"])))
    if draw(st.booleans()):
        parts.insert(draw(st.integers(0, len(parts))), draw(st.sampled_from(["", "  ", "BT"])))
    sep = draw(st.sampled_from(["\n", "\r\n"]))
    return sep.join(parts) + draw(st.sampled_from(["", sep]))


def _parse_checked(data: str | bytes, **kw: object) -> None:
    """Parse; on success check the positions, on failure check the error says where and why."""
    try:
        msg = parse(data, **kw)  # type: ignore[arg-type]
    except ALLOWED as exc:
        assert exc.rule and exc.rule.startswith("ADATP3-"), exc
        assert exc.line is not None or exc.offset is not None or exc.rule == "ADATP3-SIZE", exc
        return
    assert msg.sets
    last = 0
    for s in msg.sets:
        assert s.line >= 1 and s.end_line >= s.line >= last, s
        last = s.end_line
        for f in [*s.fields, *(c for r in s.rows for c in r)]:
            assert f.line >= s.line and f.column >= 1, (s, f)
    for w in msg.warnings:
        assert w.rule.startswith("ADATP3-") and w.line is not None and w.line >= 1
    # the catalogue check takes any parsed message: lenient returns, strict raises its own error
    problems = validate(msg)
    assert all(p.rule.startswith("ADATP3-") and p.line and p.set_id for p in problems), problems
    try:
        assert validate(msg, strict=True) == []
        assert problems == []
    except ValidationError as exc:
        assert problems and exc.rule == problems[0].rule and exc.line == problems[0].line


def _round_trip_holds(text: str) -> None:
    try:
        msg = parse(text)
    except ALLOWED:
        return
    rules = {w.rule for w in msg.warnings}
    try:
        out = format_message(msg)
    except EncodeError as exc:
        # Only data the grammar cannot write back may be refused: characters outside the
        # repertoire (the parser warned ADATP3-CHARSET), '//' inside free text (the parser
        # warned ADATP3-FREE-TEXT), a row or heading wider than a line, an envelope that
        # would not read back.
        allowed = {"ADATP3-LINE-LENGTH", "ADATP3-FREE-TEXT", "ADATP3-ENVELOPE"}
        if "ADATP3-CHARSET" in rules:
            allowed.add("ADATP3-FIELD-CLASS")
        if "ADATP3-FREE-TEXT" in rules:
            allowed.add("ADATP3-FIELD-SEPARATOR")
        assert exc.rule in allowed, (text, exc)
        return
    again = parse(out)
    assert message_key(again) == message_key(msg), (text, out)
    assert all(len(ln) <= 69 for ln in out.splitlines()[len(msg.envelope) :]) or any(
        len(ln) > 69 for ln in msg.trailer
    )


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(messages())
def test_generated_text_parses_or_raises_own_errors(text: str) -> None:
    for strict in (False, True):
        _parse_checked(text, strict=strict, max_bytes=2000)
    for _, part in split_messages(text):
        _parse_checked(part)


@settings(max_examples=300, deadline=None)
@given(messages())
def test_generated_text_round_trips(text: str) -> None:
    _round_trip_holds(text)


@settings(max_examples=200, deadline=None)
@given(
    st.binary(max_size=300)
    | st.text(max_size=300)
    | st.text(st.characters(blacklist_categories=()), max_size=100)  # surrogates included
    | st.text("A/-:\n\r ", max_size=200)
)
def test_arbitrary_input(data: bytes | str) -> None:
    _parse_checked(data)
    for strict in (False, True):
        try:
            msg = parse(data, strict=strict)
        except ALLOWED:
            continue
        try:
            out = format_message(msg)
        except EncodeError:
            continue
        assert message_key(parse(out)) == message_key(msg)


def test_not_text_is_a_parse_error() -> None:
    for bad in (None, 12, 3.5, ["MSGID/A//"]):
        with pytest.raises(ParseError) as exc:
            parse(bad)  # type: ignore[arg-type]
        assert exc.value.rule == "ADATP3-ENCODING"


@st.composite
def mutated_corpus(draw: st.DrawFn) -> str:
    text = draw(st.sampled_from(CORPUS)) if CORPUS else ""
    lines = text.split("\n")
    # a window keeps each example small and fast
    a = draw(st.integers(0, max(len(lines) - 1, 0)))
    lines = lines[a : a + draw(st.integers(1, 60))]
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["del", "ins", "dup", "swap", "chr", "cut"]))
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        ln = lines[i]
        if op == "del":
            del lines[i]
        elif op == "dup":
            lines.insert(i, ln)
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "cut" and ln:
            k = draw(st.integers(0, len(ln)))
            lines[i : i + 1] = [ln[:k], ln[k:]]
        elif op == "chr":
            k = draw(st.integers(0, len(ln)))
            ch = draw(st.sampled_from([*"/:-\r\n \t\u00e9ZZ9", "//", ""]))
            lines[i] = ln[:k] + ch + ln[k + 1 :]
        else:
            k = draw(st.integers(0, len(ln)))
            lines[i] = ln[:k] + draw(st.text(FIELD_ALPHABET, max_size=5)) + ln[k:]
    return "\n".join(lines)


@needs_corpus
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_corpus())
def test_mutated_real_messages_parse_or_raise_own_errors(text: str) -> None:
    for strict in (False, True):
        _parse_checked(text, strict=strict)


@needs_corpus
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_corpus())
def test_mutated_real_messages_round_trip(text: str) -> None:
    _round_trip_holds(text)


@needs_corpus
def test_real_messages_round_trip() -> None:
    for text in CORPUS:
        _round_trip_holds(text)
        msg = parse(text)
        assert message_key(parse(format_message(msg))) == message_key(msg)


_BODIES = [
    "AKNLDG/NO//\nTIMEFRAM/FROM:130600ZDEC2026/TO:140559ZDEC2026//\n",
    "GEODATUM/W84//\nAMPN/FREE TEXT: WITH / AND :\nOVER TWO LINES//\n",
    "REF/A/MSG/CAOC1/130600ZDEC/-/-//\n5REFUEL\n/A/B\n/1/2//\n",
]


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["", "EXER/X//\n", "OPER/Y//\n"]),
            st.sampled_from(_BODIES),
            st.sampled_from(["", "\n", "BT\n", "\n\nBT\n\n"]),
            st.sampled_from(["", "R 121200Z DEC 26\nFM HQ\n", "ZNR UUUUU\nBT\nUNCLAS\n"]),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_split_messages_finds_each_message(parts: list[tuple[str, str, str, str]]) -> None:
    texts = []
    for n, (head, body, gap, envelope) in enumerate(parts):
        texts.append(envelope + head + f"MSGID/ATO/CAOC1/{n + 1}/DEC//\n" + body + gap)
    whole = "".join(texts)
    got = split_messages(whole)
    assert len(got) == len(parts)
    for (start, part), original in zip(got, texts, strict=True):
        assert message_key(parse(part)) == message_key(parse(original))
        assert whole.splitlines()[start - 1] == part.splitlines()[0]
