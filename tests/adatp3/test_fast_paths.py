"""The ingest decoder's fast paths give what the plain paths they replace give.

Each fast path of parse / validate / decode (field access, the per-rule field plan of
``validate``, the inlined lat/long arithmetic, ``raw_set``, ``Ctx.position``, the IFF and
distance pre-tests) is compared with a reference kept here: the straightforward code it
replaced. Inputs are the benchmark messages (bench/gen_adatp3.py), the corpus messages (when
../shared/corpora/adatp3 is present) and hypothesis mutations of them.
"""

from __future__ import annotations

import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from conftest import CORPORA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.gen_adatp3 import generate_aco, generate_ato
from gateway.adatp3 import ato as A
from gateway.adatp3 import fields as F
from gateway.adatp3 import validate as V
from gateway.adatp3._syntax import Field, Message, Set, SetKind
from gateway.adatp3.catalogue import FieldDef, SetDef, load_catalogue
from gateway.adatp3.decode import Ctx, decode_header, raw_set
from gateway.adatp3.parser import parse
from gateway.errors import GatewayError
from gateway.model import RawSet
from gateway.model.geo import GeoPoint


def _texts() -> list[str]:
    out = [generate_ato(1 + i % 5, seed=i) for i in range(12)]
    out += [generate_aco(1 + i % 7, seed=i) for i in range(12)]
    folder = CORPORA / "adatp3"
    if folder.is_dir():
        out += [p.read_text(encoding="utf-8") for p in sorted(folder.glob("*.txt"))]
    return out


TEXTS = _texts()


def _mutate(text: str, k: int, repl: str) -> str:
    """``text`` with the field at index ``k`` (over all ``/``-separated parts) set to ``repl``."""
    parts = text.split("/")
    parts[k % len(parts)] = repl
    return "/".join(parts)


FIELD_TEXT = st.sampled_from(
    ["-", "", " ", " - ", "XYZ", "LATS:999999N0000000E", "3000N01000W", "ORBIT", "5KM", "10",
     "101", "28888", "ACTYP:", "DEPLOC:KXYZ", "ZZ:1", "A" * 40, "120000ZDEC", "FL100-FL200"]
)  # fmt: skip


# -- references: the plain code the fast paths replace ---------------------------------------


def ref_empty(f: Field) -> bool:
    return f.value.strip() in ("", "-")


def ref_get(s: Set, position: int) -> Field | None:
    if 1 <= position <= len(s.fields):
        return s.fields[position - 1]
    return None


def ref_value(s: Set, position: int) -> str | None:
    f = ref_get(s, position)
    if f is None or ref_empty(f):
        return None
    return f.value


