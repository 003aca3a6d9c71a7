"""From a parsed ADatP-3 :class:`~gateway.adatp3.Message` to the domain model.

``decode_header`` reads what every message carries (EXER/OPER, MSGID, REF, AKNLDG,
TIMEFRAM/PERIOD, classification markings); ``decode`` maps the message by its identifier:

* ``ATO``      -> :class:`gateway.model.AirTaskingOrder` (``gateway.adatp3.ato``)
* ``ACO``      -> :class:`gateway.model.AirspaceControlOrder` (``gateway.adatp3.aco``)
* ``AIRTASK``, ``FRAGO`` -> :class:`gateway.model.AirTask` (missions where AMSNDAT segments exist)
* anything else (MSGCORRCANX, SYS.RRM, RESPONSE, MISREP, ACMREQ...) -> :class:`GenericMessage`.

Strict and lenient: with ``strict=False`` the defects that real producers are known to send and
that can be repaired without guessing (a missing ``/`` before the ACMID shape, inline polygon
points in ACMID, 60 seconds in a LATS position, a DTG without its zone letter, an NLT before
the NET...) become :class:`~gateway.adatp3.Warning_` entries appended to ``msg.warnings``; with
``strict=True`` each raises. A field that cannot be read at all (``LATS:99XX``) is a
:class:`gateway.errors.ParseError` in both modes, naming source, line, column, set, field
position and rule; a message without MSGID is a :class:`gateway.errors.ValidationError`.
Nothing is dropped: every set not modelled is kept as a :class:`gateway.model.RawSet`.
"""

from __future__ import annotations

import dataclasses
import gc
import re
from collections.abc import Callable
from datetime import datetime
from typing import Any, TypeVar

from gateway.errors import GatewayError, ParseError, ValidationError
from gateway.model import (
    AirspaceControlOrder,
    AirTask,
    AirTaskingOrder,
    Classification,
    GenericMessage,
    Level,
    MessageHeader,
    MessageReference,
    Qualifier,
    RawSet,
    highest,
)

from . import fields as F
from ._syntax import _NO_DATA, Field, Message, Set, SetKind, Warning_

T = TypeVar("T")

#: Sets whose content is free text (mirrors the grammar's list).
FREE_TEXT_SETS = frozenset({"AMPN", "NARR", "RMKS", "GENTEXT", "HEADING"})

#: Header sets every message may open with (notes §1.6).
HEADER_SETS = frozenset({"EXER", "OPER", "MSGID", "REF", "AKNLDG", "TIMEFRAM", "PERIOD"})

# Rule identifiers of the semantics (documented in docs/adatp3_semantics.md).
R_NO_MSGID = "ADATP3-SEM-MSGID"
R_QUALIFIER = "ADATP3-SEM-QUALIFIER"
R_MANDATORY = "ADATP3-SEM-MANDATORY"
R_FIELD = "ADATP3-SEM-FIELD"


