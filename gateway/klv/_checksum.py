"""The ST 0601 checksum (tag 1): a running 16-bit sum, not a CRC (notes/klv.md §1.2).

Bytes at even offsets counted from the first byte of the 16-byte UL key are the high byte of a
big-endian 16-bit word, bytes at odd offsets the low byte; the words are added modulo 2**16. The
sum covers the key, the BER length, every item, and the checksum item's own tag ``01`` and
length ``02``: everything except the two checksum value bytes.

Standard-text vector: ``06 0E 2B 34 02 00 81 BB`` sums to ``B4 FD``.
"""

from __future__ import annotations

import zlib

import numpy as np
import numpy.typing as npt

_adler32 = zlib.adler32

#: Up to this many bytes, each strided half sums below 65521 and Adler-32's ``A`` register
#: (1 + the byte sum, mod 65521) is the exact byte sum: one C call per half.
ADLER_MAX = 512


def running_sum_16(
    data: bytes | bytearray | memoryview, start: int = 0, end: int | None = None
) -> int:
    """Running 16-bit sum of ``data[start:end]``, parity counted from ``start``.

    The sums of the even and of the odd bytes come from C (the low half of ``zlib.adler32``
    up to 512 bytes, ``sum`` beyond): no Python loop per byte.
    """
    if end is None:
        end = len(data)
    if not isinstance(data, bytes) or start or end != len(data):
        data = bytes(data[start:end])
    if len(data) <= ADLER_MAX:
        hi = _adler32(data[0::2]) & 0xFFFF
        lo = _adler32(data[1::2]) & 0xFFFF
        return ((hi << 8) + lo - 257) & 0xFFFF
    return ((sum(data[0::2]) << 8) + sum(data[1::2])) & 0xFFFF


def packet_checksum(packet: bytes | bytearray | memoryview) -> int:
    """The checksum a whole packet (key to checksum value) should carry: the sum of all but its
    last two bytes."""
    if not isinstance(packet, (bytes, bytearray)):
        packet = bytes(packet)
    n = len(packet) - 2
    if n <= ADLER_MAX:
        hi = _adler32(packet[0:n:2]) & 0xFFFF
        lo = _adler32(packet[1:n:2]) & 0xFFFF
        return ((hi << 8) + lo - 257) & 0xFFFF
    return ((sum(packet[0:n:2]) << 8) + sum(packet[1:n:2])) & 0xFFFF


def running_sum_16_rows(
    rows: npt.NDArray[np.uint8], ncols: int | None = None
) -> npt.NDArray[np.uint16]:
    """Vectorised running sum of the first ``ncols`` bytes of every row of a 2-D uint8 array
    (one packet per row, all rows the same length): one integer ``einsum`` with weights 256 at
    even and 1 at odd offsets."""
    if ncols is None:
        ncols = rows.shape[1]
    w = np.zeros(rows.shape[1], dtype=np.uint32 if ncols < 60000 else np.uint64)
    w[0:ncols:2] = 256
    w[1:ncols:2] = 1
    return (np.einsum("ij,j->i", rows, w) & 0xFFFF).astype(np.uint16)


__all__ = ["packet_checksum", "running_sum_16", "running_sum_16_rows"]
