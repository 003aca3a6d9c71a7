"""STANAG 4586 Ed. 3 DLI codec: payloads, the 16-byte wrapper, checksums and datagrams.

Payload layout (seed L4376-4393): presence vector (``Unsigned n`` as printed per message), then
the present fields in ascending field number; absent fields are not on the wire.

Wrapper (seed L4213-4339, Table B1-3, Figure B1-8, Tables B1-4/B1-5), big-endian (seed L3536)::

    offset 0  Sequence #          u16  "not used and shall contain -1" -> 0xFFFF (L4259-4261)
    offset 2  Message Length      u16  bytes of Message Data (the payload), 1..528 (L4265-4266)
    offset 4  Source ID           u32  (L4279-4281, IDs per section 1.7.6)
    offset 8  Destination ID      u32  (L4285-4287)
    offset 12 Message Type        u16  (L4291-4295)
    offset 14 Message Properties  u16  bit 15 ack requested; bits 14-8 IDD version (Ed 3 = 30,
                                       Table B1-4); bits 7-6 checksum length 00 none, 01 2 bytes,
                                       10 4 bytes (Table B1-5); bits 5-0 reserved (L4297-4330)
    offset 16 Message Data        payload
    then      Optional Checksum   0, 2 or 4 bytes: byte-wise unsigned sum of the message bytes
                                  before it (Sequence # .. last payload byte), truncated
                                  (L4332-4339)

Several wrapped messages may share one datagram, which must not exceed 548 bytes (L4268-4275).

Speed: each message compiles, once per distinct presence vector, a Python function that packs
or unpacks all present fields with one precompiled :class:`struct.Struct` (no per-field objects
on the hot path); the functions are cached by PV value.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import TYPE_CHECKING, Any

from gateway.errors import DecodeError, EncodeError

if TYPE_CHECKING:  # pragma: no cover
    from .table import FieldDef, MessageDatabase, MessageDef

# --------------------------------------------------------------------------------------------
# constants of the wrapper

HEADER = struct.Struct(">HHIIHH")
HEADER_SIZE = 16
#: seed L4261: the sequence number "is not used and shall contain -1".
SEQUENCE_UNUSED = 0xFFFF
#: Table B1-4 (seed L4321-4323): STANAG 4586 Edition 3 = 30.
IDD_VERSION_ED3 = 30
#: seed L4266: "The length shall be any number between 1 and 528."
MAX_MESSAGE_LENGTH = 528
#: seed L4268-4273: 576 - 20 (IPv4) - 8 (UDP) = 548 bytes per datagram.
MAX_DATAGRAM = 548
ACK_BIT = 0x8000
#: Table B1-5: checksum length code (bits 7-6) -> bytes.
CHECKSUM_CODES = {0: 0, 1: 2, 2: 4}
_CHECKSUM_CODE_OF = {0: 0, 2: 1, 4: 2}

BROADCAST_ID = 0xFFFFFFFF  # seed L3870-3880: FF:FF:FF:FF
NULL_ID = 0xFF000000  # FF:00:00:00

#: The DLI epoch (seed L3555-3557): UTC seconds since 2000-01-01T00:00:00.
DLI_EPOCH = datetime(2000, 1, 1, tzinfo=UTC)
_TIME_WRAP_S = (1 << 40) / 1000.0  # the 5-byte counter rolls over in 2034 (seed L3557-3559)


def datetime_to_dli_time(dt: datetime, *, wrap: bool = True) -> float:
    """Seconds since 2000-01-01 UTC of an aware datetime (naive = UTC), as the codec expects.

    With ``wrap`` (default) times from the 2034 roll-over on are taken modulo 2^40 ms
    (seed L3557-3559).
    """
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    delta = dt - DLI_EPOCH
    ms = (delta.days * 86_400 + delta.seconds) * 1000 + delta.microseconds // 1000
    if wrap:
        ms %= 1 << 40
    return ms / 1000.0


def dli_time_to_datetime(seconds: float, *, epoch: datetime = DLI_EPOCH) -> datetime:
    """Aware UTC datetime of a decoded time value (``epoch`` lets a caller unwrap after 2034)."""
    return epoch + timedelta(milliseconds=round(seconds * 1000.0))


def checksum(data: bytes | bytearray | memoryview, length: int) -> int:
    """The optional checksum (seed L4336-4339): unsigned byte sum truncated to 2 or 4 bytes."""
    if length == 2:
        return sum(data) & 0xFFFF
    if length == 4:
        return sum(data) & 0xFFFFFFFF
    raise ValueError(f"checksum length must be 2 or 4, not {length}")


def message_properties(ack: bool, version: int = IDD_VERSION_ED3, checksum_length: int = 0) -> int:
    """The 16-bit Message Properties word (Figure B1-8)."""
    return (
        (ACK_BIT if ack else 0)
        | ((version & 0x7F) << 8)
        | (_CHECKSUM_CODE_OF[checksum_length] << 6)
    )


# --------------------------------------------------------------------------------------------
# per-message compiled codec

#: compiled encoders kept per message (patterns come from our own callers)
_CACHE_LIMIT = 1024
#: compiled decoders per message; further patterns (from the wire) are decoded generically
_DECODE_CACHE_LIMIT = 256
_SIGN24 = 0x800000
_SIGN40 = 0x8000000000


def _wire_parts(f: FieldDef) -> str:
    """struct codes of a field (3- and 5-byte integers are split: B+H, B+I)."""
    t = f.type
    if f.kind == "text":
        return f"{f.size}s"
    if t == "f32":
        return "f"
    if t == "f64":
        return "d"
    n = f.size
    if n == 1:
        return "b" if f.signed else "B"
    if n == 2:
        return "h" if f.signed else "H"
    if n == 4:
        return "i" if f.signed else "I"
    if n == 3:
        return "BH"
    if n == 5:
        return "BI"
    raise AssertionError(t)  # pragma: no cover


def _pv_parts(n: int) -> str:
    return {1: "B", 2: "H", 3: "BH", 4: "I", 5: "BI"}[n]


_PV2 = struct.Struct(">H").unpack_from
_PV3 = struct.Struct(">BH").unpack_from
_PV4 = struct.Struct(">I").unpack_from


def _cstr(b: bytes) -> str:
    i = b.find(0)
    if i >= 0:
        b = b[:i]
    return b.decode("ascii")


class MessageCodec:
    """Encoder/decoder of one message definition, compiled per presence-vector pattern."""

    __slots__ = (
        "_by_len",
        "_dec",
        "_dec_b",
        "_enc",
        "_key_bits",
        "all_bits",
        "defn",
        "pv_bytes",
    )

    def __init__(self, defn: MessageDef) -> None:
        self.defn = defn
        self.pv_bytes = defn.pv_bytes
        self._key_bits = {f.key: f.bit for f in defn.fields}
        self.all_bits = (1 << len(defn.fields)) - 1
        self._enc: dict[int, Any] = {}
        self._by_len: dict[int, Any] = {}
        self._dec: dict[int, tuple[Any, int]] = {}
        #: the same decoders keyed by the PV bytes as on the wire (the datagram fast path)
        self._dec_b: dict[bytes, tuple[Any, int]] = {}

    # -- public -----------------------------------------------------------------------------
    def presence_vector(self, values: Mapping[str, Any]) -> int:
        """The PV of a value mapping (EncodeError for a key the message does not have)."""
        pv = 0
        bits = self._key_bits
        if not isinstance(values, Mapping):
            raise EncodeError(
                f"{self.defn.title}: field values must be a mapping, not {type(values).__name__}",
                set_id=f"#{self.defn.type}",
                rule="encode",
            )
        try:
            for k, v in values.items():
                if v is not None:
                    pv |= bits[k]
        except KeyError as exc:
            raise EncodeError(
                f"{self.defn.title} has no field {exc.args[0]!r}",
                set_id=f"#{self.defn.type}",
                field=str(exc.args[0]),
                rule="message table",
                expected=", ".join(self._key_bits),
            ) from None
        return pv

    def encode(self, values: Mapping[str, Any]) -> bytes:
        # Fast path: the encoder last used for a mapping of this many keys. It reads exactly
        # the keys of its PV, so equal length + no KeyError means the same key set; a None
        # value fails its conversion and falls back to the full path below.
        try:
            fn = self._by_len.get(len(values))
        except TypeError:  # not a mapping: presence_vector() says so below
            fn = None
        if fn is not None:
            try:
                return fn(values)  # type: ignore[no-any-return]
            except (KeyError, TypeError, ValueError, OverflowError, struct.error, AttributeError):
                pass
        pv = 0
        bits = self._key_bits
        try:
            for k, v in values.items():
                if v is not None:
                    pv |= bits[k]
        except (KeyError, AttributeError, TypeError):
            pv = self.presence_vector(values)  # raises the clear error (or: not a mapping)
        fn = self._enc.get(pv)
        if fn is None:
            fn = self._compile_encoder(pv)
        try:
            out = fn(values)
        except EncodeError:
            raise
        except (TypeError, ValueError, OverflowError, struct.error, AttributeError):
            return self._encode_slow(values, pv, fn)
        if len(values) == pv.bit_count():
            self._by_len[len(values)] = fn
        return out  # type: ignore[no-any-return]

    def decode(self, payload: bytes | bytearray | memoryview, base: int = 0) -> dict[str, Any]:
        if type(payload) is not bytes:
            payload = bytes(payload)
        n = self.pv_bytes
        try:
            if n == 1:
                pv = payload[0]
            elif n == 3:
                hi, lo = _PV3(payload)
                pv = hi << 16 | lo
            elif n == 2:
                pv = _PV2(payload)[0]
            elif n == 4:
                pv = _PV4(payload)[0]
            else:
                if len(payload) < n:
                    raise IndexError
                pv = int.from_bytes(payload[:n], "big")
        except (IndexError, struct.error):
            raise DecodeError(
                f"{self.defn.title}: payload of {len(payload)} bytes is shorter than its "
                f"{n}-byte presence vector",
                offset=base,
                set_id=f"#{self.defn.type}",
                field="presence_vector",
                rule="seed L4376-4383",
            ) from None
        entry = self._dec.get(pv)
        if entry is None:
            if len(self._dec) >= _DECODE_CACHE_LIMIT:
                # a peer cycling through presence vectors must not make us compile (or keep)
                # a function per pattern: interpret this one
                return self._decode_generic(payload, pv, base)
            entry = self._compile_decoder(pv, base)
        fn, size = entry
        if len(payload) != size:
            self._length_error(pv, len(payload), base)
        try:
            return fn(payload, 0)  # type: ignore[no-any-return]
        except (UnicodeDecodeError, ValueError):
            return self._decode_slow(payload, pv, base)

    # -- compilation ------------------------------------------------------------------------
    def _present(self, pv: int) -> list[FieldDef]:
        return [f for f in self.defn.fields if pv & f.bit]

    def _compile_encoder(self, pv: int) -> Any:
        if len(self._enc) >= _CACHE_LIMIT:
            self._enc.clear()
            self._by_len.clear()
        fields = self._present(pv)
        fmt = ">" + _pv_parts(self.pv_bytes) + "".join(_wire_parts(f) for f in fields)
        ns: dict[str, Any] = {
            "_pack": struct.Struct(fmt).pack,
            "_bad": self._range_error,
            "round": round,
        }
        lines = ["def _enc(v, _pack=_pack, _bad=_bad, round=round):"]
        args: list[str] = []
        if self.pv_bytes == 3:
            args += [str(pv >> 16), str(pv & 0xFFFF)]
        elif self.pv_bytes == 5:
            args += [str(pv >> 32), str(pv & 0xFFFFFFFF)]
        else:
            args.append(str(pv))
        for i, f in enumerate(fields):
            r = f"r{i}"
            get = f"v[{f.key!r}]"
            k = f.kind
            if k == "text":
                lines.append(f"    {r} = {get}.encode('ascii')")
                lines.append(f"    if len({r}) >= {f.size} or 0 in {r}: _bad({f.number}, {get})")
                args.append(r)
                continue
            if k == "float":
                lines.append(f"    {r} = float({get})")
                lines.append(f"    if {r} != {r}: _bad({f.number}, {get})")
                args.append(r)
                continue
            if k in ("scaled", "bam", "time"):
                assert f.lsb is not None and f.min is not None and f.max is not None
                assert f.raw_min is not None and f.raw_max is not None
                inv = 1000.0 if k == "time" else 1.0 / f.lsb
                # Accepted: every value that rounds to a count between the rounded limits
                # (so also what the decoder returns for the raw limits, which may pass a
                # printed limit by a rounding error); counts beyond the representable limits
                # are clamped to them (seed L3584-3586).
                if k == "bam" and f.max_exclusive:
                    lo_r, hi_r = round(f.min * inv), round(f.max * inv)
                else:
                    lo_r = min(round(f.min * inv), f.raw_min)
                    hi_r = max(round(f.max * inv), f.raw_max)
                lines.append(f"    {r} = round({get} * {inv!r})")
                lines.append(f"    if not {lo_r} <= {r} <= {hi_r}: _bad({f.number}, {get})")
                if k == "bam" and f.max_exclusive:
                    h = 1 << (8 * f.size - 1)
                    lines.append(f"    if {r} >= {h}: {r} = {-h}")
                else:
                    if hi_r > f.raw_max:
                        lines.append(f"    if {r} > {f.raw_max}: {r} = {f.raw_max}")
                    if lo_r < f.raw_min:
                        lines.append(f"    if {r} < {f.raw_min}: {r} = {f.raw_min}")
            else:  # int-like
                lines.append(f"    {r} = {get}")
                if f.allowed is not None and len(f.allowed) > 1:
                    cond = " or ".join(f"{a} <= {r} <= {b}" for a, b in f.allowed)
                    lines.append(f"    if not ({cond}): _bad({f.number}, {r})")
                else:
                    lines.append(
                        f"    if not {f.raw_min} <= {r} <= {f.raw_max}: _bad({f.number}, {r})"
                    )
                if f.bitmask is not None and f.raw_max is not None:
                    lines.append(f"    if {r} & {~f.bitmask & f.raw_max}: _bad({f.number}, {r})")
            n = f.size
            if n == 3:
                if f.signed:
                    lines.append(f"    {r} &= 0xFFFFFF")
                args += [f"{r} >> 16", f"{r} & 0xFFFF"]
            elif n == 5:
                if f.signed:
                    lines.append(f"    {r} &= 0xFFFFFFFFFF")
                args += [f"{r} >> 32", f"{r} & 0xFFFFFFFF"]
            else:
                args.append(r)
        lines.append(f"    return _pack({', '.join(args)})")
        exec("\n".join(lines), ns)  # generated from the table only, never from input
        fn = ns["_enc"]
        self._enc[pv] = fn
        return fn

    def _compile_decoder(self, pv: int, base: int = 0) -> tuple[Any, int]:
        fields = self._check_pv(pv, base)
        parts = "".join(_wire_parts(f) for f in fields)
        st = struct.Struct(">" + parts)
        ns: dict[str, Any] = {"_unpack_from": st.unpack_from, "_cstr": _cstr}
        names: list[str] = []
        items: list[str] = []
        for i, f in enumerate(fields):
            a = f"a{i}"
            if f.size in (3, 5) and f.kind not in ("text",):
                h, lo = f"{a}h", f"{a}l"
                names += [h, lo]
                shift = 16 if f.size == 3 else 32
                raw = f"({h} << {shift} | {lo})"
                if f.signed:
                    sign = _SIGN24 if f.size == 3 else _SIGN40
                    raw = f"(({raw} ^ {sign}) - {sign})"
            else:
                names.append(a)
                raw = a
            k = f.kind
            if k == "text":
                val = f"_cstr({raw})"
            elif k == "time":
                val = f"{raw} / 1000.0"
            elif k in ("scaled", "bam"):
                val = f"{raw} * {f.lsb!r}"
            else:
                val = raw
            items.append(f"{f.key!r}: {val}")
        lines = ["def _dec(b, o, _unpack_from=_unpack_from, _cstr=_cstr):"]
        if names:
            tgt = ", ".join(names) + ("," if len(names) == 1 else "")
            lines.append(f"    {tgt} = _unpack_from(b, o + {self.pv_bytes})")
        lines.append("    return {" + ", ".join(items) + "}")
        exec("\n".join(lines), ns)  # generated from the table only, never from input
        entry = (ns["_dec"], self.pv_bytes + st.size)
        self._dec[pv] = entry
        self._dec_b[pv.to_bytes(self.pv_bytes, "big")] = entry
        return entry

    # -- errors and slow paths ----------------------------------------------------------------
    def _range_error(self, number: int, value: Any) -> None:
        f = self.defn.fields[number - 1]
        raise EncodeError(
            f"{self.defn.title}: {f.name} = {value!r} is out of range",
            set_id=f"#{self.defn.type}",
            field=f.key,
            rule=f"range of {f.uid} (seed L{f.seed_line})" if f.seed_line else f"range of {f.uid}",
            expected=f.range_text,
            got=value,
        )

    def _encode_slow(self, values: Mapping[str, Any], pv: int, fn: Any) -> bytes:
        """Find the field a fast encoder choked on, or convert datetimes and retry."""
        fixed = dict(values)
        changed = False
        for f in self._present(pv):
            v = fixed[f.key]
            if f.kind == "time" and isinstance(v, datetime):
                fixed[f.key] = datetime_to_dli_time(v)
                changed = True
                continue
            self._check_one(f, v)
        if changed:
            try:
                return fn(fixed)  # type: ignore[no-any-return]
            except (TypeError, ValueError, OverflowError, struct.error, AttributeError):
                pass
        raise EncodeError(  # pragma: no cover - every failure is named by _check_one
            f"{self.defn.title}: cannot encode values",
            set_id=f"#{self.defn.type}",
            rule="encode",
        )

    def _check_one(self, f: FieldDef, v: Any) -> None:
        def bad(why: str) -> EncodeError:
            return EncodeError(
                f"{self.defn.title}: {f.name} = {v!r}: {why}",
                set_id=f"#{self.defn.type}",
                field=f.key,
                rule=f"{f.uid} {f.printed_type}",
                expected=f.range_text,
                got=v,
            )

        if f.kind == "text":
            if not isinstance(v, str):
                raise bad("expected a str")
            try:
                b = v.encode("ascii")
            except UnicodeEncodeError:
                raise bad("not ASCII") from None
            if len(b) >= f.size or 0 in b:
                raise bad("too long or contains NUL")
            return
        if f.kind == "float":
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise bad("expected a number")
            try:
                struct.pack(">f", v)
            except OverflowError:
                raise bad("beyond IEEE 754 single range") from None
            return
        if f.kind in ("scaled", "bam", "time"):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise bad("expected a number")
            if not math.isfinite(v):
                raise bad("not a finite number")
            return
        if isinstance(v, bool) or not isinstance(v, int):
            raise bad("expected an integer")

    def _check_pv(self, pv: int, base: int) -> list[FieldDef]:
        if pv & ~self.all_bits:
            extra = pv & ~self.all_bits
            first = (extra & -extra).bit_length()
            raise DecodeError(
                f"{self.defn.title}: presence vector 0x{pv:0{2 * self.pv_bytes}X} sets bit "
                f"{first - 1} (field {first}) but the message has {len(self.defn.fields)} fields",
                offset=base,
                set_id=f"#{self.defn.type}",
                field="presence_vector",
                rule="seed L4376-4383",
            )
        return self._present(pv)

    def _decode_generic(self, payload: bytes | bytearray | memoryview, pv: int, base: int) -> dict:
        """Field-by-field decoding, for presence vectors beyond the compiled cache."""
        fields = self._check_pv(pv, base)
        size = self.pv_bytes + sum(f.size for f in fields)
        if len(payload) != size:
            self._length_error(pv, len(payload), base)
        out: dict[str, Any] = {}
        off = self.pv_bytes
        for f in fields:
            chunk = bytes(payload[off : off + f.size])
            k = f.kind
            if k == "text":
                try:
                    out[f.key] = _cstr(chunk)
                except UnicodeDecodeError:
                    return self._decode_slow(payload, pv, base)
            elif f.type in ("f32", "f64"):
                out[f.key] = struct.unpack(">f" if f.type == "f32" else ">d", chunk)[0]
            else:
                raw = int.from_bytes(chunk, "big", signed=f.signed)
                if k == "time":
                    out[f.key] = raw / 1000.0
                elif k in ("scaled", "bam"):
                    out[f.key] = raw * f.lsb  # type: ignore[operator]
                else:
                    out[f.key] = raw
            off += f.size
        return out

    def _length_error(self, pv: int, got: int, base: int) -> None:
        off = self.pv_bytes
        need = self.pv_bytes + sum(f.size for f in self._present(pv))
        for f in self._present(pv):
            if off + f.size > got:
                raise DecodeError(
                    f"{self.defn.title}: payload of {got} bytes ends inside {f.name} "
                    f"(presence vector 0x{pv:0{2 * self.pv_bytes}X} needs {need} bytes)",
                    offset=base + got,
                    set_id=f"#{self.defn.type}",
                    field=f.key,
                    rule="Message Length vs presence vector (seed L4265, L4376)",
                    expected=need,
                    got=got,
                )
            off += f.size
        raise DecodeError(
            f"{self.defn.title}: {got - off} byte(s) after the last field present in presence "
            f"vector 0x{pv:0{2 * self.pv_bytes}X}",
            offset=base + off,
            set_id=f"#{self.defn.type}",
            field="presence_vector",
            rule="Message Length vs presence vector (seed L4265, L4376)",
            expected=off,
            got=got,
        )

    def _decode_slow(self, payload: bytes | bytearray | memoryview, pv: int, base: int) -> dict:
        off = self.pv_bytes
        for f in self._present(pv):
            if f.kind == "text":
                try:
                    _cstr(bytes(payload[off : off + f.size]))
                except UnicodeDecodeError:
                    raise DecodeError(
                        f"{self.defn.title}: {f.name} holds non-ASCII bytes",
                        offset=base + off,
                        set_id=f"#{self.defn.type}",
                        field=f.key,
                        rule="Character n is ASCII (seed L5427-5430)",
                    ) from None
            off += f.size
        raise DecodeError(  # pragma: no cover - only text fields can fail after the length check
            f"{self.defn.title}: cannot decode payload",
            offset=base,
            set_id=f"#{self.defn.type}",
        )


# --------------------------------------------------------------------------------------------
# messages and datagrams


@dataclass(slots=True)
class DliMessage:
    """One wrapped DLI message: its type, engineering field values and wrapper fields.

    ``checksum`` is the optional checksum length (0, 2 or 4) read from / written to Message
    Properties; ``raw`` is the payload as on the wire (set by the decoder); ``error`` says why
    a message decoded with ``strict=False`` carries no fields.
    """

    type: int
    fields: dict[str, Any] = field(default_factory=dict)
    ack_requested: bool = False
    source_id: int = 0
    dest_id: int = 0
    sequence: int = SEQUENCE_UNUSED
    version: int = IDD_VERSION_ED3
    checksum: int = 0
    raw: bytes = b""
    error: str | None = None


_DEFAULT_DB: MessageDatabase | None = None


def _db(db: MessageDatabase | None) -> MessageDatabase:
    global _DEFAULT_DB
    if db is not None:
        return db
    if _DEFAULT_DB is None:
        from .table import load_database

        _DEFAULT_DB = load_database()
    return _DEFAULT_DB


def _codecs(db: MessageDatabase | None) -> dict[int, MessageCodec]:
    d = _db(db)
    codecs = d.codecs
    if not codecs:
        codecs.update((m.type, m.codec) for m in d)
    return codecs


def encode_message(
    msg: DliMessage, *, checksum: int | None = None, db: MessageDatabase | None = None
) -> bytes:
    """One wrapped message: 16-byte header, payload, optional checksum."""
    return _encode_one(
        msg,
        checksum,
        _codecs(db) if db is not None or _DEFAULT_DB is None else _DEFAULT_DB.codecs,
    )


def _encode_one(msg: DliMessage, checksum: int | None, codecs: dict[int, MessageCodec]) -> bytes:
    codec = codecs.get(msg.type)
    if codec is not None:
        payload = codec.encode(msg.fields)
    elif msg.raw and not msg.fields:
        payload = msg.raw  # e.g. a private message (50000-65000) passed through
    else:
        raise EncodeError(
            f"message type {msg.type} is not in the DLI message table",
            set_id=f"#{msg.type}",
            rule="message table",
        )
    cs = msg.checksum if checksum is None else checksum
    n = len(payload)
    try:
        head = _pack_header(
            msg.sequence,
            n,
            msg.source_id,
            msg.dest_id,
            msg.type,
            (ACK_BIT if msg.ack_requested else 0)
            | (msg.version << 8 if 0 <= msg.version <= 127 else 1 << 16)
            | (_CHECKSUM_CODE_OF[cs] << 6),
        )
    except (struct.error, KeyError, TypeError):
        _wrapper_error(msg, n, cs)
        raise  # pragma: no cover - _wrapper_error always raises
    if n > MAX_MESSAGE_LENGTH:
        _wrapper_error(msg, n, cs)
    if cs == 0:
        return head + payload
    body = head + payload
    if cs == 2:
        return body + (sum(body) & 0xFFFF).to_bytes(2, "big")
    return body + (sum(body) & 0xFFFFFFFF).to_bytes(4, "big")


_pack_header = HEADER.pack
_unpack_header = HEADER.unpack_from


def _wrapper_error(msg: DliMessage, n: int, cs: Any) -> None:
    if not 1 <= n <= MAX_MESSAGE_LENGTH:
        raise EncodeError(
            f"message #{msg.type}: payload of {n} bytes",
            set_id=f"#{msg.type}",
            rule="Message Length 1..528 (seed L4265-4266)",
            expected="1..528",
            got=n,
        )
    if cs not in _CHECKSUM_CODE_OF:
        raise EncodeError(
            f"checksum length must be 0, 2 or 4, not {cs!r}",
            field="checksum",
            rule="Table B1-5",
            got=cs,
        )
    for name, val, hi in (
        ("sequence", msg.sequence, 0xFFFF),
        ("source_id", msg.source_id, 0xFFFFFFFF),
        ("dest_id", msg.dest_id, 0xFFFFFFFF),
        ("type", msg.type, 0xFFFF),
        ("version", msg.version, 0x7F),
    ):
        if isinstance(val, bool) or not isinstance(val, int) or not 0 <= val <= hi:
            raise EncodeError(
                f"message #{msg.type}: wrapper {name} = {val!r}",
                set_id=f"#{msg.type}",
                field=name,
                rule="wrapper (Table B1-3, Figure B1-8)",
                expected=f"0..{hi}",
                got=val,
            )
    raise EncodeError(  # pragma: no cover
        f"message #{msg.type}: bad wrapper", set_id=f"#{msg.type}", rule="Table B1-3"
    )


def encode_datagram(
    messages: Sequence[DliMessage] | DliMessage,
    *,
    checksum: int | None = None,
    db: MessageDatabase | None = None,
) -> bytes:
    """Several messages in one datagram, each with its own wrapper and optional checksum.

    ``checksum`` (0, 2 or 4) overrides each message's own ``checksum``. Raises EncodeError
    when the datagram would exceed 548 bytes (seed L4268-4275); see :func:`pack_datagrams`.
    """
    if isinstance(messages, DliMessage):
        messages = (messages,)
    codecs = _DEFAULT_DB.codecs if db is None and _DEFAULT_DB is not None else _codecs(db)
    if len(messages) == 1:
        out = _encode_one(messages[0], checksum, codecs)
    else:
        out = b"".join([_encode_one(m, checksum, codecs) for m in messages])
    if len(out) > MAX_DATAGRAM:
        raise EncodeError(
            f"datagram of {len(out)} bytes",
            rule="at most 548 bytes per datagram (seed L4268-4275)",
            expected=f"<= {MAX_DATAGRAM}",
            got=len(out),
        )
    return out


def pack_datagrams(
    messages: Iterable[DliMessage],
    *,
    checksum: int | None = None,
    max_size: int = MAX_DATAGRAM,
    db: MessageDatabase | None = None,
) -> list[bytes]:
    """Encode messages in order, packing as many as fit into each datagram of ``max_size``."""
    database = _db(db)
    out: list[bytes] = []
    cur = bytearray()
    for m in messages:
        b = encode_message(m, checksum=checksum, db=database)
        if cur and len(cur) + len(b) > max_size:
            out.append(bytes(cur))
            cur.clear()
        cur += b
    if cur:
        out.append(bytes(cur))
    return out


def decode_message(
    data: bytes | bytearray | memoryview,
    offset: int = 0,
    *,
    strict: bool = True,
    db: MessageDatabase | None = None,
) -> tuple[DliMessage, int]:
    """Decode the wrapped message at ``offset``; returns it and the offset after it.

    Framing faults (truncated header, Message Length 0, over 528 or past the end, undefined
    checksum code) always raise DecodeError: nothing after them can be trusted. In strict mode
    (default) a bad checksum, an unknown message type or a payload that does not decode raise
    too; with ``strict=False`` they yield a DliMessage with empty ``fields``, the ``raw``
    payload and ``error`` set, so that a caller can count and drop it and go on with the next
    message of the datagram.
    """
    if not isinstance(data, bytes):
        data = bytes(data)
    return _decode_at(data, offset, len(data), strict, _codecs(db))


def _decode_at(
    data: bytes, offset: int, total: int, strict: bool, codecs: dict[int, MessageCodec]
) -> tuple[DliMessage, int]:
    if total - offset < HEADER_SIZE:
        raise DecodeError(
            f"{total - offset} byte(s) left, a message wrapper needs {HEADER_SIZE}",
            offset=offset,
            field="wrapper",
            rule="16-byte wrapper (Table B1-3)",
        )
    seq, n, src, dst, mtype, props = _unpack_header(data, offset)
    start = offset + HEADER_SIZE
    end = start + n
    code = props & 0xC0
    if code == 0:
        cs = 0
    elif code == 0x40:
        cs = 2
    elif code == 0x80:
        cs = 4
    else:
        raise DecodeError(
            "checksum length code 11 is undefined",
            offset=offset + 14,
            field="message_properties",
            rule="Table B1-5",
            got=f"0x{props:04X}",
        )
    if n == 0 or n > MAX_MESSAGE_LENGTH:
        raise DecodeError(
            f"message length {n}",
            offset=offset + 2,
            set_id=f"#{mtype}",
            field="message_length",
            rule="Message Length 1..528 (seed L4265-4266)",
            expected="1..528",
            got=n,
        )
    if end + cs > total:
        raise DecodeError(
            f"message #{mtype} says {n} payload bytes"
            + (f" + {cs} checksum bytes" if cs else "")
            + f" but only {total - start} remain",
            offset=offset + 2,
            set_id=f"#{mtype}",
            field="message_length",
            rule="Message Length (seed L4265)",
            expected=n + cs,
            got=total - start,
        )
    payload = data[start:end]
    if cs:
        want = int.from_bytes(data[end : end + cs], "big")
        got_sum = sum(data[offset:end]) & (0xFFFF if cs == 2 else 0xFFFFFFFF)
        if want != got_sum:
            exc = DecodeError(
                f"message #{mtype}: bad checksum",
                offset=end,
                set_id=f"#{mtype}",
                field="checksum",
                rule="byte sum of wrapper and payload (seed L4336-4339)",
                expected=f"0x{got_sum:0{2 * cs}X}",
                got=f"0x{want:0{2 * cs}X}",
            )
            if strict:
                raise exc
            msg = DliMessage(
                mtype, {}, props >= ACK_BIT, src, dst, seq, (props >> 8) & 0x7F, cs, payload
            )
            msg.error = str(exc)
            return msg, end + cs
    codec = codecs.get(mtype)
    error = None
    if codec is None:
        if strict:
            raise DecodeError(
                f"unknown message type {mtype}",
                offset=offset + 12,
                set_id=f"#{mtype}",
                field="message_type",
                rule="message table",
                got=mtype,
            )
        fields: dict[str, Any] = {}
        error = f"unknown message type {mtype}"
    else:
        # fast path: a compiled decoder for these PV bytes, reading the datagram in place
        entry = codec._dec_b.get(data[start : start + codec.pv_bytes])
        try:
            if entry is not None and entry[1] == n:
                fields = entry[0](data, start)
            else:
                fields = codec.decode(payload, start)
        except DecodeError as exc:
            if strict:
                raise
            fields = {}
            error = str(exc)
        except (UnicodeDecodeError, ValueError):  # text: let the payload decoder say where
            try:
                fields = codec.decode(payload, start)
            except DecodeError as exc:
                if strict:
                    raise
                fields = {}
                error = str(exc)
    return (
        DliMessage(
            mtype,
            fields,
            props >= ACK_BIT,
            src,
            dst,
            seq,
            (props >> 8) & 0x7F,
            cs,
            payload,
            error,
        ),
        end + cs,
    )


def decode_datagram(
    data: bytes | bytearray | memoryview,
    *,
    strict: bool = True,
    db: MessageDatabase | None = None,
) -> list[DliMessage]:
    """Every message of a datagram, in order (see :func:`decode_message` for ``strict``).

    In strict mode a datagram over 548 bytes (seed L4268-4275) is refused too.
    """
    if not isinstance(data, bytes):
        data = bytes(data)
    total = len(data)
    if total == 0:
        raise DecodeError("empty datagram", offset=0, field="wrapper", rule="Table B1-3")
    if strict and total > MAX_DATAGRAM:
        raise DecodeError(
            f"datagram of {total} bytes",
            offset=MAX_DATAGRAM,
            rule="at most 548 bytes per datagram (seed L4268-4275)",
            expected=f"<= {MAX_DATAGRAM}",
            got=total,
        )
    codecs = _DEFAULT_DB.codecs if db is None and _DEFAULT_DB is not None else _codecs(db)
    msg, off = _decode_at(data, 0, total, strict, codecs)
    if off == total:
        return [msg]
    out = [msg]
    while off < total:
        msg, off = _decode_at(data, off, total, strict, codecs)
        out.append(msg)
    return out


__all__ = [
    "BROADCAST_ID",
    "DLI_EPOCH",
    "HEADER_SIZE",
    "IDD_VERSION_ED3",
    "MAX_DATAGRAM",
    "MAX_MESSAGE_LENGTH",
    "NULL_ID",
    "SEQUENCE_UNUSED",
    "DliMessage",
    "MessageCodec",
    "checksum",
    "datetime_to_dli_time",
    "decode_datagram",
    "decode_message",
    "dli_time_to_datetime",
    "encode_datagram",
    "encode_message",
    "message_properties",
    "pack_datagrams",
]