class Ctx:
    """Decoding context: the message, the mode, the reference time and the warnings sink."""

    __slots__ = ("msg", "reference", "strict")

    def __init__(self, msg: Message, strict: bool, reference: datetime | None = None) -> None:
        self.msg = msg
        self.strict = strict
        self.reference = reference

    # -- reporting --------------------------------------------------------------------------
    def warn(
        self,
        message: str,
        rule: str,
        s: Set | None = None,
        pos: int | None = None,
        f: Field | None = None,
    ) -> None:
        """A repairable defect: raise in strict mode, else record a warning."""
        line = f.line if f is not None and f.line else (s.line if s is not None else None)
        column = f.column if f is not None and f.column else (s.column if s is not None else None)
        if self.strict:
            raise ParseError(
                message,
                source=self.msg.source,
                line=line,
                column=column,
                set_id=s.set_id if s is not None else None,
                field=pos,
                rule=rule,
            )
        self.msg.warnings.append(
            Warning_(
                message=message,
                rule=rule,
                line=line,
                column=column,
                set_id=s.set_id if s is not None else None,
                field=pos,
            )
        )

    def note(self, message: str, rule: str, s: Set | None = None) -> None:
        """Something kept but not modelled: recorded as a warning in both modes (no defect)."""
        strict, self.strict = self.strict, False
        try:
            self.warn(message, rule, s)
        finally:
            self.strict = strict

    def fail(
        self,
        message: str,
        rule: str,
        s: Set | None = None,
        pos: int | None = None,
        f: Field | None = None,
        *,
        expected: object = None,
        got: object = None,
        cls: type[GatewayError] = ParseError,
    ) -> GatewayError:
        line = f.line if f is not None and f.line else (s.line if s is not None else None)
        column = f.column if f is not None and f.column else (s.column if s is not None else None)
        return cls(
            message,
            source=self.msg.source,
            line=line,
            column=column,
            set_id=s.set_id if s is not None else None,
            field=pos,
            rule=rule,
            expected=expected,
            got=got,
        )

    def warner(self, s: Set, pos: int | None, f: Field | None) -> F.Warn:
        if self.strict:
            return None

        def w(message: str, rule: str) -> None:
            self.warn(message, rule, s, pos, f)

        return w

    def locate(self, err: GatewayError, s: Set, pos: int | None, f: Field | None) -> GatewayError:
        return F.locate(
            err,
            source=self.msg.source,
            line=(f.line if f is not None and f.line else s.line),
            column=(f.column if f is not None and f.column else s.column),
            set_id=s.set_id,
            field=pos,
        )

    # -- typed access -----------------------------------------------------------------------
    def typed(
        self, s: Set, pos: int | None, f: Field | None, fn: Callable[..., T], *args: Any, **kw: Any
    ) -> T:
        """``fn(f.value, *args, **kw)`` with ``warn`` wired to this context; errors located."""
        assert f is not None
        try:
            if "warn" in kw:
                kw["warn"] = self.warner(s, pos, f)
            return fn(f.value, *args, **kw)
        except GatewayError as exc:
            raise self.locate(exc, s, pos, f) from None
        except ValueError as exc:  # model invariants (GeoPoint ranges...)
            raise self.fail(str(exc), R_FIELD, s, pos, f, got=f.value) from None

    def dtg(self, s: Set, pos: int | None, f: Field | None) -> datetime | None:
        if f is None:
            return None
        v = f.value
        if v == "-" or not v or v.isspace():
            return None
        try:
            return F.parse_dtg(v, reference=self.reference)
        except GatewayError as exc:
            raise self.locate(exc, s, pos, f) from None

    def position(self, s: Set, pos: int | None, f: Field | None):  # type: ignore[no-untyped-def]
        if f is None:
            return None
        v = f.value
        if v.strip() in _NO_DATA:  # f.empty
            return None
        # typed(s, pos, f, F.parse_position, descriptor=f.descriptor, warn=None), inlined
        try:
            return F.parse_position(v, descriptor=f.descriptor, warn=self.warner(s, pos, f))
        except GatewayError as exc:
            raise self.locate(exc, s, pos, f) from None
        except ValueError as exc:  # model invariants (GeoPoint ranges...)
            raise self.fail(str(exc), R_FIELD, s, pos, f, got=f.value) from None


def field_pos(s: Set, f: Field) -> int:
    """1-based position of field ``f`` in ``s`` (by identity)."""
    for i, g in enumerate(s.fields):
        if g is f:
            return i + 1
    return 0


def descriptors(s: Set) -> dict[str, tuple[int, Field]]:
    """The first field of each descriptor in ``s`` with its 1-based position (one pass)."""
    out: dict[str, tuple[int, Field]] = {}
    for i, f in enumerate(s.fields, start=1):
        d = f.descriptor
        if d is not None and d not in out:
            out[d] = (i, f)
    return out