class RefChecker(V._Checker):
    """The field checks with ``SetDef.field`` and ``Catalogue.code_list`` called per field."""

    def run_fields(self) -> None:  # the code before the per-rule plan
        for s in self.sets:
            sd = self.cat.sets.get(s.set_id)
            if sd is None or s.kind is not SetKind.LINEAR:
                continue
            fields = s.fields
            last = len(fields)
            while last and ref_empty(fields[last - 1]) and fields[last - 1].descriptor is None:
                last -= 1
            for fd in sd.fields:
                if fd.occ == "M" and (fd.pos > last or ref_empty(fields[fd.pos - 1])):
                    self.add(
                        f"mandatory field {fd.pos} ({fd.name}) has no data",
                        V.R_FIELD_MISSING,
                        s,
                        field=fd.pos if fd.pos <= len(fields) else None,
                        line=s.end_line if fd.pos > len(fields) else None,
                    )
            for pos in range(1, last + 1):
                f = fields[pos - 1]
                fd = sd.field(pos)
                if fd is None:
                    if sd.complete:
                        self.add(
                            f"{s.set_id} has {last} fields; its rule lists {len(sd.fields)}",
                            V.R_FIELD_COUNT,
                            s,
                            field=pos,
                        )
                        break
                    continue
                if ref_empty(f) and f.descriptor is None:
                    continue
                if fd.descriptors:
                    if f.descriptor not in fd.descriptors:
                        want = "/".join(d + ":" for d in fd.descriptors)
                        got = f"{f.descriptor}:" if f.descriptor else "no descriptor"
                        self.add(
                            f"field {pos} ({fd.name}) needs {want}, has {got}",
                            V.R_FIELD_DESCRIPTOR,
                            s,
                            field=pos,
                        )
                        continue
                elif f.descriptor is not None and fd.codes:
                    self.add(
                        f"field {pos} ({fd.name}) takes no descriptor, has {f.descriptor}:",
                        V.R_FIELD_DESCRIPTOR,
                        s,
                        field=pos,
                    )
                    continue
                v = f.value
                if fd.codes and v not in self.cat.code_list(fd.codes, self.dialect):
                    self.add(
                        f"field {pos} ({fd.name}): {v!r} is not a code of {fd.codes} "
                        f"(dialect {self.dialect})",
                        V.R_FIELD_CODE,
                        s,
                        field=pos,
                    )
                    continue
                if fd.max_len is not None and len(v) > fd.max_len:
                    self.add(
                        f"field {pos} ({fd.name}) is {len(v)} characters, at most {fd.max_len}",
                        V.R_FIELD_LENGTH,
                        s,
                        field=pos,
                    )
                if fd.cls is not None and not V._in_class(v, fd.cls):
                    self.add(
                        f"field {pos} ({fd.name}): {v!r} is not of class {fd.cls} "
                        f"({V._CLASS_TEXT.get(fd.cls, fd.cls)})",
                        V.R_FIELD_CLASS,
                        s,
                        field=pos,
                    )


def ref_field_problems(msg: Message, dialect: str = "nato") -> list[tuple[object, ...]]:
    ck = RefChecker(msg, load_catalogue(), dialect)
    ck.run_fields()
    return [(w.rule, w.line, w.column, w.set_id, w.field, w.message) for w in ck.problems]


def field_problems(msg: Message, dialect: str = "nato") -> list[tuple[object, ...]]:
    ck = V._Checker(msg, load_catalogue(), dialect)
    ck.run_fields()
    return [(w.rule, w.line, w.column, w.set_id, w.field, w.message) for w in ck.problems]


def ref_latlon(text: str, unit: str | None = None) -> GeoPoint:
    """parse_latlon through _angle only (no inlined whole-minutes/seconds arithmetic)."""
    t = text.strip().upper()
    m = F._LATLON_RE.match(t)
    assert m is not None
    lat, latf, ns, lon, lonf, ew = m.groups()
    lat_unit = F._LAT_FORMS[len(lat)]
    la = F._angle(lat, latf, 2, lat_unit, ns == "S", "latitude", text, None)
    lo = F._angle(lon, lonf, 3, F._LON_FORMS[len(lon)], ew == "W", "longitude", text, None)
    return GeoPoint(lat=la, lon=lo)


def outcome(fn, *args, **kw):  # type: ignore[no-untyped-def]
    """What ``fn`` gives: its result, or the error it raises (type, text, rule, location)."""
    try:
        return ("ok", fn(*args, **kw))
    except GatewayError as exc:
        return ("err", type(exc), str(exc), exc.rule, exc.line, exc.column, exc.field)
    except ValueError as exc:
        return ("value-error", str(exc))


# -- the comparisons --------------------------------------------------------------------------


