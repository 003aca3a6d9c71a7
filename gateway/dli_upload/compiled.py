"""The compiled codec of one DLI message: one encoder and one decoder per presence vector.

A :class:`MessageCodec` is built by :class:`gateway.dli_upload.database.MessageDatabase` for
each :class:`~gateway.dli_upload.table.MessageDef`; nothing else creates or caches one.

For each presence vector (PV) a message is used with, the codec generates one encoder and one
decoder from the table rows of the present fields, once, and keeps them by PV. They are the only
encode and decode path: there is no interpreted twin. The generated source is readable: each
function is named after the message and PV (``encode_13002_pv00E3FF``), has a ``__qualname__``
(``MessageCodec[#13002].encode_pv00E3FF``) and its source is registered with :mod:`linecache`,
so a traceback shows the generated line, whose comment names the table row (field number, key,
uid and seed line).

Both read and write the whole wrapped message: the encoder packs the 16-byte wrapper (Table
B1-3) and the payload in one ``pack`` and appends the optional checksum that the Message
Properties ask for; the decoder reads wrapper, PV and fields in one
``unpack_from``, checks that the wrapper frames exactly its payload (Message Length, the
optional checksum, the bytes left) and builds the :class:`~gateway.dli_upload.wrapper.DliMessage`,
or returns None so that :mod:`gateway.dli_upload.codec` says what is wrong. A bare payload
(:meth:`MessageCodec.decode`) goes through the same decoder, which then unpacks and returns the
fields alone.

Rules (seed = ../shared/seeds/000_89ddb4f32981ddf5.txt):

* PV first, then the present fields in ascending field number (seed L4376-4383).
* Scaled, BAM and time fields: raw = round(value / LSB); a value that rounds to a count between
  the rounded printed limits is accepted, counts beyond the representable limits are clamped
  to them (seed L3584-3586); BAM +pi wraps to -pi (seed L3586-3590).
* 3- and 5-byte integers are packed as a (signed or unsigned) high byte and a 16- or 32-bit
  low part, so ``high << 16 | low`` is the two's complement value.
* Decoding does not range-check (seed L4370-4375 leaves it to the receiver).
"""

from __future__ import annotations

import dataclasses
import linecache
import math
import operator
import struct
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from gateway.errors import DecodeError, EncodeError

from .table import FieldDef, FieldKind, MessageDef
from .wrapper import (
    ACK_BIT,
    ADLER_EXACT,
    HEADER_SIZE,
    WRAPPER_CODES,
    DliMessage,
    byte_sum,
)

#: compiled encoders (and key-tuple index entries) kept per message; patterns come from callers
ENCODE_CACHE_LIMIT = 1024
#: compiled decoders kept per message; a peer cycling through presence vectors makes the
#: cache start over rather than grow
DECODE_CACHE_LIMIT = 256

#: What a generated encoder raises on a value of the wrong type or beyond the wire type: the
#: codec then names the field (:meth:`MessageCodec.explain`).
_VALUE_FAULTS = (KeyError, TypeError, ValueError, OverflowError, struct.error, AttributeError)

_DLI_EPOCH = datetime(2000, 1, 1, tzinfo=UTC)


