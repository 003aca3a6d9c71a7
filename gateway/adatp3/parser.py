"""The ADatP-3 message text grammar: text in, :class:`~gateway.adatp3.Message` out.

``parse`` reads one message (sets, fields and their source positions); ``split_messages``
cuts a file that holds several messages into one text per message. The grammar is written up
in docs/adatp3_grammar.md; the rule identifiers (``ADATP3-...``) used in warnings and errors
are listed there. Where a rule comes from the standard the seed line is cited (STANAG 4586
Ed. 3, Annex B Appendix 2: the ADatP-3 messages are Build 11 messages, seed L17371-L17372);
the grammar itself is not in the seed and follows /work/shared/notes/adatp3.md section 1.
"""

from __future__ import annotations

import dataclasses
import gc
from bisect import bisect_right

from gateway.errors import LimitError, ParseError

from ._lex import (
    BLANK,
    HEADER_STARTS,
    SET,
    SET_OPEN,
    STRAY,
    TRAILER_LINES,
    ends_set,
    scan,
    scan_one,
    set_start,
    valid_set_id,
)
from ._syntax import _NO_DATA, Field, Message, Set, SetKind, Warning_

#: Sets whose content is free text (may hold ``/`` and ``:``; runs up to the closing ``//``).
FREE_TEXT_SETS: frozenset[str] = frozenset({"AMPN", "NARR", "RMKS", "GENTEXT", "HEADING"})

#: Free-text sets that carry one heading field before the text (``GENTEXT/<heading>/<text>//``).
HEADED_FREE_TEXT_SETS: frozenset[str] = frozenset({"GENTEXT"})

#: Free-text sets without a heading field (one-line ones take a fast path).
_PLAIN_FREE: frozenset[str] = FREE_TEXT_SETS - HEADED_FREE_TEXT_SETS

#: Line length a generator must respect; longer lines are accepted on input with a warning.
MAX_LINE = 69

DEFAULT_MAX_BYTES = 4_000_000

# Rule identifiers of the grammar (documented in docs/adatp3_grammar.md).
R_SIZE = "ADATP3-SIZE"
R_ENCODING = "ADATP3-ENCODING"
R_EMPTY = "ADATP3-EMPTY"
R_LINE_LENGTH = "ADATP3-LINE-LENGTH"
R_BLANK_LINE = "ADATP3-BLANK-LINE"
R_STRAY = "ADATP3-STRAY-TEXT"
R_SET_END = "ADATP3-SET-END"
R_WRAP = "ADATP3-WRAP-MID-FIELD"
R_CHARSET = "ADATP3-CHARSET"
R_COLUMNAR = "ADATP3-COLUMNAR-LAYOUT"
R_MULTI = "ADATP3-MULTI-MESSAGE"
R_INDENT = "ADATP3-SET-INDENT"
R_FREE_TEXT = "ADATP3-FREE-TEXT"


class _Sink:
    """Collects grammar warnings, or raises the first one as a ParseError in strict mode."""

    __slots__ = ("source", "strict", "warnings")

    def __init__(self, source: str | None, strict: bool) -> None:
        self.source = source
        self.strict = strict
        self.warnings: list[Warning_] = []

    def __call__(
        self,
        message: str,
        rule: str,
        line: int | None,
        column: int | None = None,
        set_id: str | None = None,
        field: int | None = None,
    ) -> None:
        if self.strict:
            raise ParseError(
                message,
                source=self.source,
                line=line,
                column=column,
                set_id=set_id,
                field=field,
                rule=rule,
            )
        self.warnings.append(
            Warning_(
                message=message, rule=rule, line=line, column=column, set_id=set_id, field=field
            )
        )


_new = object.__new__


def _field(text: str, line: int, column: int) -> Field:
    """One field: ``KEY:value`` when the part before the first ``:`` (blanks around the field
    ignored) is a descriptor (upper-case letters and digits, starting with a letter), else a
    plain value. (Built without the dataclass ``__init__``: this is the hot path of reading
    fields; every attribute of :class:`Field` is set.)"""
    f = _new(Field)
    f.text = text
    f.line = line
    f.column = column
    t = text.strip()
    c = t.find(":")
    if c > 0:
        key = t[:c]
        if key.isalnum() and key.isascii() and key.isupper() and key[0].isalpha():
            f.value = t[c + 1 :].strip()
            f.descriptor = key
            return f
    f.value = t
    f.descriptor = None
    return f