def value(s: Set, pos: int) -> str | None:
    """Field value at ``pos``; None when absent or ``-``."""
    return s.value(pos)


def raw_set(s: Set) -> RawSet:
    """A set kept verbatim. Linear: the field texts; free text: the heading (GENTEXT) and text;
    columnar: the heading row then each row, each joined with ``/``."""
    kind = s.kind
    if kind is _LINEAR:
        flds = [f.text for f in s.fields]
    elif kind is SetKind.COLUMNAR:
        flds = ["/".join(s.heading)] + ["/".join(c.text for c in row) for row in s.rows]
    elif kind is SetKind.FREE_TEXT:
        if s.set_id == "GENTEXT":
            heading = s.fields[0].text if s.fields else ""
            flds = [heading, s.free_text or ""]
        else:
            flds = [s.free_text or ""]
    else:
        flds = [f.text for f in s.fields]
    if _RAW_SET_PLAIN:
        # RawSet(set_id=..., fields=..., text=..., line=...) without the keyword __init__ (one
        # per set of every message); every attribute of the dataclass is set
        r = _new(RawSet)
        r.set_id = s.set_id
        r.fields = flds
        r.text = s.text
        r.line = s.line or None
        return r
    return RawSet(set_id=s.set_id, fields=flds, text=s.text, line=s.line or None)


_new = object.__new__
_LINEAR = SetKind.LINEAR
#: RawSet is the plain slotted dataclass raw_set fills attribute by attribute (else __init__)
_RAW_SET_PLAIN = (
    tuple(f.name for f in dataclasses.fields(RawSet)) == ("set_id", "fields", "text", "line")
    and not hasattr(RawSet, "__post_init__")
    and hasattr(RawSet, "__slots__")
)


def free_text(s: Set) -> str:
    """The text of a free-text set (without the GENTEXT heading), stripped."""
    if s.free_text is not None:
        return s.free_text.strip()
    if s.set_id == "GENTEXT":
        return "/".join(f.text for f in s.fields[1:]).strip()
    return "/".join(f.text for f in s.fields).strip()


def gentext_heading(s: Set) -> str:
    h = s.fields[0].value.strip() if s.fields else ""
    return "" if h == "-" else h


def is_remark_set(s: Set) -> bool:
    """AMPN/NARR/RMKS holding text (not only a ``-----`` separator or ``-``)."""
    if s.set_id not in ("AMPN", "NARR", "RMKS"):
        return False
    t = free_text(s)
    return bool(t.strip("-").strip())


# --------------------------------------------------------------------------------------------
# Header
# --------------------------------------------------------------------------------------------

_CLASS_RE = re.compile(r"CLASSIFICATION\s*:\s*(.+)", re.IGNORECASE | re.DOTALL)
_REL_RE = re.compile(r"\bREL(?:EASABLE)?\s+TO\s+([A-Z ,]+)")


def classification_from_text(text: str) -> Classification | None:
    """A ``CLASSIFICATION:<marking>`` in free text (NATO ICC puts it in AMPN, notes §1.6) or an
    envelope classification line (``UNCLAS //N02319//``); None when nothing is recognised."""
    m = _CLASS_RE.search(text)
    # the marking runs to the end of the free text (ICC writes it last); line breaks in it are
    # layout (a generator may wrap it), so they are read as blanks
    marking = " ".join((m[1] if m else text).split())
    first = marking.split("/", 1)[0].strip()
    level: Level | None = None
    words = first.upper().split()
    for n in range(len(words), 0, -1):  # longest prefix that is a marking
        try:
            level = Level.parse(" ".join(words[:n]))
            break
        except ValueError:
            continue
    if level is None:
        return None
    rel: list[str] = []
    rm = _REL_RE.search(marking.upper())
    if rm:
        rel = [c for c in re.split(r"[ ,]+", rm[1].strip()) if c]
    system = "NATO" if first.upper().startswith(("NATO", "COSMIC")) else None
    return Classification(level=level, marking=marking, releasable_to=rel, system=system)