def _check_message(text: str) -> None:
    msg = parse(text)
    for s in msg.sets:
        if s.kind is SetKind.LINEAR:
            n = len(s.fields)
            for pos in range(-1, n + 3):
                assert s.get(pos) is ref_get(s, pos)
                assert s.value(pos) == ref_value(s, pos)
            for f in s.fields:
                assert f.empty == ref_empty(f)
        r = raw_set(s)
        assert type(r) is RawSet
        fields = r.fields
        assert r == RawSet(set_id=s.set_id, fields=fields, text=s.text, line=s.line or None)
        assert fields == raw_set(s).fields
    assert field_problems(msg) == ref_field_problems(msg)
    assert field_problems(msg, "any") == ref_field_problems(msg, "any")
    try:
        header = decode_header(msg)
    except GatewayError:
        return
    for strict in (False, True):
        ctx = Ctx(msg, strict, header.period_start)
        ref_ctx = Ctx(msg, strict, header.period_start)
        for s in msg.sets:
            if s.kind is not SetKind.LINEAR:
                continue
            for pos, f in enumerate(s.fields, start=1):
                before = len(msg.warnings)
                got = outcome(ctx.position, s, pos, f)
                got_w = [w.to_dict() for w in msg.warnings[before:]]
                del msg.warnings[before:]
                want = (
                    ("ok", None)
                    if ref_empty(f)
                    else outcome(
                        ref_ctx.typed, s, pos, f, F.parse_position, descriptor=f.descriptor,
                        warn=None,
                    )
                )  # fmt: skip
                want_w = [w.to_dict() for w in msg.warnings[before:]]
                del msg.warnings[before:]
                assert got == want and got_w == want_w, (s.text, pos)
                assert F.parse_iff_token(f.value) == ref_iff(f.value)
                if f.descriptor is None and ref_empty(f):  # the ROUTE pre-test
                    assert not A._is_point(f)
                assert A._is_distance(f.value) == ref_is_distance(f.value)
            if s.set_id == "AMSNDAT":
                ds = A.descriptors(s)
                for key in ("DEPLOC", "ARRLOC"):
                    assert (ds[key][1] if key in ds else None) is s.first(key)