def _field_text(text: str, line: int, column: int) -> Field:
    """A free-text field (no descriptor)."""
    f = _new(Field)
    f.text = text
    f.value = text.strip()
    f.descriptor = None
    f.line = line
    f.column = column
    return f


_fields_slot = Set.fields  # type: ignore[misc]  # the slot descriptor of Set.fields
_get_fields = _fields_slot.__get__  # type: ignore[attr-defined]
_set_fields = _fields_slot.__set__  # type: ignore[attr-defined]


def _split_line(line: str, k: int, lineno: int) -> list[Field]:
    """Fields of the one-line linear set ``line`` whose identifier ends at ``k`` (the first
    ``/``)."""
    end = len(line) - 2 if line[-1] == "/" else len(line.rstrip()) - 2
    fields: list[Field] = []
    if end > k + 1:
        col = k + 2
        add = fields.append
        new = _new
        for p in line[k + 1 : end].split("/"):
            if ":" in p:
                add(_field(p, lineno, col))
            else:
                f = new(Field)
                f.text = p
                f.value = p.strip()
                f.descriptor = None
                f.line = lineno
                f.column = col
                add(f)
            col += len(p) + 1
    return fields


def _split_lines(ls: list[str], line0: int, k: int, closed: bool) -> list[Field] | None:
    """Fields of a linear set over the lines ``ls`` when every line break falls right after a
    ``/`` (the canonical layout), line by line without joining; None otherwise (the caller then
    joins, :func:`_join_fields`). ``k``: the index of the first ``/`` on the first line."""
    fields: list[Field] = []
    add = fields.append
    last = len(ls) - 1
    for idx, ln in enumerate(ls):
        body = ln.rstrip()
        if idx == 0:
            start = k + 1
        else:
            if not body:
                return None
            start = len(ln) - len(ln.lstrip())
        if idx < last:
            if body[-1:] != "/":
                return None
            end = len(body) - 1
        else:
            end = len(body) - 2 if closed else len(body)
        if end < start:
            if idx == 0:
                continue
            return None
        col = start + 1
        lineno = line0 + idx
        for p in body[start:end].split("/"):
            if ":" in p:
                add(_field(p, lineno, col))
            else:
                f = _new(Field)
                f.text = p
                f.value = p.strip()
                f.descriptor = None
                f.line = lineno
                f.column = col
                add(f)
            col += len(p) + 1
    return fields


class _LineSet(Set):
    """A linear set that sat on one source line. It is a :class:`Set` in every respect; its
    fields are split from :attr:`Set.text` the first time they are read (the hot path of
    ``parse`` allocates one object per set instead of one per field)."""

    __slots__ = ("_closed", "_k")
    _closed: bool
    _k: int

    @property  # type: ignore[override]
    def fields(self) -> list[Field]:
        try:
            return _get_fields(self)  # type: ignore[no-any-return]
        except AttributeError:
            f: list[Field] | None
            if self.end_line == self.line and self._closed:
                f = _split_line(self.text, self._k, self.line)
            else:
                ls = self.text.split("\n")
                f = _split_lines(ls, self.line, self._k, self._closed)
                if f is None:
                    f = _join_fields(ls, 0, len(ls) - 1, self.line, self._k, 0, self._closed)
            _set_fields(self, f)
            return f

    @fields.setter
    def fields(self, value: list[Field]) -> None:
        _set_fields(self, value)

    # Set.get / Set.value without the property call once the fields are split (the decoder
    # reads a few hundred fields a message through them).
    def get(self, position: int) -> Field | None:
        try:
            fields = _get_fields(self)
        except AttributeError:
            fields = self.fields
        if 1 <= position <= len(fields):
            return fields[position - 1]  # type: ignore[no-any-return]
        return None

    def value(self, position: int) -> str | None:
        try:
            fields = _get_fields(self)
        except AttributeError:
            fields = self.fields
        if 1 <= position <= len(fields):
            v = fields[position - 1].value
            if v.strip() not in _NO_DATA:  # Field.empty, inlined
                return v  # type: ignore[no-any-return]
        return None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Set):
            return NotImplemented
        return all(getattr(self, n) == getattr(other, n) for n in _SET_FIELD_NAMES)

    __hash__ = None  # type: ignore[assignment]


_SET_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Set))


