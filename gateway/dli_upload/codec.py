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

Payloads are encoded and decoded by the message's compiled codec
(:mod:`gateway.dli_upload.compiled`), which the :class:`~gateway.dli_upload.database.MessageDatabase`
owns; the encoder writes the wrapper and the payload in one pack and appends the checksum, and
the decoder of a message and presence vector reads the wrapper and the payload in one unpack,
checks the Message Length, the checksum and the room left, and builds the :class:`DliMessage`. The datagram functions here
choose it by the Message Type and PV bytes as they are on the wire; a message that it does not
take as it stands (the first of its PV, an unknown type, any fault) goes through the wrapper
checks below, in the order of the wrapper, which name the faulty field and its offset.
``DliMessage`` and the wrapper's constants live in :mod:`gateway.dli_upload.wrapper` (the
compiled codecs need them too) and are re-exported here.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime, timedelta
from typing import Any

from gateway.errors import DecodeError, EncodeError

from .compiled import MessageCodec
from .database import MessageDatabase, default_database
from .wrapper import (
    ACK_BIT,
    CHECKSUM_CODES,
    HEADER_SIZE,
    IDD_VERSION_ED3,
    MAX_DATAGRAM,
    MAX_MESSAGE_LENGTH,
    SEQUENCE_UNUSED,
    WRAPPER_CODES,
    DliMessage,
    byte_sum,
)

# --------------------------------------------------------------------------------------------
# constants of the wrapper (the others are in .wrapper and re-exported here)

HEADER = struct.Struct(">" + WRAPPER_CODES)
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
        return byte_sum(data) & 0xFFFF
    if length == 4:
        return byte_sum(data) & 0xFFFFFFFF
    raise ValueError(f"checksum length must be 2 or 4, not {length}")


def message_properties(ack: bool, version: int = IDD_VERSION_ED3, checksum_length: int = 0) -> int:
    """The 16-bit Message Properties word (Figure B1-8)."""
    return (
        (ACK_BIT if ack else 0)
        | ((version & 0x7F) << 8)
        | (_CHECKSUM_CODE_OF[checksum_length] << 6)
    )


# --------------------------------------------------------------------------------------------
# messages and datagrams

#: ``[default_database()]`` once encode_datagram or decode_datagram has used it: the call is
#: cached, but costs about 2 % of a datagram, reading this list almost nothing
_DEFAULT: list[MessageDatabase] = []


def _bind_default() -> list[MessageDatabase]:
    _DEFAULT[:] = [default_database()]
    return _DEFAULT


class Fault(enum.Enum):
    """What can be wrong with a received datagram or wrapped message: (field, rule)."""

    EMPTY = ("wrapper", "Table B1-3")
    DATAGRAM_SIZE = ("datagram", "at most 548 bytes per datagram (seed L4268-4275)")
    SHORT_WRAPPER = ("wrapper", "16-byte wrapper (Table B1-3)")
    CHECKSUM_CODE = ("message_properties", "Table B1-5")
    MESSAGE_LENGTH = ("message_length", "Message Length 1..528 (seed L4265-4266)")
    TRUNCATED = ("message_length", "Message Length (seed L4265)")
    CHECKSUM = ("checksum", "byte sum of wrapper and payload (seed L4336-4339)")
    UNKNOWN_TYPE = ("message_type", "message table")

    def error(self, message: str, offset: int, mtype: int | None = None, **kw: Any) -> DecodeError:
        """The DecodeError of this fault at a byte offset (of message type ``mtype``)."""
        field, rule = self.value
        if mtype is not None:
            kw["set_id"] = f"#{mtype}"
        return DecodeError(message, offset=offset, field=field, rule=rule, **kw)


def encode_message(
    msg: DliMessage, *, checksum: int | None = None, db: MessageDatabase | None = None
) -> bytes:
    """One wrapped message: 16-byte header, payload, optional checksum."""
    return _encode_one(msg, checksum, (db if db is not None else default_database()).codecs)