def ref_dtg_parts(
    text: str, *, reference: datetime | None = None, warn: F.Warn = None
) -> F.DtgParts:
    """parse_dtg_parts as it was before the inlined build (kept as the reference)."""
    t = text.strip().upper()
    m = F._DTG_RE.match(t)
    if not m:
        raise F._fail(
            f"not a date-time group: {text!r}", "dtg-format", "DDHHMM[SS]Z[MON[YYYY]]", text
        )
    dd, hh, mi = int(m["dd"]), int(m["hh"]), int(m["mi"])
    ss = int(m["ss"]) if m["ss"] else 0
    zone = m["zone"]
    mon = m["mon"]
    yyyy = m["yyyy"]
    if zone is None:
        if warn is None:
            raise F._fail(f"date-time group {text!r} has no zone letter", "dtg-zone", "Z", text)
        warn(f"date-time group {text!r} has no zone letter; taken as Z", "dtg-zone")
        zone = "Z"
    if yyyy is not None and mon is None:
        raise F._fail(
            f"date-time group {text!r} has a year but no month", "dtg-format", "MON", text
        )
    if mon is not None and mon not in F._MONTH_NO:
        raise F._fail(f"unknown month {mon!r} in {text!r}", "dtg-month", "JAN..DEC", mon)
    if not (1 <= dd <= 31):
        raise F._fail(f"day {dd} out of range in {text!r}", "dtg-range", "01-31", dd)
    end_of_day = hh == 24 and mi == 0 and ss == 0
    if not end_of_day and (hh > 23 or mi > 59 or ss > 59):
        raise F._fail(f"time out of range in {text!r}", "dtg-range", "HH 00-23, MM/SS 00-59", t)
    year: int | None = None
    if yyyy is not None:
        year = int(yyyy)
        if len(yyyy) == 2:
            if warn is None:
                raise F._fail(f"two-digit year in {text!r}", "dtg-year", "YYYY", yyyy)
            warn(f"two-digit year in {text!r} taken as 20{yyyy}", "dtg-year")
            year += 2000
    month = F._MONTH_NO[mon] if mon else None
    offset = timedelta(hours=F._ZONE_OFFSET[zone])

    def build(y: int, mo: int) -> datetime | None:
        if dd > F._days_in_month(y, mo):
            return None
        base = datetime(y, mo, dd, 0 if end_of_day else hh, mi, ss, tzinfo=UTC)
        if end_of_day:
            base += timedelta(days=1)
        return base - offset

    if month is not None and year is not None:
        value = build(year, month)
        if value is None:
            raise F._fail(f"day {dd} does not exist in {mon} {year}", "dtg-range", "valid date", t)
    else:
        if reference is None:
            raise F._fail(
                f"date-time group {text!r} needs a reference period for its "
                + ("year" if month is not None else "month and year"),
                "dtg-reference",
                "DDHHMMZMONYYYY or a message period",
                text,
            )
        ref = reference if reference.tzinfo else reference.replace(tzinfo=UTC)
        cands: list[datetime] = []
        # fast path: the reference's own month (nearest by construction, see the docstring)
        c0 = build(ref.year, month or ref.month) if month in (None, ref.month) else None
        if c0 is not None and (month is not None or abs((c0 - ref).total_seconds()) <= 14 * 86400):
            cands.append(c0)
        elif month is not None:
            for y in (ref.year - 1, ref.year, ref.year + 1):
                c = build(y, month)
                if c is not None:
                    cands.append(c)
        else:
            for k in (-1, 0, 1):
                idx = ref.year * 12 + (ref.month - 1) + k
                c = build(idx // 12, idx % 12 + 1)
                if c is not None:
                    cands.append(c)
        if not cands:
            raise F._fail(
                f"day {dd} fits no month near the reference", "dtg-range", "valid date", t
            )
        value = min(cands, key=lambda c: abs((c - ref).total_seconds()))
    return F.DtgParts(
        value=value,
        has_month=month is not None,
        has_year=year is not None,
        has_seconds=bool(m["ss"]),
    )


def ref_iff(text: str) -> tuple[int, str] | None:
    t = text.strip().upper()
    for mode, rx in F._IFF_RE.items():
        m = rx.match(t)
        if m:
            return mode, m[1]
    return None


def ref_is_distance(v: str) -> bool:
    try:
        F.parse_distance(v)
    except Exception:
        return False
    return True


@pytest.mark.parametrize("k", range(len(TEXTS)))
def test_fast_paths_on_messages(k: int) -> None:
    _check_message(TEXTS[k])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    k=st.integers(0, len(TEXTS) - 1),
    edits=st.lists(st.tuples(st.integers(0, 10_000), FIELD_TEXT), min_size=1, max_size=4),
)
def test_fast_paths_on_mutated_messages(k: int, edits: list[tuple[int, str]]) -> None:
    text = TEXTS[k]
    for at, repl in edits:
        text = _mutate(text, at, repl)
    try:
        parse(text)
    except GatewayError:
        return
    _check_message(text)


@given(
    lat=st.integers(0, 999_999),
    lon=st.integers(0, 9_999_999),
    form=st.sampled_from([(2, 3), (4, 5), (6, 7)]),
    ns=st.sampled_from("NS"),
    ew=st.sampled_from("EW"),
    unit=st.sampled_from([None, "minutes", "seconds"]),
)
def test_latlon_fast_arithmetic_matches_angle(
    lat: int, lon: int, form: tuple[int, int], ns: str, ew: str, unit: str | None
) -> None:
    text = f"{lat % 10 ** form[0]:0{form[0]}d}{ns}{lon % 10 ** form[1]:0{form[1]}d}{ew}"
    got = outcome(F.parse_latlon, text, unit=unit)
    if got[0] == "ok":
        ref = ref_latlon(text)
        assert got[1] == ref
        assert (got[1].lat, got[1].lon) == (ref.lat, ref.lon)  # bit for bit
    elif F._LAT_FORMS[form[0]] == (unit or F._LAT_FORMS[form[0]]):
        # a refusal of the fast path is the one _angle gives
        assert outcome(ref_latlon, text)[:4] == got[:4]