def _to_text(data: str | bytes, source: str | None) -> str:
    if isinstance(data, str):
        return data
    if isinstance(data, bytes | bytearray | memoryview):
        try:
            return bytes(data).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ParseError(
                "input is not UTF-8 text",
                source=source,
                offset=exc.start,
                rule=R_ENCODING,
            ) from None
    raise ParseError(
        f"input must be text, got {type(data).__name__}", source=source, rule=R_ENCODING
    )


def _check_size(text: str, max_bytes: int, source: str | None) -> None:
    n = len(text)
    if n > max_bytes or (n * 4 > max_bytes and not text.isascii()):
        size = len(text.encode("utf-8", "surrogatepass"))
        if size > max_bytes:
            raise LimitError(
                f"message of {size} bytes is over the limit of {max_bytes} bytes",
                source=source,
                rule=R_SIZE,
                expected=f"<= {max_bytes} bytes",
                got=size,
            )


def _lines(text: str) -> list[str]:
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


#: set identifier -> 1 linear set, 2 free-text or columnar set, 0 not a set identifier
_ID_KINDS: dict[str, int] = {}


def _classify(sid: str) -> int:
    if not valid_set_id(sid):
        kd = 0
    elif sid in FREE_TEXT_SETS or sid[0].isdigit():
        kd = 2
    else:
        kd = 1
    if len(_ID_KINDS) < 4096:
        _ID_KINDS[sid] = kd
    return kd


def _envelope_end(lines: list[str]) -> int:
    """Index of the first set line when the lines before it form a transmission envelope (the
    first set is EXER, OPER or MSGID and no line before it starts a set); else 0."""
    for idx, line in enumerate(lines):
        if set_start(line) is not None:
            return idx if line.lstrip().startswith(HEADER_STARTS) else 0
    return 0


def parse(
    text: str | bytes,
    *,
    source: str | None = None,
    strict: bool = False,
    max_bytes: int = DEFAULT_MAX_BYTES,
) -> Message:
    """Parse one ADatP-3 message.

    ``text`` may use LF or CRLF line ends and may start with a transmission envelope (kept in
    :attr:`Message.envelope`) and end with trailer lines such as ``BT`` (kept in
    :attr:`Message.trailer`). Bytes are decoded as UTF-8.

    Lenient mode (the default) accepts what real producers send and records each departure
    from the grammar as a :class:`Warning_` on ``Message.warnings``: lines over 69 characters,
    blank lines, stray text, a missing ``//``, a linear set wrapped inside a field, characters
    outside the printable ASCII repertoire, a columnar set not laid out in columns, a second
    MSGID. ``strict=True`` raises the first of them as a :class:`ParseError` instead.

    Raises only:

    * :class:`gateway.errors.LimitError` when the text is over ``max_bytes`` bytes (UTF-8);
    * :class:`gateway.errors.ParseError` when the input is not text, holds no set at all, or
      (strict mode) breaks a grammar rule.

    Catalogue rules (set order, mandatory sets, field codes) are checked by
    :func:`gateway.adatp3.validate.validate`, which raises
    :class:`gateway.errors.ValidationError`.
    """
    text = _to_text(text, source)
    _check_size(text, max_bytes, source)
    # The parse allocates many small objects and frees none of them: the cyclic collector
    # would only rescan them (it more than halves the speed on a large ATO).
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _parse(text, source, strict)
    finally:
        if was_enabled:
            gc.enable()