def _dli_seconds(dt: datetime) -> float:
    """Seconds since 2000-01-01 UTC (mod 2^40 ms, seed L3557-3559) of a datetime."""
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    d = dt - _DLI_EPOCH
    ms = ((d.days * 86_400 + d.seconds) * 1000 + d.microseconds // 1000) % (1 << 40)
    return ms / 1000.0


def _cstr(b: bytes) -> str:
    i = b.find(0)
    return (b if i < 0 else b[:i]).decode("ascii")


@dataclass(frozen=True, slots=True)
class FieldPlan:
    """The wire rules of one field, computed once from its table row.

    Both the generated code and :meth:`MessageCodec.explain` read them, so a range is stated
    once.
    """

    f: FieldDef
    codes: str  # struct codes ("BH" for a 3-byte field)
    inv: float | None  # raw counts per engineering unit (scaled kinds)
    lo: int | None  # accepted raw interval (after rounding, before clamping)
    hi: int | None
    clamp_lo: int | None  # clamp to these raw limits
    clamp_hi: int | None
    wrap: int | None  # BAM: a count >= wrap becomes -wrap
    allowed: tuple[tuple[int, int], ...] | None  # enum intervals (more than one)
    mask: int | None  # bits a bitmap may not carry

    @classmethod
    def of(cls, f: FieldDef) -> FieldPlan:
        k = f.kind
        if k is FieldKind.TEXT:
            return cls(f, f"{f.size}s", None, None, None, None, None, None, None, None)
        if k is FieldKind.FLOAT:
            code = "f" if f.type == "f32" else "d"
            return cls(f, code, None, None, None, None, None, None, None, None)
        n = f.size
        hi_code = "bhi"[[1, 2, 4].index(n)] if n in (1, 2, 4) else "b"
        if n in (1, 2, 4):
            codes = hi_code if f.signed else hi_code.upper()
        else:
            codes = ("b" if f.signed else "B") + ("H" if n == 3 else "I")
        assert f.raw_min is not None and f.raw_max is not None
        if k.scaled:
            assert f.lsb is not None and f.min is not None and f.max is not None
            inv = 1000.0 if k is FieldKind.TIME else 1.0 / f.lsb
            if k is FieldKind.BAM and f.max_exclusive:
                lo, hi = round(f.min * inv), round(f.max * inv)
                return cls(f, codes, inv, lo, hi, None, None, 1 << (8 * n - 1), None, None)
            lo = min(round(f.min * inv), f.raw_min)
            hi = max(round(f.max * inv), f.raw_max)
            return cls(
                f,
                codes,
                inv,
                lo,
                hi,
                f.raw_min if lo < f.raw_min else None,
                f.raw_max if hi > f.raw_max else None,
                None,
                None,
                None,
            )
        allowed = f.allowed if f.allowed is not None and len(f.allowed) > 1 else None
        mask = ~f.bitmask & f.raw_max if f.bitmask is not None else None
        return cls(f, codes, None, f.raw_min, f.raw_max, None, None, None, allowed, mask or None)

    # -- the rules as source text (for the generated functions) ---------------------------
    def convert(self, r: str) -> list[str]:
        """Statements turning the engineering value in ``r`` into its raw count in ``r``."""
        k = self.f.kind
        if k is FieldKind.TEXT:
            return [f"{r} = {r}.encode('ascii')"]
        if k is FieldKind.FLOAT:
            return [f"{r} = float({r})"]
        if self.inv is None:
            return []
        out = []
        if k is FieldKind.TIME:
            out.append(f"if {r}.__class__ is not float and isinstance({r}, _datetime):")
            out.append(f"    {r} = _dli_seconds({r})")
        # float.__round__ is round() without its special-method lookup: the product is a
        # float (or a float-like number), and this is the encoder's hottest line
        out.append(f"{r} = ({r} * {self.inv!r}).__round__()")
        return out

    @property
    def packing_checks(self) -> bool:
        """True when the struct code refuses exactly the raw counts the table refuses.

        So it is when the accepted interval is the wire type's own (after a BAM +pi wraps to
        -pi) and no enum interval, bitmask or clamp narrows it: the generated encoder then
        states no condition, a count beyond the interval makes the pack fail and
        :meth:`MessageCodec.explain` names the field as it does for a failed condition.
        """
        f = self.f
        if self.lo is None or self.hi is None or self.allowed is not None or self.mask:
            return False
        if self.clamp_lo is not None or self.clamp_hi is not None:
            return False
        bits = 8 * f.size
        wire = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if f.signed else (0, (1 << bits) - 1)
        hi = self.hi - 1 if self.wrap is not None else self.hi  # +wrap is sent as -wrap
        return (self.lo, hi) == wire

    def condition(self, r: str) -> str | None:
        """An expression true when the raw count (or bytes) in ``r`` may go on the wire (None
        when the pack itself checks it, see :attr:`packing_checks`)."""
        k = self.f.kind
        if k is FieldKind.TEXT:
            return f"(len({r}) < {self.f.size} and 0 not in {r})"
        if k is FieldKind.FLOAT:
            return f"{r} == {r}"  # NaN is refused
        if self.packing_checks:
            return None
        if self.allowed is not None:
            cond = "(" + " or ".join(f"{a} <= {r} <= {b}" for a, b in self.allowed) + ")"
        else:
            cond = f"{self.lo} <= {r} <= {self.hi}"
        if self.mask is not None:
            cond += f" and not {r} & {self.mask}"
        return cond

    def adjust(self, r: str) -> list[str]:
        """Clamping and wrapping of an accepted raw count."""
        out = []
        if self.wrap is not None:  # the accepted interval ends at +wrap (+pi)
            out.append(f"if {r} == {self.wrap}: {r} = {-self.wrap}")
        if self.clamp_hi is not None:
            out.append(f"if {r} > {self.clamp_hi}: {r} = {self.clamp_hi}")
        if self.clamp_lo is not None:
            out.append(f"if {r} < {self.clamp_lo}: {r} = {self.clamp_lo}")
        return out

    def pack_args(self, r: str) -> list[str]:
        if len(self.codes) == 2 and self.f.kind is not FieldKind.TEXT:
            shift = 16 if self.f.size == 3 else 32
            return [f"{r} >> {shift}", f"{r} & {(1 << shift) - 1:#x}"]
        return [r]

    def decoded(self, names: list[str]) -> str:
        """The engineering value expression of the unpacked item(s) ``names``."""
        if len(names) == 2:
            raw = f"({names[0]} << {16 if self.f.size == 3 else 32} | {names[1]})"
        else:
            raw = names[0]
        k = self.f.kind
        if k is FieldKind.TEXT:
            return f"_cstr({raw})"
        if k is FieldKind.TIME:
            return f"{raw} / 1000.0"
        if k.scaled:
            # float first: float * int is one call, int * float tries int's multiply first
            return f"{self.f.lsb!r} * {raw}"
        return raw

    def row(self) -> str:
        f = self.f
        seed = f" seed L{f.seed_line}" if f.seed_line else ""
        return f"F{f.number} {f.key} ({f.uid} {f.printed_type}, {f.kind.value}{seed})"


def _pv_codes(n: int) -> str:
    return {1: "B", 2: "H", 3: "BH", 4: "I", 5: "BI"}[n]


def _pv_args(pv: int, n: int) -> list[str]:
    if n == 3:
        return [str(pv >> 16), str(pv & 0xFFFF)]
    if n == 5:
        return [str(pv >> 32), str(pv & 0xFFFFFFFF)]
    return [str(pv)]


#: the 16-byte wrapper (Table B1-3) that every generated function writes or reads with the
#: payload
WRAPPER_SIZE = HEADER_SIZE

#: entries of a dict display built at once (CPython builds a longer one entry by entry)
_DICT_DISPLAY = 15

#: the received or sent 2- and 4-byte checksum
_U16 = struct.Struct(">H")
_U32 = struct.Struct(">I")

#: a compiled decoder: the generated function and its payload size
Decoder = tuple[Callable[..., Any], int]


def _message_stores(mtype: int) -> dict[str, str]:
    """What a generated decoder stores in each field of the DliMessage it returns."""
    stores = {
        "type": str(mtype),
        "fields": "fields",
        "ack_requested": f"props >= {ACK_BIT:#x}",
        "source_id": "src",
        "dest_id": "dst",
        "sequence": "seq",
        "version": "props >> 8 & 0x7F  # IDD version (Table B1-4)",
        "checksum": "nxt - end",
        "raw": f"b[o + {HEADER_SIZE} : end]",
        "error": "None",
    }
    names = [f.name for f in dataclasses.fields(DliMessage)]
    # the message is built without its __init__: every field must be stored
    assert sorted(names) == sorted(stores), (names, list(stores))
    return {k: stores[k] for k in names}


class MessageCodec:
    """Encoder and decoder of one message definition, compiled per presence vector."""

    __slots__ = (
        "_by_len",
        "_enc",
        "_key_bits",
        "_plans",
        "all_bits",
        "decoders",
        "defn",
        "pv_bytes",
        "type",
    )

    def __init__(self, defn: MessageDef) -> None:
        self.defn = defn
        self.type = defn.type
        self.pv_bytes = defn.pv_bytes
        self._plans = tuple(FieldPlan.of(f) for f in defn.fields)
        self._key_bits = {f.key: f.bit for f in defn.fields}
        self.all_bits = (1 << len(defn.fields)) - 1
        #: PV -> generated encoder
        self._enc: dict[int, Callable[..., bytes]] = {}
        #: number of keys -> the encoder last used for a mapping that long (an index)
        self._by_len: dict[int, Callable[..., bytes]] = {}
        #: PV bytes as on the wire -> (generated decoder, payload size): the decoders compiled
        #: so far, public so that the datagram decoder (codec.py) picks one by the bytes it
        #: sees; filled only by :meth:`decoder_at` (bounded by DECODE_CACHE_LIMIT)
        self.decoders: dict[bytes, Decoder] = {}

    # -- encoding -------------------------------------------------------------------------
    def presence_vector(self, values: Mapping[str, Any]) -> int:
        """The PV of a value mapping (EncodeError for a key the message does not have)."""
        if not isinstance(values, Mapping):
            raise EncodeError(
                f"{self.defn.title}: field values must be a mapping, not {type(values).__name__}",
                set_id=f"#{self.type}",
                rule="encode",
            )
        pv = 0
        bits = self._key_bits
        for k, v in values.items():
            if v is not None:
                b = bits.get(k)
                if b is None:
                    raise EncodeError(
                        f"{self.defn.title} has no field {k!r}",
                        set_id=f"#{self.type}",
                        field=str(k),
                        rule="message table",
                        expected=", ".join(self._key_bits),
                    )
                pv |= b
        return pv

    def encoder(self, values: Mapping[str, Any]) -> Callable[..., bytes]:
        """The generated encoder for the PV of ``values`` (compiled on first use).

        Index: the encoder last used for a mapping of this many keys. A generated encoder
        reads every key of its PV, so a mapping of that length that it encodes without a
        KeyError has exactly those keys; anything else makes :meth:`_retry` start over.
        """
        try:
            fn = self._by_len.get(len(values))
        except TypeError:  # not a sized mapping: presence_vector() says so
            fn = None
        if fn is not None:
            return fn
        pv = self.presence_vector(values)
        fn = self._enc.get(pv) or self._compile_encoder(pv)
        if len(values) == pv.bit_count():  # no None values: the length names the key set
            self._by_len[len(values)] = fn
        return fn

    def encode_wrapped(
        self, values: Mapping[str, Any], seq: int, src: int, dst: int, props: int
    ) -> bytes:
        """Wrapper (Table B1-3) and payload of one message, in one pack, then the optional
        checksum that ``props`` asks for (bits 7-6, Table B1-5)."""
        try:
            fn = self._by_len.get(len(values)) or self.encoder(values)
        except TypeError:  # not sized: encoder() says what is wrong
            fn = self.encoder(values)
        try:
            return fn(values, seq, src, dst, props)
        except _VALUE_FAULTS:
            return self._retry(values, (seq, src, dst, props))

    def encode(self, values: Mapping[str, Any]) -> bytes:
        """Payload bytes (PV + present fields); EncodeError names message, field and range."""
        return self.encode_wrapped(values, 0, 0, 0, 0)[WRAPPER_SIZE:]

    def _retry(self, values: Mapping[str, Any], head: tuple[int, ...]) -> bytes:
        # The length index hit a mapping with other keys or a None value (another PV), or a
        # value is unusable: the PV of the non-None values decides and explain() names the
        # field. A fault no field explains (a wrapper value) is raised as it is.
        pv = self.presence_vector(values)
        fn = self._enc.get(pv) or self._compile_encoder(pv)
        if len(values) == pv.bit_count():
            self._by_len[len(values)] = fn
        try:
            return fn(values, *head)
        except _VALUE_FAULTS:
            err = self.explain(values, pv)
            if err is None:
                raise
            raise err from None

    def explain(self, values: Mapping[str, Any], pv: int) -> EncodeError | None:
        """The EncodeError naming the first present field of ``values`` that cannot be
        encoded, or None if every field is fine."""
        for p in self._plans:
            if pv & p.f.bit:
                err = self._check_one(p, values[p.f.key])
                if err is not None:
                    return err
        return None

    def _check_one(self, p: FieldPlan, v: Any) -> EncodeError | None:
        f = p.f

        def bad(why: str) -> EncodeError:
            return EncodeError(
                f"{self.defn.title}: {f.name} = {v!r}: {why}",
                set_id=f"#{self.type}",
                field=f.key,
                rule=f"range of {f.uid} (seed L{f.seed_line})" if f.seed_line else f.uid,
                expected=f.range_text,
                got=v,
            )

        k = f.kind
        if k is FieldKind.TEXT:
            if not isinstance(v, str):
                return bad("expected a str")
            try:
                b = v.encode("ascii")
            except UnicodeEncodeError:
                return bad("not ASCII")
            return None if len(b) < f.size and 0 not in b else bad("too long or contains NUL")
        if k is FieldKind.TIME and isinstance(v, datetime):
            v = _dli_seconds(v)
        if isinstance(v, bool) or not isinstance(v, int | float):
            return bad("expected a number")
        if k is FieldKind.FLOAT:
            if v != v:
                return bad("not a number")
            try:
                struct.pack(">f", v)
            except OverflowError:
                return bad("beyond IEEE 754 single range")
            return None
        if p.inv is not None:
            if not math.isfinite(v):
                return bad("not a finite number")
            r = round(v * p.inv)
        elif not isinstance(v, int):
            return bad("expected an integer")
        else:
            r = v
        ok = (
            any(a <= r <= b for a, b in p.allowed)
            if p.allowed is not None
            else p.lo is not None and p.hi is not None and p.lo <= r <= p.hi
        )
        if not ok or (p.mask is not None and r & p.mask):
            return bad("out of range")
        return None

    def _compile_encoder(self, pv: int) -> Callable[..., bytes]:
        if len(self._enc) >= ENCODE_CACHE_LIMIT:
            self._enc.clear()
            self._by_len.clear()
        plans = [p for p in self._plans if pv & p.f.bit]
        payload = self.pv_bytes + sum(p.f.size for p in plans)
        fmt = ">" + WRAPPER_CODES + _pv_codes(self.pv_bytes) + "".join(p.codes for p in plans)
        name = f"encode_{self.type}_pv{pv:0{2 * self.pv_bytes}X}"
        lines = [
            f"def {name}(",
            "    v, seq, src, dst, props,",
            "    _pack=_pack, _bad=_bad, _sum=_sum, _byte_sum=_byte_sum, _u16=_u16, _u32=_u32,",
            "):",
            f"    # {self.defn.title}, presence vector 0x{pv:0{2 * self.pv_bytes}X}",
        ]
        regs = [f"f{p.f.number}" for p in plans]
        if len(plans) == 1:
            lines.append(f"    {regs[0]} = v[{plans[0].f.key!r}]  # {plans[0].row()}")
        elif plans:
            lines.append(f"    {', '.join(regs)} = _get(v)")
        for p, r in zip(plans, regs, strict=True):
            for s in p.convert(r):
                lines.append(f"    {s}  # {p.row()}")
        checks = [(c, p) for p, r in zip(plans, regs, strict=True) if (c := p.condition(r))]
        if checks:
            lines.append("    if not (")
            lines += [
                f"        {'and ' if i else ''}{c}  # {p.row()}" for i, (c, p) in enumerate(checks)
            ]
            lines.append("    ):")
            lines.append("        _bad(v)")
        for p, r in zip(plans, regs, strict=True):
            lines += [f"    {s}  # {p.row()}" for s in p.adjust(r)]
        args = ["seq", str(payload), "src", "dst", str(self.type), "props"]
        args += _pv_args(pv, self.pv_bytes)
        for p, r in zip(plans, regs, strict=True):
            args += p.pack_args(r)
        lines.append(f"    out = _pack({', '.join(args)})")
        # the optional checksum that props asks for (bits 7-6, Table B1-5): the byte sum of
        # wrapper and payload (seed L4336-4339); zlib.adler32's A register started at 0 is
        # the exact byte sum of up to 256 bytes, and a sum of at most 544 bytes never needs
        # the 4-byte truncation
        total_sum = (
            "_sum(out, 0) & 0xFFFF" if WRAPPER_SIZE + payload <= ADLER_EXACT else "_byte_sum(out)"
        )
        sum16 = total_sum if WRAPPER_SIZE + payload <= ADLER_EXACT else f"{total_sum} & 0xFFFF"
        lines += [
            "    cs = props & 0xC0  # checksum length code (Table B1-5)",
            "    if not cs:",
            "        return out",
            "    if cs == 0x40:",
            f"        return out + _u16({sum16})",
            "    if cs == 0x80:",
            f"        return out + _u32({total_sum})",
            "    raise ValueError('checksum length code 11 is undefined (Table B1-5)')",
        ]

        def bad(values: Mapping[str, Any]) -> None:
            err = self.explain(values, pv)
            if err is None:  # the generated check and explain() disagree: a codec bug
                raise AssertionError(f"{name}: range check failed on valid values")
            raise err

        ns: dict[str, Any] = {
            "_pack": struct.Struct(fmt).pack,
            "_bad": bad,
            "_get": operator.itemgetter(*(p.f.key for p in plans)) if len(plans) > 1 else None,
            "_datetime": datetime,
            "_dli_seconds": _dli_seconds,
            "_sum": zlib.adler32,
            "_byte_sum": byte_sum,
            "_u16": _U16.pack,
            "_u32": _U32.pack,
        }
        fn = self._generate(name, "encode", pv, lines, ns)
        self._enc[pv] = fn
        return fn

    def _generate(
        self, name: str, what: str, pv: int, lines: list[str], ns: dict[str, Any]
    ) -> Callable[..., Any]:
        src = "\n".join(lines) + "\n"
        filename = f"<dli #{self.type} {what} pv 0x{pv:0{2 * self.pv_bytes}X}>"
        # generated from the message table only, never from input
        exec(compile(src, filename, "exec"), ns)
        linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
        fn: Callable[..., Any] = ns[name]
        fn.__qualname__ = (
            f"MessageCodec[#{self.type}].{name.split('_', 2)[0]}_{name.split('_')[-1]}"
        )
        fn.__module__ = __name__
        return fn

    # -- decoding -------------------------------------------------------------------------
    def decode(self, payload: bytes | bytearray | memoryview) -> dict[str, Any]:
        """Engineering values of the present fields of a payload (PV first).

        The payload goes through its PV's generated decoder, which reads and returns the
        fields alone.
        """
        if type(payload) is not bytes:
            payload = bytes(payload)
        entry = self.decoders.get(payload[: self.pv_bytes])
        if entry is not None and entry[1] == len(payload):
            fields = entry[0](payload, 0, entry[1], True)
            if fields is not None:
                return fields  # type: ignore[no-any-return]
        # first payload of its PV (compiled here), or one that does not decode: say why
        fn, size = self.decoder_at(payload, 0, len(payload))
        fields = fn(payload, 0, size, True)
        if fields is None:
            raise self._text_error(payload, 0)
        return fields  # type: ignore[no-any-return]

    def decode_wrapped(
        self, data: bytes, offset: int, n: int, total: int
    ) -> tuple[DliMessage, int]:
        """The wrapped message at ``offset`` of ``data`` (``total`` bytes), whose wrapper the
        caller has checked (``n`` = its Message Length), and the offset after it; the decoder
        of its PV is compiled on first use. DecodeError when the payload does not decode."""
        fn = self.decoder_at(data, offset + WRAPPER_SIZE, n)[0]
        got = fn(data, offset, total)
        if got is None:  # a wrapper the caller accepts: a text field holds non-ASCII bytes
            raise self._text_error(data, offset + WRAPPER_SIZE)
        return got  # type: ignore[no-any-return]

    def decoder_at(self, data: bytes, start: int, n: int) -> Decoder:
        """The decoder entry of the ``n``-byte payload at ``start`` of ``data``: the
        generated function of its PV (compiled on first use) and its payload size.
        DecodeError when the payload cannot be of this message (PV or length; offsets from
        the start of ``data``)."""
        entry = self.decoders.get(data[start : start + self.pv_bytes])
        if entry is None:
            entry = self._compile_decoder(data, start, n)
        if entry[1] != n:
            self._length_error(data, start, n)
        return entry

    def _pv_at(self, data: bytes, start: int, n: int) -> int:
        if n < self.pv_bytes:
            raise DecodeError(
                f"{self.defn.title}: payload of {n} bytes is shorter than its "
                f"{self.pv_bytes}-byte presence vector",
                offset=start,
                set_id=f"#{self.type}",
                field="presence_vector",
                rule="seed L4376-4383",
            )
        return int.from_bytes(data[start : start + self.pv_bytes], "big")

    def _compile_decoder(self, data: bytes, start: int, n: int) -> Decoder:
        pv = self._pv_at(data, start, n)
        if pv & ~self.all_bits:
            extra = pv & ~self.all_bits
            first = (extra & -extra).bit_length()
            raise DecodeError(
                f"{self.defn.title}: presence vector 0x{pv:0{2 * self.pv_bytes}X} sets bit "
                f"{first - 1} (field {first}) but the message has {len(self.defn.fields)} fields",
                offset=start,
                set_id=f"#{self.type}",
                field="presence_vector",
                rule="seed L4376-4383",
            )
        if len(self.decoders) >= DECODE_CACHE_LIMIT:
            self.decoders.clear()
        plans = [p for p in self._plans if pv & p.f.bit]
        size = self.pv_bytes + sum(p.f.size for p in plans)
        end = WRAPPER_SIZE + size
        # the wrapper without its Message Type (known: it chose this codec), the PV skipped
        # (known: it chose this function), then the fields; a bare payload: the fields only
        fields_codes = "".join(p.codes for p in plans)
        st = struct.Struct(">HHII2xH" + f"{self.pv_bytes}x" + fields_codes)
        st_payload = struct.Struct(">" + fields_codes)
        assert st.size == end and st_payload.size == size - self.pv_bytes
        pv_text = f"0x{pv:0{2 * self.pv_bytes}X}"
        name = f"decode_{self.type}_pv{pv_text[2:]}"
        lines = [
            f"def {name}(",
            "    b, o, total, payload=False,",
            "    _unpack_from=_unpack_from, _unpack_payload=_unpack_payload, _cstr=_cstr,",
            "    _new=_new, _DliMessage=_DliMessage, _sum=_sum, _byte_sum=_byte_sum,",
            "):",
            f"    # {self.defn.title}, presence vector {pv_text}: the wrapped message at b[o:],",
            f"    # its wrapper (Table B1-3) and {size}-byte payload read by one unpack. Returns the",
            "    # DliMessage and the offset after it, or None when the wrapper does not frame",
            "    # exactly this payload (codec.py then says why). With payload=True, b[o:] is a",
            f"    # bare payload of {size} bytes (MessageCodec.decode checked it) and the fields are",
            "    # returned.",
        ]
        items: list[tuple[FieldPlan, str]] = []
        names: list[str] = []
        for p in plans:
            parts = (
                [f"f{p.f.number}"]
                if len(p.codes) == 1 or p.f.kind is FieldKind.TEXT
                else [f"f{p.f.number}h", f"f{p.f.number}l"]
            )
            names += parts
            items.append((p, p.decoded(parts)))
        lines.append("    if payload:")
        if names:
            lines.append(f"        {', '.join(names)}, = _unpack_payload(b, o + {self.pv_bytes})")
        else:
            lines.append("        pass  # no field present")
        lines.append("    else:")
        wrapped = [
            f"end = o + {end}",
            "if end > total:",
            "    return None",
            f"{', '.join(['seq', 'n', 'src', 'dst', 'props', *names])} = _unpack_from(b, o)",
            f"if n != {size}:  # a Message Length of another payload (seed L4265, L4376)",
            "    return None",
            "cs = props & 0xC0  # checksum length code (Table B1-5)",
            "if not cs:",
            "    nxt = end",
            "else:  # byte sum of wrapper and payload (seed L4336-4339)",
        ]
        # zlib.adler32's A register started at 0 is the exact byte sum of up to 256 bytes;
        # a sum of at most 544 bytes never needs the 4-byte truncation
        total_sum = "_sum(b[o:end], 0) & 0xFFFF" if end <= ADLER_EXACT else "_byte_sum(b[o:end])"
        sum16 = total_sum if end <= ADLER_EXACT else f"{total_sum} & 0xFFFF"
        wrapped += [
            "    if cs == 0x40:",
            "        nxt = end + 2",
            f"        if nxt > total or {sum16} != b[end] << 8 | b[end + 1]:",
            "            return None",
            "    elif cs == 0x80:",
            "        nxt = end + 4",
            f"        if nxt > total or {total_sum} != int.from_bytes(b[end:nxt], 'big'):",
            "            return None",
            "    else:  # code 11 is undefined",
            "        return None",
        ]
        lines += ["        " + x for x in wrapped]
        has_text = any(p.f.kind is FieldKind.TEXT for p in plans)
        ind = "        " if has_text else "    "
        if has_text:
            lines.append("    try:")
        # a dict display of more than 15 entries is built entry by entry, growing twice:
        # the first 15 are one constant-key display (sized once), the rest are stored
        head_items, tail_items = items[:_DICT_DISPLAY], items[_DICT_DISPLAY:]
        lines.append(f"{ind}fields = {{")
        lines += [f"{ind}    {p.f.key!r}: {expr},  # {p.row()}" for p, expr in head_items]
        lines.append(f"{ind}}}")
        lines += [f"{ind}fields[{p.f.key!r}] = {expr}  # {p.row()}" for p, expr in tail_items]
        if has_text:
            lines.append("    except UnicodeDecodeError:  # a text field holds non-ASCII bytes")
            lines.append("        return None")
        lines += [
            "    if payload:",
            "        return fields",
            "    m = _new(_DliMessage)  # its __init__ would only store the same values",
        ]
        lines += [f"    m.{k} = {v}" for k, v in _message_stores(self.type).items()]
        lines.append("    return m, nxt")
        ns: dict[str, Any] = {
            "_unpack_from": st.unpack_from,
            "_unpack_payload": st_payload.unpack_from,
            "_cstr": _cstr,
            "_new": object.__new__,
            "_DliMessage": DliMessage,
            "_sum": zlib.adler32,
            "_byte_sum": byte_sum,
        }
        fn = self._generate(name, "decode", pv, lines, ns)
        entry = (fn, size)
        self.decoders[pv.to_bytes(self.pv_bytes, "big")] = entry
        return entry

    def _length_error(self, data: bytes, start: int, got: int) -> None:
        pv = self._pv_at(data, start, got)
        present = [f for f in self.defn.fields if pv & f.bit]
        need = self.pv_bytes + sum(f.size for f in present)
        off = self.pv_bytes
        for f in present:
            if off + f.size > got:
                raise DecodeError(
                    f"{self.defn.title}: payload of {got} bytes ends inside {f.name} "
                    f"(presence vector 0x{pv:0{2 * self.pv_bytes}X} needs {need} bytes)",
                    offset=start + got,
                    set_id=f"#{self.type}",
                    field=f.key,
                    rule="Message Length vs presence vector (seed L4265, L4376)",
                    expected=need,
                    got=got,
                )
            off += f.size
        raise DecodeError(
            f"{self.defn.title}: {got - off} byte(s) after the last field present in presence "
            f"vector 0x{pv:0{2 * self.pv_bytes}X}",
            offset=start + off,
            set_id=f"#{self.type}",
            field="presence_vector",
            rule="Message Length vs presence vector (seed L4265, L4376)",
            expected=off,
            got=got,
        )

    def _text_error(self, data: bytes, start: int) -> DecodeError:
        pv = int.from_bytes(data[start : start + self.pv_bytes], "big")
        off = start + self.pv_bytes
        for f in self.defn.fields:
            if not pv & f.bit:
                continue
            if f.kind is FieldKind.TEXT:
                try:
                    _cstr(data[off : off + f.size])
                except UnicodeDecodeError:
                    return DecodeError(
                        f"{self.defn.title}: {f.name} holds non-ASCII bytes",
                        offset=off,
                        set_id=f"#{self.type}",
                        field=f.key,
                        rule="Character n is ASCII (seed L5427-5430)",
                    )
            off += f.size
        raise AssertionError("a UnicodeDecodeError without a non-ASCII text field")


__all__ = [
    "DECODE_CACHE_LIMIT",
    "ENCODE_CACHE_LIMIT",
    "WRAPPER_SIZE",
    "Decoder",
    "FieldPlan",
    "MessageCodec",
]