@given(
    fields=st.lists(
        st.tuples(st.integers(1, 9), st.sampled_from("MOC"), st.booleans()), max_size=7
    ),
    probe=st.integers(1, 14),
)
def test_field_plan_matches_setdef_field(fields: list[tuple[int, str, bool]], probe: int) -> None:
    """The plan of any rule (positions unsorted, repeated, with a repeating field anywhere)
    gives SetDef.field at every position."""
    sd = SetDef(
        set_id="X",
        fields=tuple(FieldDef(pos=p, name=f"f{p}", occ=o, repeat=r) for p, o, r in fields),
    )
    table, tail, mandatory = V._plan(sd)
    for pos in range(1, probe + 10):
        want = sd.field(pos)
        got = table[pos - 1] if pos <= len(table) else tail
        assert got is want
    assert mandatory == tuple(fd for fd in sd.fields if fd.occ == "M")


@pytest.mark.parametrize("v", ["", "-", " ", " - ", "\t-", "-\u00a0"])
def test_no_data_is_no_bare_position(v: str) -> None:
    assert ref_empty(Field(text=v, value=v)) and not F.is_position_field(None, v)


def test_field_plan_of_every_catalogue_rule() -> None:
    cat = load_catalogue()
    assert cat.sets
    for sd in cat.sets.values():
        table, tail, _ = V._plan(sd)
        for pos in range(1, len(table) + 5):
            assert (table[pos - 1] if pos <= len(table) else tail) is sd.field(pos)
        assert V._plan(sd) is V._plan(sd)  # planned once


def test_code_sets_are_the_catalogue_lists() -> None:
    cat = load_catalogue()
    msg = parse("MSGID/ATO/X//\n")
    for dialect in cat.dialects:
        ck = V._Checker(msg, cat, dialect)
        for name in cat.codes:
            assert ck.code_set(name) == cat.code_list(name, dialect)


DTG_TEXT = st.builds(
    lambda dd, hh, mi, ss, zone, mon, year: f"{dd:02d}{hh:02d}{mi:02d}{ss}{zone}{mon}{year}",
    st.integers(0, 33),
    st.integers(0, 25),
    st.integers(0, 61),
    st.sampled_from(["", "00", "30", "60"]),
    st.sampled_from(["", "Z", "A", "M", "N", "Y", "J"]),
    st.sampled_from(["", "JAN", "FEB", "DEC", "XYZ"]),
    st.sampled_from(["", "2026", "2024", "26", "0001", "9999"]),
)
REFERENCE = st.one_of(
    st.none(),
    st.datetimes(
        min_value=datetime(1, 3, 1), max_value=datetime(9998, 10, 1), timezones=st.just(UTC)
    ),
    st.datetimes(min_value=datetime(1, 3, 1), max_value=datetime(9998, 10, 1)),
)


@given(text=DTG_TEXT, reference=REFERENCE, lenient=st.booleans())
def test_dtg_matches_the_reference(text: str, reference: datetime | None, lenient: bool) -> None:
    got_w: list[tuple[str, str]] = []
    want_w: list[tuple[str, str]] = []
    got = outcome(
        F.parse_dtg_parts,
        text,
        reference=reference,
        warn=(lambda m, r: got_w.append((m, r))) if lenient else None,
    )
    want = outcome(
        ref_dtg_parts,
        text,
        reference=reference,
        warn=(lambda m, r: want_w.append((m, r))) if lenient else None,
    )
    assert got == want and got_w == want_w
    if want[0] == "ok" and not lenient:
        assert F.parse_dtg(text, reference=reference) == want[1].value


def test_dtg_month_edges_match_the_reference() -> None:
    ref0 = datetime(2026, 12, 31, 6, 0, tzinfo=UTC)
    for days in range(0, 400, 7):
        ref = ref0 + timedelta(days=days)
        for text in ("010300Z", "310000Z", "292400Z", "301200ZFEB", "151200ZJAN", "011200ZDEC"):
            assert outcome(F.parse_dtg_parts, text, reference=ref) == outcome(
                ref_dtg_parts, text, reference=ref
            )