def _parse(text: str, source: str | None, strict: bool) -> Message:
    lines = _lines(text)
    warn = _Sink(source, strict)
    env_end = _envelope_end(lines)
    envelope = [ln.rstrip() for ln in lines[:env_end] if ln.strip()]
    n = len(lines)
    sets: list[Set] = []
    append = sets.append
    blanks: list[int] = []
    stray: list[int] = []
    msgid_seen = False
    new = object.__new__
    linear = SetKind.LINEAR
    kinds = _ID_KINDS
    free_kind = SetKind.FREE_TEXT
    s: Set
    i = env_end
    while i < n:
        line = lines[i]
        k = line.find("/")
        kd = 0
        if k > 0:
            sid = line[:k]
            kd = kinds.get(sid, -1)
            if kd < 0:
                kd = _classify(sid)
        if kd == 1:
            # a linear set (the hot path): its fields are split when first read
            if blanks or stray:
                _flush_gap(warn, lines, blanks, stray)
            if line.endswith("//"):
                j = i
                closed = True
            else:
                j = i
                closed = ends_set(line)
                if not closed:
                    j = i + 1
                    while j < n:
                        nxt = lines[j]
                        if nxt.startswith(HEADER_STARTS):
                            break
                        if nxt.endswith("//") or ends_set(nxt):
                            closed = True
                            break
                        j += 1
                    if not closed:
                        j -= 1
                        while j > i and (not lines[j] or lines[j].isspace()):
                            j -= 1
            for idx in range(i, j + 1):
                ln = lines[idx]
                if len(ln) > MAX_LINE:
                    warn(
                        f"line of {len(ln)} characters is longer than {MAX_LINE}",
                        R_LINE_LENGTH,
                        idx + 1,
                        MAX_LINE + 1,
                    )
                if not (ln.isascii() and ln.isprintable()) or "\\" in ln or "`" in ln:
                    _charset(warn, ln, idx + 1)
            s = new(_LineSet)
            s.set_id = sid
            s.kind = linear
            s.heading = []
            s.rows = []
            s.free_text = None
            s.line = i + 1
            s.end_line = j + 1
            s.column = 1
            s._k = k
            s._closed = closed
            if j == i:
                s.text = line
                if not closed:
                    _linear_checks(sid, lines, i, j, closed, warn)
            else:
                s.text = "\n".join(lines[i : j + 1])
                _linear_checks(sid, lines, i, j, closed, warn)
            i = j + 1
        elif kd == 2 and sid in _PLAIN_FREE and line.endswith("//"):
            # a one-line free-text set (AMPN, NARR, RMKS, HEADING)
            if blanks or stray:
                _flush_gap(warn, lines, blanks, stray)
            if len(line) > MAX_LINE:
                warn(
                    f"line of {len(line)} characters is longer than {MAX_LINE}",
                    R_LINE_LENGTH,
                    i + 1,
                    MAX_LINE + 1,
                )
            if not (line.isascii() and line.isprintable()) or "\\" in line or "`" in line:
                _charset(warn, line, i + 1)
            body = line[k + 1 : -2]
            if "//" in body:
                warn(
                    "free text holds '//' (the end-of-set marker) inside a line",
                    R_FREE_TEXT,
                    i + 1,
                    line.find("//", k + 1) + 1,
                    sid,
                )
            s = new(Set)
            s.set_id = sid
            s.kind = free_kind
            s.heading = []
            s.rows = []
            s.free_text = body
            s.line = s.end_line = i + 1
            s.column = 1
            s.text = line
            s.fields = [_field_text(body, i + 1, k + 2)] if body else []
            i += 1
        else:
            kind, a, b = scan_one(lines, i)
            i = b + 1
            if kind == BLANK:
                blanks.append(a)
                continue
            if kind == STRAY:
                stray.append(a)
                continue
            if blanks or stray:
                _flush_gap(warn, lines, blanks, stray)
            for idx in range(a, b + 1):
                ln = lines[idx]
                if len(ln) > MAX_LINE:
                    warn(
                        f"line of {len(ln)} characters is longer than {MAX_LINE}",
                        R_LINE_LENGTH,
                        idx + 1,
                        MAX_LINE + 1,
                    )
                if not (ln.isascii() and ln.isprintable()) or "\\" in ln or "`" in ln:
                    _charset(warn, ln, idx + 1)
            s = _build(lines, a, b, kind == SET, warn)
        if s.set_id == "MSGID":
            if msgid_seen:
                warn(
                    "a second MSGID: the text holds more than one message (use split_messages)",
                    R_MULTI,
                    s.line,
                    s.column,
                    "MSGID",
                )
            msgid_seen = True
        append(s)

    trailer: list[str] = []
    if stray:
        trailer = [lines[i].rstrip() for i in stray]
        if not sets:
            first_line = stray[0] + 1
            raise ParseError(
                "no ADatP-3 set found (a set is SETID/field/.../field//)",
                source=source,
                line=first_line,
                column=1,
                rule=R_EMPTY,
            )
        for i in stray:
            if lines[i].strip() not in TRAILER_LINES:
                warn(
                    "text after the last set is not a set",
                    R_STRAY,
                    i + 1,
                    1,
                )
    if not sets:
        raise ParseError(
            "no ADatP-3 set found (a set is SETID/field/.../field//)",
            source=source,
            line=env_end + 1,
            column=1,
            rule=R_EMPTY,
        )
    return Message(
        sets=sets,
        envelope=envelope,
        source=source,
        text=text,
        warnings=warn.warnings,
        trailer=trailer,
    )


