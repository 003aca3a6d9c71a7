"""The metadata part of the ISO/IEC 13818-1 transport system target decoder (T-STD), for
synchronous KLV (ST 1402), and the metadata_STD_descriptor that parameterises it.

The model (ISO/IEC 13818-1 2.4.2 and the metadata T-STD extension; descriptor 2.6.62,
Table 2-91; as public implementations read it, see docs/ts.md "Buffer model"):

* every byte of the metadata PID's transport packets enters the transport buffer TBn
  (512 bytes) when it arrives (arrival time = PCR time interpolated by byte position);
* TBn drains at ``metadata_input_leak_rate`` (units of 400 bit/s) into the main buffer Bn;
  transport-packet headers and adaptation fields are discarded on the way, PES headers and
  payload enter Bn (``metadata_buffer_size``, units of 1024 bytes);
* a synchronous metadata access unit (one PES) leaves Bn at once at its PTS; asynchronous
  metadata (no PTS) drains at ``metadata_output_leak_rate``.

Faults: TBn holding over 512 bytes (overflow), Bn over its size (overflow), an access unit
not wholly in Bn at its PTS (underflow), and an access unit that spends over 1 s from its
first byte's arrival to its PTS (ST 1402: decoder delay at most 1 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .ts import METADATA_STD_DESCRIPTOR, pack_fields, unpack_fields

#: ISO/IEC 13818-1 2.4.2: the transport buffer of every elementary stream
TRANSPORT_BUFFER_SIZE = 512
#: ST 1402: synchronous metadata stays at most this long in the decoder (arrival to PTS)
MAX_METADATA_DELAY_S = 1.0
LEAK_UNIT = 400  #: bit/s per unit of the leak rates
BUFFER_UNIT = 1024  #: bytes per unit of metadata_buffer_size
MAX_22 = (1 << 22) - 1


@dataclass(frozen=True, slots=True)
class MetadataStd:
    """metadata_STD_descriptor values in bit/s and bytes."""

    input_leak_rate: int  #: bit/s
    buffer_size: int  #: bytes
    output_leak_rate: int  #: bit/s

    def to_bytes(self) -> bytes:
        """The 9-byte descriptor body (ts.METADATA_STD_DESCRIPTOR), rounded up to units."""

        def f(v: int, unit: int) -> int:
            return min(-(-v // unit), MAX_22)

        return pack_fields(
            METADATA_STD_DESCRIPTOR,
            {
                "metadata_input_leak_rate": f(self.input_leak_rate, LEAK_UNIT),
                "metadata_buffer_size": f(self.buffer_size, BUFFER_UNIT),
                "metadata_output_leak_rate": f(self.output_leak_rate, LEAK_UNIT),
            },
        )

    @classmethod
    def from_bytes(cls, body: bytes) -> MetadataStd:
        if len(body) < 9:
            raise ValueError("metadata_STD_descriptor body is 9 bytes")
        f = unpack_fields(METADATA_STD_DESCRIPTOR, body)
        return cls(
            f["metadata_input_leak_rate"] * LEAK_UNIT,
            f["metadata_buffer_size"] * BUFFER_UNIT,
            f["metadata_output_leak_rate"] * LEAK_UNIT,
        )


#: the buffer the inserter declares and keeps to: 1 s of metadata at 60 frames/s of 2 KiB
#: packets with their PES headers fits with room (a 2.4 kB all-tags ST 0601 packet per frame
#: at 30 frames/s needs about 75 kB)
DEFAULT_BUFFER_SIZE = 256 * 1024
#: floor of the leak rates (bit/s): on a low-rate stream the packets the inserter adds make up
#: much of the output rate between two PCRs (a 10 Mbit/s leak empties a 512-byte TBn in 0.4 ms)
MIN_LEAK_RATE = 10_000_000
#: the input leak rate is this many times the fastest transport rate seen (the KLV packets of
#: one access unit go out back to back at the stream's rate: TBn holds at most 512 bytes only
#: if it drains about as fast as they come)
LEAK_MARGIN = 3.0


def descriptor_for(
    peak_bits_per_s: float | None, buffer_size: int = DEFAULT_BUFFER_SIZE
) -> MetadataStd:
    """The descriptor the inserter writes for a stream whose fastest PCR interval carries
    ``peak_bits_per_s`` (None: unknown, 20 Mbit/s assumed)."""
    peak = peak_bits_per_s if peak_bits_per_s and peak_bits_per_s > 0 else 20_000_000
    rate = max(int(peak * LEAK_MARGIN), MIN_LEAK_RATE)
    rate = min(-(-rate // LEAK_UNIT), MAX_22) * LEAK_UNIT
    return MetadataStd(rate, buffer_size, rate)


@dataclass(slots=True)
class TstdResult:
    """What the simulation found for one metadata PID."""

    descriptor: MetadataStd
    access_units: int = 0
    transport_max: float = 0.0  #: bytes
    main_max: float = 0.0  #: bytes
    transport_overflows: int = 0
    main_overflows: int = 0
    underflows: int = 0
    late: int = 0  #: access units whose first byte arrives after their PTS
    delay_min_s: float | None = None
    delay_max_s: float | None = None
    first_fault_offset: int | None = None
    details: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "input_leak_rate": self.descriptor.input_leak_rate,
            "buffer_size": self.descriptor.buffer_size,
            "output_leak_rate": self.descriptor.output_leak_rate,
            "access_units": self.access_units,
            "transport_buffer_max": round(self.transport_max, 1),
            "main_buffer_max": round(self.main_max, 1),
            "transport_overflows": self.transport_overflows,
            "main_overflows": self.main_overflows,
            "underflows": self.underflows,
            "late": self.late,
            "delay_min_s": self.delay_min_s,
            "delay_max_s": self.delay_max_s,
        }


def simulate(
    desc: MetadataStd,
    packet_offsets: np.ndarray,
    header_sizes: np.ndarray,
    pes_first: np.ndarray,
    pes_pts_s: np.ndarray,
    time_at: Any,
) -> TstdResult:
    """Run the model over the transport packets of one synchronous metadata PID.

    ``packet_offsets``: byte offset of each packet; ``header_sizes``: its TS header +
    adaptation field bytes (discarded at TBn's output); ``pes_first``: for each PES, the index
    of its first packet (increasing); ``pes_pts_s``: its PTS on the same unwrapped time line
    as ``time_at(byte_offsets) -> seconds`` (the PCR interpolation).
    """
    res = TstdResult(desc)
    n = int(packet_offsets.size)
    if n == 0:
        return res
    rx = desc.input_leak_rate / 8.0  # bytes/s
    # each packet's first and last byte's arrival, in one call (time_at is elementwise)
    at = packet_offsets.astype(np.float64)
    both = time_at(np.concatenate((at, at + 188.0)))
    start_a = both[:n]
    t1 = np.maximum(both[n:], start_a)
    if rx > 0:
        # TBn: drained at rx in the gap before each packet, filled by its 188 bytes while
        # it arrives (drained meanwhile); the recursion runs on Python floats, every other
        # step is elementwise (the same double operations, in the same order)
        gap = np.empty(n, dtype=np.float64)
        gap[0] = 0.0
        gap[1:] = np.maximum(start_a[1:] - t1[:-1], 0.0)
        drain = (rx * gap).tolist()
        dur = rx * (t1 - start_a)
        during = dur.tolist()
        inflow = np.minimum(dur, 188.0).tolist()
        fills: list[float] = []
        peaks: list[float] = []
        fill = 0.0
        for dr, inf, du in zip(drain, inflow, during, strict=True):
            # (x if not x < 0 else 0.0: what max(x, 0.0) gives, -0.0 and NaN alike)
            fill -= dr
            if fill < 0.0:
                fill = 0.0
            peaks.append(fill + 188.0 - inf)
            fill = fill + 188.0 - du
            if fill < 0.0:
                fill = 0.0
            fills.append(fill)
        leave = t1 + np.array(fills) / rx
        peak = np.array(peaks)
    else:
        peak = 188.0 * np.arange(1, n + 1, dtype=np.float64)
        leave = np.full(n, math.inf)
    over = np.flatnonzero(peak > TRANSPORT_BUFFER_SIZE + 1e-6)
    res.transport_overflows = int(over.size)
    if over.size:
        res.first_fault_offset = int(packet_offsets[over[0]])
    res.transport_max = max(float(peak.max()), 0.0)
    # main buffer: +bytes when they leave TBn, -access unit at its PTS
    payload = 188.0 - header_sizes.astype(np.float64)
    first = np.asarray(pes_first, dtype=np.int64)
    last = np.append(first[1:], n)  # one past each PES's last packet
    keep = last > first  # (a PES without packets is no access unit)
    a, b = first[keep], last[keep]
    pts = np.asarray(pes_pts_s, dtype=np.float64)[: first.size][keep]
    res.access_units = int(a.size)
    if a.size:
        # every packet of an access unit arrives in the main buffer when it leaves TBn (the
        # PES tile the packets from the first PES on), the access unit leaves at its PTS
        sizes = np.add.reduceat(payload, a)
        if int(b[-1]) < n or not np.array_equal(a[1:], b[:-1]):
            sizes = np.array([payload[x:y].sum() for x, y in zip(a, b, strict=True)])
            members = np.concatenate([np.arange(x, y) for x, y in zip(a, b, strict=True)])
        else:
            members = np.arange(int(a[0]), n)
        t = np.concatenate((leave[members], pts))
        dd = np.concatenate((payload[members], -sizes))
        # at equal times removals go first (an AU leaves at its PTS before the next arrives)
        order = np.lexsort((dd, t))
        occ = np.cumsum(dd[order])
        res.main_max = float(max(occ.max(), 0.0))
        res.main_overflows = int((occ > desc.buffer_size + 1e-6).sum())
        under = np.flatnonzero(leave[b - 1] > pts + 1e-9)
        res.underflows = int(under.size)
        if under.size and res.first_fault_offset is None:
            res.first_fault_offset = int(packet_offsets[a[under[0]]])
        delays = pts - start_a[a]
        res.late = int((delays < 0).sum())
        res.delay_min_s = round(float(delays.min()), 4)
        res.delay_max_s = round(float(delays.max()), 4)
    return res


__all__ = [
    "BUFFER_UNIT",
    "DEFAULT_BUFFER_SIZE",
    "LEAK_UNIT",
    "MAX_METADATA_DELAY_S",
    "TRANSPORT_BUFFER_SIZE",
    "MetadataStd",
    "TstdResult",
    "descriptor_for",
    "simulate",
]