def _encode_one(msg: DliMessage, checksum: int | None, codecs: Mapping[int, MessageCodec]) -> bytes:
    cs = msg.checksum if checksum is None else checksum
    version = msg.version
    try:
        # a version beyond 7 bits makes the 16-bit pack fail: _wrapper_error names it
        props = (
            (ACK_BIT if msg.ack_requested else 0)
            | (version << 8 if 0 <= version <= 127 else 0x10000)
            | _CHECKSUM_CODE_OF[cs] << 6
        )
    except (KeyError, TypeError):  # checksum not 0, 2 or 4; version not an int
        raise _wrapper_error(msg, cs) from None
    codec = codecs.get(msg.type)
    try:
        if codec is not None:  # wrapper, payload and checksum by the generated encoder
            body = codec.encode_wrapped(msg.fields, msg.sequence, msg.source_id, msg.dest_id, props)
        elif msg.raw and not msg.fields:  # e.g. a private message (50000-65000) passed through
            body = (
                _pack_header(
                    msg.sequence, len(msg.raw), msg.source_id, msg.dest_id, msg.type, props
                )
                + msg.raw
            )
            if cs == 2:
                body += _pack_u16(byte_sum(body) & 0xFFFF)
            elif cs:
                body += _pack_u32(byte_sum(body) & 0xFFFFFFFF)
        else:
            raise EncodeError(
                f"message type {msg.type} is not in the DLI message table",
                set_id=f"#{msg.type}",
                rule="message table",
            )
    except (struct.error, TypeError, OverflowError):
        raise _wrapper_error(msg, cs) from None
    if len(body) > _MAX_WRAPPED + cs:
        n = len(body) - HEADER_SIZE - cs
        raise EncodeError(
            f"message #{msg.type}: payload of {n} bytes",
            set_id=f"#{msg.type}",
            rule="Message Length 1..528 (seed L4265-4266)",
            expected="1..528",
            got=n,
        )
    return body


#: a wrapped message without its checksum: the wrapper and at most 528 payload bytes
_MAX_WRAPPED = HEADER_SIZE + MAX_MESSAGE_LENGTH
_pack_header = HEADER.pack
_unpack_header = HEADER.unpack_from
_pack_u16 = struct.Struct(">H").pack
_pack_u32 = struct.Struct(">I").pack
_unpack_u16 = struct.Struct(">H").unpack_from
_unpack_u32 = struct.Struct(">I").unpack_from