def _classification(msg: Message) -> Classification | None:
    found: list[Classification] = []
    for line in msg.envelope:
        t = line.strip()
        if not t or t.startswith("#"):
            continue
        c = classification_from_text(t)
        if c is not None:
            found.append(c)
    for s in msg.sets:
        if s.set_id in FREE_TEXT_SETS and "CLASSIFICATION" in (s.free_text or s.text).upper():
            c = classification_from_text(free_text(s) if s.free_text is not None else s.text)
            if c is not None:
                found.append(c)
    if not found:
        return None
    if len(found) == 1:
        return found[0]
    top = highest(*found)
    top.marking = max(found, key=lambda c: c.level).marking
    return top


def decode_reference(s: Set) -> MessageReference:
    return MessageReference(
        serial_letter=value(s, 1),
        message_type=value(s, 2),
        originator=value(s, 3),
        dtg=value(s, 4),
        serial=value(s, 5),
        special_notation=value(s, 6),
        raw=s.text,
    )


def _period_sets(msg: Message) -> Set | None:
    """The message period: the first TIMEFRAM, or the first PERIOD before any airspace/tasking
    set (a later PERIOD is an airspace period in the newer ACO)."""
    for s in msg.sets:
        if s.set_id == "TIMEFRAM":
            return s
        if s.set_id == "PERIOD":
            return s
        if s.set_id in ("ACMID", "CMID", "ACMSTAT", "CMSTAT", "AMSNDAT", "TSKCNTRY", "TSKGRPG"):
            return None
    return None


def decode_header(msg: Message, *, strict: bool = False) -> MessageHeader:
    """The header of ``msg``: MSGID (identifier, originator, serial, month, qualifier and its
    serial), EXER/OPER, REF list, AKNLDG, TIMEFRAM/PERIOD and the classification markings.

    Raises :class:`ValidationError` without MSGID or its originator."""
    ctx = Ctx(msg, strict)
    msgid = msg.first("MSGID")
    if msgid is None:
        raise ValidationError("message has no MSGID set", source=msg.source, rule=R_NO_MSGID)
    ident = value(msgid, 1)
    orig = value(msgid, 2)
    if ident is None or orig is None:
        raise ctx.fail(
            "MSGID needs its message identifier (field 1) and originator (field 2)",
            R_MANDATORY,
            msgid,
            1 if ident is None else 2,
            cls=ValidationError,
        )
    qualifier: Qualifier | None = None
    q = value(msgid, 5)
    if q is not None:
        try:
            qualifier = Qualifier(q.upper())
        except ValueError:
            ctx.warn(f"unknown MSGID qualifier {q!r}", R_QUALIFIER, msgid, 5, msgid.get(5))
    qser: int | None = None
    qs = value(msgid, 6)
    if qs is not None:
        f6 = msgid.get(6)
        qser = ctx.typed(
            msgid, 6, f6, F.parse_int, rule="ADATP3-SEM-QUALIFIER-SERIAL", lo=0, hi=999
        )
    month = value(msgid, 4)
    if month is not None and month.upper() not in F.MONTHS:
        ctx.warn(
            f"MSGID month {month!r} is not JAN..DEC", "ADATP3-SEM-MONTH", msgid, 4, msgid.get(4)
        )
    header = MessageHeader(
        identifier=ident.upper(),
        originator=orig,
        serial=value(msgid, 3),
        month=month,
        qualifier=qualifier,
        qualifier_serial=qser,
    )
    exer = msg.first("EXER")
    if exer is not None:
        header.exercise = value(exer, 1)
    oper = msg.first("OPER")
    if oper is not None:
        header.operation = value(oper, 1)
    header.references = [decode_reference(s) for s in msg.find("REF")]
    ak = msg.first("AKNLDG")
    if ak is not None:
        a = (value(ak, 1) or "").upper()
        if a not in ("YES", "NO"):
            ctx.warn(
                f"AKNLDG field 1 {a!r} is not YES or NO", "ADATP3-SEM-AKNLDG", ak, 1, ak.get(1)
            )
        header.acknowledge = a == "YES"
    per = _period_sets(msg)
    if per is not None:
        _decode_period(ctx, per, header)
    header.classification = _classification(msg)
    return header