def _charset(warn: _Sink, line: str, lineno: int) -> None:
    for col, ch in enumerate(line, 1):  # only runs on a line already known to be bad
        if not (ch.isascii() and ch.isprintable()) or ch in "\\`":
            warn(
                f"character {ch!r} is outside the ADatP-3 repertoire (printable ASCII "
                "without \\ and `)",
                R_CHARSET,
                lineno,
                col,
            )
            return


def _flush_gap(warn: _Sink, lines: list[str], blanks: list[int], stray: list[int]) -> None:
    for i in blanks:
        warn("blank line between sets", R_BLANK_LINE, i + 1, 1)
    for i in stray:
        warn(
            f"text outside any set: {lines[i].strip()[:40]!r} (a set starts with SETID/)",
            R_STRAY,
            i + 1,
            1,
        )
    blanks.clear()
    stray.clear()


def _build(lines: list[str], a: int, b: int, closed: bool, warn: _Sink) -> Set:
    """Build the set on ``lines[a..b]`` (any kind, any number of lines)."""
    first = lines[a]
    indent = len(first) - len(first.lstrip())
    lineno = a + 1
    sid = set_start(first)
    assert sid is not None  # the scanner only gives set chunks that start a set
    if indent:
        warn("set identifier is indented", R_INDENT, lineno, 1, sid)
    raw = "\n".join(lines[a : b + 1])
    if sid in FREE_TEXT_SETS:
        return _free_text(sid, lines, a, b, indent, closed, raw, warn)
    if sid[0].isdigit():
        rest = first[indent + len(sid) :].strip()
        if rest in ("", "/", "//"):
            return _columnar(sid, lines, a, b, indent, closed, raw, warn)
        warn(
            "columnar set (identifier starts with a digit) laid out as a linear set",
            R_COLUMNAR,
            lineno,
            indent + 1,
            sid,
        )
        s = _linear(sid, lines, a, b, indent, closed, raw, warn)
        s.kind = SetKind.COLUMNAR
        return s
    return _linear(sid, lines, a, b, indent, closed, raw, warn)


def _linear_checks(sid: str, lines: list[str], a: int, b: int, closed: bool, warn: _Sink) -> None:
    """The grammar warnings of a linear set on ``lines[a..b]`` (its fields are split later)."""
    prev = lines[a]
    for idx in range(a + 1, b + 1):
        ln = lines[idx]
        if not ln or ln.isspace():
            warn("blank line inside a set", R_BLANK_LINE, idx + 1, 1, sid)
            continue
        if not prev.rstrip().endswith("/"):
            warn(
                "set wrapped inside a field (a linear set should break after '/')",
                R_WRAP,
                idx + 1,
                len(ln) - len(ln.lstrip()) + 1,
                sid,
            )
        prev = ln
    if not closed:
        warn("set has no end-of-set marker '//'", R_SET_END, b + 1, len(lines[b]) + 1, sid)


def _join_fields(
    lines: list[str], a: int, b: int, line0: int, sid_len: int, indent: int, closed: bool
) -> list[Field]:
    """Fields of the linear set on ``lines[a..b]``; ``line0`` is the source line number of
    ``lines[a]``.

    The lines are joined first: each line break is deleted together with the indentation
    that follows it (notes/adatp3.md 1.3). A break that falls inside a field (the line does
    not end in ``/``) is joined with one space when either side had blanks there, else with
    nothing, so ``POWER \nPLANT`` reads ``POWER PLANT`` and ``LATS:3831\n15N`` reads
    ``LATS:383115N``.
    """
    pieces: list[str] = []
    offs: list[int] = []  # offset in the joined text where each piece starts
    locs: list[tuple[int, int]] = []  # (line, column) of each piece start
    pos = 0
    for idx in range(a, b + 1):
        ln = lines[idx]
        lineno = line0 + idx - a
        if idx == a:
            piece = ln[indent:].rstrip()
            col0 = indent + 1
        else:
            if not ln or ln.isspace():
                continue
            stripped = ln.lstrip()
            col0 = len(ln) - len(stripped) + 1
            piece = stripped.rstrip()
            if (
                pieces
                and not pieces[-1].endswith("/")
                and (col0 > 1 or lines[idx - 1][-1:].isspace())
            ):
                pieces.append(" ")
                offs.append(pos)
                locs.append((lineno, max(col0 - 1, 1)))
                pos += 1
        pieces.append(piece)
        offs.append(pos)
        locs.append((lineno, col0))
        pos += len(piece)
    joined = "".join(pieces)
    body_end = len(joined) - 2 if closed else len(joined)
    start = sid_len + 1
    fields: list[Field] = []
    if body_end > start:
        p0 = start
        for part in joined[start:body_end].split("/"):
            k = bisect_right(offs, p0) - 1
            ln_no, c0 = locs[k]
            fields.append(_field(part, ln_no, c0 + (p0 - offs[k])))
            p0 += len(part) + 1
    return fields