def _wrapper_error(msg: DliMessage, cs: Any) -> Exception:
    """The EncodeError for a wrapper value that cannot be packed."""
    if not isinstance(cs, int | float) or cs not in _CHECKSUM_CODE_OF:
        return EncodeError(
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
            return EncodeError(
                f"message #{msg.type}: wrapper {name} = {val!r}",
                set_id=f"#{msg.type}",
                field=name,
                rule="wrapper (Table B1-3, Figure B1-8)",
                expected=f"0..{hi}",
                got=val,
            )
    # every wrapper value is fine: what failed is not the caller's input
    return AssertionError(f"message #{msg.type}: the wrapper could not be packed")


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
    codecs = (db if db is not None else (_DEFAULT or _bind_default())[0]).codecs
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
    codecs = (db if db is not None else default_database()).codecs
    return pack_encoded([_encode_one(m, checksum, codecs) for m in messages], max_size)


def pack_encoded(wrapped: Iterable[bytes], max_size: int = MAX_DATAGRAM) -> list[bytes]:
    """Wrapped messages (already encoded), in order, as few datagrams of at most ``max_size``
    bytes as the order allows (a message larger than ``max_size`` goes alone)."""
    out: list[bytes] = []
    cur = bytearray()
    for b in wrapped:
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
    if type(data) is not bytes:
        data = bytes(data)
    return _decode_at(data, offset, len(data), strict, db if db is not None else default_database())


def _decode_at(
    data: bytes, offset: int, total: int, strict: bool, db: MessageDatabase
) -> tuple[DliMessage, int]:
    # The Message Type and PV bytes as they are on the wire choose the generated decoder of
    # that message and PV, which reads wrapper and payload in one unpack, checks the Message
    # Length, the checksum and the room left, and builds the DliMessage. Anything it does not
    # take (a first PV, an unknown type, a fault) goes to _decode_other.
    codec = db.wire_codecs.get(data[offset + 12 : offset + 14])
    if codec is not None:
        entry = codec.decoders.get(data[offset + 16 : offset + 16 + codec.pv_bytes])
        if entry is not None:
            got = entry[0](data, offset, total)
            if got is not None:
                return got  # type: ignore[no-any-return]
    return _decode_other(data, offset, total, strict, db.codecs)


def _decode_other(
    data: bytes, offset: int, total: int, strict: bool, codecs: Mapping[int, MessageCodec]
) -> tuple[DliMessage, int]:
    """A wrapped message that no compiled decoder took as it stands: the wrapper checked in
    its order (the faults raise, or in lenient mode give a DliMessage with ``error``), then
    the message type's codec, which compiles the decoder of a PV on first use."""
    if total - offset < HEADER_SIZE:
        raise Fault.SHORT_WRAPPER.error(
            f"{total - offset} byte(s) left, a message wrapper needs {HEADER_SIZE}", offset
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
        raise Fault.CHECKSUM_CODE.error(
            "checksum length code 11 is undefined", offset + 14, got=f"0x{props:04X}"
        )
    if n == 0 or n > MAX_MESSAGE_LENGTH:
        raise Fault.MESSAGE_LENGTH.error(
            f"message length {n}", offset + 2, mtype, expected="1..528", got=n
        )
    if end + cs > total:
        raise Fault.TRUNCATED.error(
            f"message #{mtype} says {n} payload bytes"
            + (f" + {cs} checksum bytes" if cs else "")
            + f" but only {total - start} remain",
            offset + 2,
            mtype,
            expected=n + cs,
            got=total - start,
        )
    error = None
    if cs:
        if cs == 2:
            (want,) = _unpack_u16(data, end)
            got_sum = byte_sum(data[offset:end]) & 0xFFFF
        else:
            (want,) = _unpack_u32(data, end)
            got_sum = byte_sum(data[offset:end]) & 0xFFFFFFFF
        if want != got_sum:
            exc = Fault.CHECKSUM.error(
                f"message #{mtype}: bad checksum",
                end,
                mtype,
                expected=f"0x{got_sum:0{2 * cs}X}",
                got=f"0x{want:0{2 * cs}X}",
            )
            if strict:
                raise exc
            error = str(exc)
    codec = codecs.get(mtype)
    if error is not None:
        pass
    elif codec is None:
        if strict:
            raise Fault.UNKNOWN_TYPE.error(
                f"unknown message type {mtype}", offset + 12, mtype, got=mtype
            )
        error = f"unknown message type {mtype}"
    else:
        try:
            return codec.decode_wrapped(data, offset, n, total)
        except DecodeError as exc:
            if strict:
                raise
            error = str(exc)
    msg = DliMessage(
        mtype, {}, props >= ACK_BIT, src, dst, seq, (props >> 8) & 0x7F, cs, data[start:end]
    )
    msg.error = error
    return msg, end + cs


def decode_datagram(
    data: bytes | bytearray | memoryview,
    *,
    strict: bool = True,
    db: MessageDatabase | None = None,
) -> list[DliMessage]:
    """Every message of a datagram, in order (see :func:`decode_message` for ``strict``).

    In strict mode a datagram over 548 bytes (seed L4268-4275) is refused too.
    """
    if type(data) is not bytes:
        data = bytes(data)
    total = len(data)
    if total == 0:
        raise Fault.EMPTY.error("empty datagram", 0)
    if strict and total > MAX_DATAGRAM:
        raise Fault.DATAGRAM_SIZE.error(
            f"datagram of {total} bytes", MAX_DATAGRAM, expected=f"<= {MAX_DATAGRAM}", got=total
        )
    if db is None:
        db = (_DEFAULT or _bind_default())[0]
    msg, off = _decode_at(data, 0, total, strict, db)
    if off == total:
        return [msg]
    out = [msg]
    while off < total:
        msg, off = _decode_at(data, off, total, strict, db)
        out.append(msg)
    return out


__all__ = [
    "ACK_BIT",
    "BROADCAST_ID",
    "CHECKSUM_CODES",
    "DLI_EPOCH",
    "HEADER",
    "HEADER_SIZE",
    "IDD_VERSION_ED3",
    "MAX_DATAGRAM",
    "MAX_MESSAGE_LENGTH",
    "NULL_ID",
    "SEQUENCE_UNUSED",
    "DliMessage",
    "Fault",
    "MessageCodec",
    "byte_sum",
    "checksum",
    "datetime_to_dli_time",
    "decode_datagram",
    "decode_message",
    "dli_time_to_datetime",
    "encode_datagram",
    "encode_message",
    "message_properties",
    "pack_datagrams",
    "pack_encoded",
]