def _decode_period(ctx: Ctx, s: Set, header: MessageHeader) -> None:
    """TIMEFRAM/FROM:/TO:/ASOF: or PERIOD/<start>/<stop>[/<dtg>] with full DTGs."""
    start_f = s.first("FROM")
    stop_f = s.first("TO")
    asof_f = s.first("ASOF")
    if start_f is None and s.fields and s.fields[0].descriptor is None:
        start_f = s.fields[0]
    if stop_f is None and len(s.fields) > 1 and s.fields[1].descriptor is None:
        stop_f = s.fields[1]
    if start_f is not None and not start_f.empty:
        header.period_start = ctx.dtg(s, field_pos(s, start_f), start_f)
        ctx.reference = header.period_start
    if stop_f is not None and not stop_f.empty:
        if F.looks_like_dtg(stop_f.value):
            header.period_end = ctx.dtg(s, field_pos(s, stop_f), stop_f)
        elif len(s.fields) > 2 and not s.fields[2].empty:
            header.period_end = ctx.dtg(s, 3, s.fields[2])  # PERIOD/<start>/<qualifier>/<dtg>
    if asof_f is not None and not asof_f.empty:
        header.as_of = ctx.dtg(s, field_pos(s, asof_f), asof_f)
    if (
        header.period_start is not None
        and header.period_end is not None
        and header.period_end < header.period_start
    ):
        ctx.warn("the message period ends before it starts", "ADATP3-SEM-PERIOD-ORDER", s)


# --------------------------------------------------------------------------------------------
# Dispatch
# --------------------------------------------------------------------------------------------


def decode(
    msg: Message, *, strict: bool = False
) -> AirTaskingOrder | AirspaceControlOrder | AirTask | GenericMessage:
    """The model of ``msg`` by its MSGID identifier (see the module docstring). Warnings of the
    lenient mode are appended to ``msg.warnings``."""
    gc_on = gc.isenabled()
    gc.disable()  # decoding allocates many small objects and frees none (as parse does)
    try:
        return _decode(msg, strict)
    finally:
        if gc_on:
            gc.enable()


def _decode(
    msg: Message, strict: bool
) -> AirTaskingOrder | AirspaceControlOrder | AirTask | GenericMessage:
    header = decode_header(msg, strict=strict)
    ident = header.identifier
    if ident == "ATO":
        from .ato import decode_ato

        return decode_ato(msg, header, strict=strict)
    if ident == "ACO":
        from .aco import decode_aco

        return decode_aco(msg, header, strict=strict)
    if ident in ("AIRTASK", "FRAGO"):
        from .ato import decode_airtask

        return decode_airtask(msg, header, strict=strict)
    return decode_generic(msg, header)


def decode_generic(msg: Message, header: MessageHeader | None = None) -> GenericMessage:
    if header is None:
        header = decode_header(msg)
    return GenericMessage(header=header, raw_sets=[raw_set(s) for s in msg.sets])


def decode_acmreq(msg: Message, *, strict: bool = False) -> AirspaceControlOrder:
    """An ACMREQ read as the airspaces it requests (same ACM blocks as the ACO)."""
    from .aco import decode_aco

    header = decode_header(msg, strict=strict)
    return decode_aco(msg, header, strict=strict)


__all__ = [
    "Ctx",
    "classification_from_text",
    "decode",
    "decode_acmreq",
    "decode_generic",
    "decode_header",
    "decode_reference",
    "descriptors",
    "free_text",
    "raw_set",
]