def _linear(
    sid: str,
    lines: list[str],
    a: int,
    b: int,
    indent: int,
    closed: bool,
    raw: str,
    warn: _Sink,
) -> Set:
    _linear_checks(sid, lines, a, b, closed, warn)
    return Set(
        set_id=sid,
        kind=SetKind.LINEAR,
        fields=_join_fields(lines, a, b, a + 1, len(sid), indent, closed),
        line=a + 1,
        column=indent + 1,
        end_line=b + 1,
        text=raw,
    )


def _free_text(
    sid: str,
    lines: list[str],
    a: int,
    b: int,
    indent: int,
    closed: bool,
    raw: str,
    warn: _Sink,
) -> Set:
    body = raw[indent + len(sid) + 1 :]
    if closed:
        body = body.rstrip()
        body = body[:-2]
    else:
        warn("set has no end-of-set marker '//'", R_SET_END, b + 1, len(lines[b]) + 1, sid)
    lineno = a + 1
    col = indent + len(sid) + 2
    if "//" in body:
        at = raw.find("//", indent + len(sid) + 1)
        at_line = a + raw.count("\n", 0, at)
        at_col = at - (raw.rfind("\n", 0, at) + 1) + 1
        warn(
            "free text holds '//' (the end-of-set marker) inside a line",
            R_FREE_TEXT,
            at_line + 1,
            at_col,
            sid,
        )
    fields: list[Field] = []
    text = body
    if sid in HEADED_FREE_TEXT_SETS:
        # GENTEXT/<heading>/<free text>//: the heading runs to the first '/' on its line.
        # A heading pushed to the next line (blank first line) is found there; a heading line
        # without its closing '/' ends at the line break (lenient, with a warning).
        h_line, h_col, start = lineno, col, 0
        while True:
            nl = body.find("\n", start)
            if nl < 0 or body[start:nl].strip():
                break
            start = nl + 1
            h_line += 1
            h_col = 1
        cut = body.find("/", start)
        nl = body.find("\n", start)
        t_line, t_col = h_line, h_col
        if cut >= 0 and (nl < 0 or cut < nl):
            heading, text = body[start:cut], body[cut + 1 :]
            t_col = h_col + (cut - start) + 1
        elif nl >= 0:
            heading, text = body[start:nl], body[nl + 1 :]
            warn(
                "free-text heading is not closed by '/'",
                R_FREE_TEXT,
                h_line,
                h_col + nl - start,
                sid,
                1,
            )
            t_line, t_col = h_line + 1, 1
        else:
            heading, text = body[start:], ""
        fields.append(Field(text=heading, value=heading.strip(), line=h_line, column=h_col))
        if text:
            fields.append(Field(text=text, value=text.strip(), line=t_line, column=t_col))
    elif text:
        fields.append(Field(text=text, value=text.strip(), line=lineno, column=col))
    return Set(
        set_id=sid,
        kind=SetKind.FREE_TEXT,
        fields=fields,
        free_text=text,
        line=lineno,
        column=indent + 1,
        end_line=b + 1,
        text=raw,
    )


