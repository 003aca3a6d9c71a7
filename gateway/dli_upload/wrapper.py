"""The DLI message wrapper (Table B1-3) and the :class:`DliMessage` it carries.

What both the datagram functions (:mod:`gateway.dli_upload.codec`, which re-exports every name
here) and the compiled codecs (:mod:`gateway.dli_upload.compiled`, whose generated functions
write and read the wrapper with the fields) need: the wrapper's constants, the message object
and the checksum's byte sum. Layout, big-endian (seed L3536)::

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
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Any

#: the wrapper's struct codes (Table B1-3), big-endian
WRAPPER_CODES = "HHIIHH"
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
#: Message Properties bits 7-6 (Table B1-5)
CHECKSUM_MASK = 0xC0
#: Table B1-5: checksum length code (bits 7-6) -> bytes.
CHECKSUM_CODES = {0: 0, 1: 2, 2: 4}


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


_adler32 = zlib.adler32
#: Adler-32's ``A`` register is the byte sum modulo 65521: started at 0, it is the exact sum
#: of up to 256 bytes (256 * 255 = 65280 < 65521).
ADLER_EXACT = 256


def byte_sum(data: bytes | bytearray | memoryview) -> int:
    """The unsigned sum of the bytes of ``data`` (the checksum before truncation).

    Computed in C: ``zlib.adler32(chunk, 0) & 0xFFFF`` is the exact sum of a chunk of at most
    256 bytes, so a wrapped message (at most 544 bytes) takes one to three calls, about four
    times faster than ``sum(data)``.
    """
    n = len(data)
    if n <= ADLER_EXACT:
        return _adler32(data, 0) & 0xFFFF
    return sum(_adler32(data[i : i + ADLER_EXACT], 0) & 0xFFFF for i in range(0, n, ADLER_EXACT))


__all__ = [
    "ACK_BIT",
    "ADLER_EXACT",
    "CHECKSUM_CODES",
    "CHECKSUM_MASK",
    "HEADER_SIZE",
    "IDD_VERSION_ED3",
    "MAX_DATAGRAM",
    "MAX_MESSAGE_LENGTH",
    "SEQUENCE_UNUSED",
    "WRAPPER_CODES",
    "DliMessage",
    "byte_sum",
]