def _columnar(
    sid: str,
    lines: list[str],
    a: int,
    b: int,
    indent: int,
    closed: bool,
    raw: str,
    warn: _Sink,
) -> Set:
    heading: list[str] = []
    rows: list[list[Field]] = []
    got_heading = False
    ended = lines[a].rstrip().endswith("//")
    for idx in range(a + 1, b + 1):
        ln = lines[idx]
        if not ln or ln.isspace():
            warn("blank line inside a columnar set", R_BLANK_LINE, idx + 1, 1, sid)
            continue
        body = ln.rstrip()
        if body.endswith("//"):
            body = body[:-2]
        elif body.endswith("/"):
            body = body[:-1]
        lead = len(body) - len(body.lstrip())
        if body[lead : lead + 1] == "/":
            lead += 1
        else:
            warn("columnar row does not start with '/'", R_COLUMNAR, idx + 1, lead + 1, sid)
        parts = body[lead:].split("/")
        if not got_heading:
            heading = [p.strip() for p in parts]
            got_heading = True
            continue
        col = lead + 1
        row: list[Field] = []
        for p in parts:
            row.append(_field(p, idx + 1, col))
            col += len(p) + 1
        rows.append(row)
    if not closed and not ended:
        warn("set has no end-of-set marker '//'", R_SET_END, b + 1, len(lines[b]) + 1, sid)
    if not got_heading and not ended:
        warn("columnar set without a heading row", R_COLUMNAR, a + 1, indent + 1, sid)
    return Set(
        set_id=sid,
        kind=SetKind.COLUMNAR,
        heading=heading,
        rows=rows,
        line=a + 1,
        column=indent + 1,
        end_line=b + 1,
        text=raw,
    )


def split_messages(text: str | bytes, *, source: str | None = None) -> list[tuple[int, str]]:
    """Cut a text holding one or more messages into ``(start_line, message_text)`` pairs.

    A new message starts at an ``EXER``, ``OPER`` or ``MSGID`` set once the current message has
    had its MSGID. The lines between two messages are shared out this way: blank lines and
    envelope trailer lines (``BT``, ``NNNN``) right after the last set go with the message
    before; everything from the first other line on (the next message's transmission envelope)
    goes with the message after. Line ends come back as LF; ``start_line`` is 1-based and
    points at the first non-blank line of the message in ``text``.
    Raises :class:`ParseError` only when bytes are not UTF-8.
    """
    text = _to_text(text, source)
    lines = _lines(text)
    n = len(lines)
    bounds: list[list[int]] = []  # [start, end] line indexes
    start = 0
    last_end = -1
    have_msgid = False
    for kind, a, b in scan(lines):
        if kind not in (SET, SET_OPEN):
            continue
        sid = set_start(lines[a])
        if sid in ("EXER", "OPER", "MSGID") and have_msgid:
            cut = last_end + 1
            while cut < a and (not lines[cut].strip() or lines[cut].strip() in TRAILER_LINES):
                cut += 1
            # keep the blank lines before the next envelope out of both messages
            prev_end = cut - 1
            bounds.append([start, prev_end])
            start = cut
            have_msgid = False
        if sid == "MSGID":
            have_msgid = True
        last_end = b
    bounds.append([start, n - 1])
    out: list[tuple[int, str]] = []
    for s, e in bounds:
        while s <= e and not lines[s].strip():
            s += 1
        while e >= s and not lines[e].strip():
            e -= 1
        if s > e:
            continue
        out.append((s + 1, "\n".join(lines[s : e + 1]) + "\n"))
    return out


def shift_lines(msg: Message, offset: int) -> Message:
    """Add ``offset`` to every line number of ``msg`` (sets, fields, rows, warnings), e.g. to
    refer to the file a message was cut from by :func:`split_messages` (``offset`` = its start
    line - 1). Returns ``msg``."""
    if not offset:
        return msg
    for s in msg.sets:
        lazy = isinstance(s, _LineSet)
        if lazy:
            try:
                _get_fields(s)
            except AttributeError:
                s.line += offset  # its fields take their line from the set when first read
                s.end_line += offset
                continue
        s.line += offset
        s.end_line += offset
        for f in s.fields:
            f.line += offset
        for row in s.rows:
            for f in row:
                f.line += offset
    for w in msg.warnings:
        if w.line is not None:
            w.line += offset
    return msg


def materialize(msg: Message) -> Message:
    """Split the fields of every set of ``msg`` now (they are otherwise split when first read),
    with the cyclic garbage collector paused: about twice as fast as reading them one set at a
    time on a large message. Returns ``msg``."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        for s in msg.sets:
            s.fields  # noqa: B018 - reading the property splits the fields
    finally:
        if was_enabled:
            gc.enable()
    return msg
