"""MPEG-2 transport streams (ISO/IEC 13818-1): packets, PSI, PES, and a lenient demuxer.

STANAG 4586 sends digital motion imagery to C4I nodes "in accordance with STANAG 4609"
(seed L16463, L17256-17257, L17708-17716), i.e. H.264/H.265/MPEG-2 video in an MPEG-2 transport
stream with KLV metadata (MISB ST 1402). This module is the transport layer the KLV tools stand
on:

* the cold paths -- PSI sections (PAT, PMT) and the ST 1402 descriptors -- are built and read
  from **field tables** (``PSI_SECTION_HEADER``, ``PMT_ES_ENTRY``, ``METADATA_DESCRIPTOR``...) by
  :func:`unpack_fields` / :func:`pack_fields`; the per-packet paths (TS header, PCR, PES header,
  PTS) are hand-written, and the tests check them against reference bit layouts of
  ISO/IEC 13818-1 (tests/klv/ts_helpers.py);
* :func:`split_packets` finds 188-byte packets in a buffer (vectorised with numpy), resyncing
  over garbage and counting what it skipped;
* :class:`TsDemuxer` follows PAT and PMT, reassembles PES, reads PTS/DTS/PCR, checks continuity
  counters and CRCs, and *counts* every fault in an :class:`ErrorLog` instead of stopping: a
  damaged stream is still read as far as it can be.

Everything raised on bad input is a :class:`gateway.errors.ParseError` with the byte offset,
the field and the rule.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from gateway.errors import LimitError, ParseError

TS_PACKET_SIZE = 188
SYNC_BYTE = 0x47
PAT_PID = 0x0000
NULL_PID = 0x1FFF
MAX_PID = 0x1FFF
PTS_CLOCK = 90_000  #: PTS/DTS and PCR base tick rate (Hz)
PCR_CLOCK = 27_000_000  #: full PCR rate (base * 300 + extension)
PTS_MODULO = 1 << 33

#: A field table: ``(name, bit width)`` in transmission order, most significant bit first.
FieldTable = tuple[tuple[str, int], ...]

PSI_SECTION_HEADER: FieldTable = (
    ("table_id", 8),
    ("section_syntax_indicator", 1),
    ("private_indicator", 1),
    ("reserved_1", 2),
    ("section_length", 12),
    ("table_id_extension", 16),
    ("reserved_2", 2),
    ("version_number", 5),
    ("current_next_indicator", 1),
    ("section_number", 8),
    ("last_section_number", 8),
)
PAT_ENTRY: FieldTable = (("program_number", 16), ("reserved", 3), ("pid", 13))
PMT_HEADER: FieldTable = (
    ("reserved_1", 3),
    ("pcr_pid", 13),
    ("reserved_2", 4),
    ("program_info_length", 12),
)
PMT_ES_ENTRY: FieldTable = (
    ("stream_type", 8),
    ("reserved_1", 3),
    ("elementary_pid", 13),
    ("reserved_2", 4),
    ("es_info_length", 12),
)
#: metadata_descriptor (tag 0x26) body with metadata_application_format 0x0100..0xFFFE and
#: metadata_format 0xFF followed by a format identifier (ST 1402: "KLVA"); builds
#: st1402.metadata_descriptor.
METADATA_DESCRIPTOR: FieldTable = (
    ("metadata_application_format", 16),
    ("metadata_format", 8),
    ("metadata_format_identifier", 32),
    ("metadata_service_id", 8),
    ("decoder_config_flags", 3),
    ("dsm_cc_flag", 1),
    ("reserved", 4),
)
#: metadata_STD_descriptor (tag 0x27) body: three '11' + 22-bit values; builds and reads
#: tstd.MetadataStd.
METADATA_STD_DESCRIPTOR: FieldTable = (
    ("reserved_1", 2),
    ("metadata_input_leak_rate", 22),
    ("reserved_2", 2),
    ("metadata_buffer_size", 22),
    ("reserved_3", 2),
    ("metadata_output_leak_rate", 22),
)

# stream_type values (ISO/IEC 13818-1 Table 2-34) the gateway names.
STREAM_TYPES: dict[int, str] = {
    0x01: "MPEG-1 video",
    0x02: "MPEG-2 video",
    0x03: "MPEG-1 audio",
    0x04: "MPEG-2 audio",
    0x06: "PES private data",
    0x0F: "AAC audio",
    0x10: "MPEG-4 visual",
    0x11: "AAC LATM audio",
    0x15: "metadata in PES",
    0x1B: "H.264 video",
    0x24: "H.265 video",
    0x33: "H.266 video",
    0x81: "AC-3 audio",
    0x86: "SCTE-35",
}
VIDEO_STREAM_TYPES = frozenset({0x01, 0x02, 0x10, 0x1B, 0x24, 0x33})
STREAM_TYPE_METADATA_PES = 0x15
STREAM_TYPE_PRIVATE_PES = 0x06
STREAM_ID_PRIVATE_1 = 0xBD
STREAM_ID_METADATA = 0xFC
KLVA = b"KLVA"
KLV_KEY_PREFIX = b"\x06\x0e\x2b\x34"
#: stream_ids without the optional PES header (ISO/IEC 13818-1 2.4.3.7).
_NO_OPTIONAL_HEADER = frozenset({0xBC, 0xBE, 0xBF, 0xF0, 0xF1, 0xF2, 0xF8, 0xFF})
#: at most this many PES bytes are buffered per PID before the unit is given up
MAX_PES_BYTES = 16 * 1024 * 1024


# --------------------------------------------------------------------------- field tables


def unpack_fields(table: FieldTable, data: bytes | memoryview, offset: int = 0) -> dict[str, int]:
    """Read the fields of ``table`` from ``data[offset:]`` (big-endian bit order)."""
    nbits = sum(w for _, w in table)
    nbytes = (nbits + 7) // 8
    chunk = bytes(data[offset : offset + nbytes])
    if len(chunk) < nbytes:
        raise ParseError(
            "not enough bytes for the structure",
            offset=offset,
            field=table[0][0],
            rule="ISO/IEC 13818-1 syntax",
            expected=f"{nbytes} bytes",
            got=f"{len(chunk)} bytes",
        )
    value = int.from_bytes(chunk, "big") >> (nbytes * 8 - nbits)
    out: dict[str, int] = {}
    shift = nbits
    for name, width in table:
        shift -= width
        out[name] = (value >> shift) & ((1 << width) - 1)
    return out


def pack_fields(table: FieldTable, values: dict[str, int]) -> bytes:
    """Write ``values`` by ``table``; reserved fields default to all ones, others to zero."""
    acc = 0
    nbits = 0
    for name, width in table:
        default = (
            (1 << width) - 1 if name.startswith("reserved") or name.startswith("marker") else 0
        )
        v = int(values.get(name, default))
        if v < 0 or v >= 1 << width:
            raise ValueError(f"field {name}={v} does not fit in {width} bits")
        acc = (acc << width) | v
        nbits += width
    if nbits % 8:
        raise ValueError(f"field table is {nbits} bits, not whole bytes")
    return acc.to_bytes(nbits // 8, "big")


# --------------------------------------------------------------------------- CRC-32/MPEG-2


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 24
        for _ in range(8):
            c = ((c << 1) ^ 0x04C11DB7) if c & 0x80000000 else (c << 1)
        table.append(c & 0xFFFFFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc32_mpeg2(data: bytes | memoryview) -> int:
    """CRC-32/MPEG-2 (poly 0x04C11DB7, init 0xFFFFFFFF, no reflection) of PSI sections."""
    crc = 0xFFFFFFFF
    tab = _CRC_TABLE
    for b in bytes(data):
        crc = ((crc << 8) & 0xFFFFFFFF) ^ tab[((crc >> 24) ^ b) & 0xFF]
    return crc


# --------------------------------------------------------------------------- timestamps


def decode_timestamp(b: bytes | memoryview, offset: int = 0) -> int:
    """The 33-bit PTS/DTS in the 5 bytes at ``offset``; ParseError when a marker bit is 0."""
    if len(b) < offset + 5:
        raise ParseError(
            "PTS/DTS cut short",
            offset=offset,
            field="PTS",
            rule="ISO/IEC 13818-1 2.4.3.7: 5 bytes",
            expected="5 bytes",
            got=f"{max(len(b) - offset, 0)} bytes",
        )
    b0, b1, b2, b3, b4 = b[offset : offset + 5]
    if not (b0 & 1 and b2 & 1 and b4 & 1):
        raise ParseError(
            "PTS/DTS marker bit is 0",
            offset=offset,
            field="PTS",
            rule="ISO/IEC 13818-1 2.4.3.7 marker_bit",
            expected="1",
            got="0",
        )
    return ((b0 >> 1) & 0x07) << 30 | b1 << 22 | (b2 >> 1) << 15 | b3 << 7 | b4 >> 1


def encode_timestamp(ts: int, prefix: int = 0b0010) -> bytes:
    """Five bytes of a PTS (prefix 0010, or 0011 when a DTS follows) or DTS (0001)."""
    return timestamp_bits(ts, prefix).to_bytes(5, "big")


def timestamp_bits(ts: int, prefix: int = 0b0010) -> int:
    """The 40 bits of :func:`encode_timestamp`'s five bytes, as one integer."""
    ts %= PTS_MODULO
    # 4 bits prefix, bits 32-30, marker, bits 29-15, marker, bits 14-0, marker: 40 bits
    return (
        (prefix << 36)
        | ((ts >> 30) << 33)
        | ((ts >> 15) & 0x7FFF) << 17
        | (ts & 0x7FFF) << 1
        | 0x100010001
    )


def pts_diff(a: int, b: int) -> int:
    """``a - b`` on the 33-bit PTS circle, in (-2^32, 2^32]."""
    d = (a - b) % PTS_MODULO
    return d - PTS_MODULO if d > PTS_MODULO // 2 else d


# --------------------------------------------------------------------------- errors


@dataclass(slots=True)
class ErrorLog:
    """Counts of faults found in a stream, with the first few located samples.

    Kinds: ``sync_loss`` (bytes without a sync byte were skipped), ``skipped_bytes``,
    ``truncated_bytes`` (a partial packet at the end), ``transport_error`` (TEI set),
    ``continuity`` (lost or reordered packets), ``crc`` (PSI CRC mismatch), ``psi`` (malformed
    section), ``pes`` (malformed PES header or a PES cut by lost packets), ``klv`` (KLV data that
    is not a whole KLV packet), ``timestamp``.
    """

    source: str | None = None
    counts: dict[str, int] = field(default_factory=dict)
    samples: list[dict[str, Any]] = field(default_factory=list)
    max_samples: int = 50

    def add(
        self,
        kind: str,
        message: str,
        *,
        offset: int | None = None,
        pid: int | None = None,
        n: int = 1,
    ) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + n
        if len(self.samples) < self.max_samples:
            s: dict[str, Any] = {"kind": kind, "message": message}
            if offset is not None:
                s["offset"] = int(offset)
            if pid is not None:
                s["pid"] = int(pid)
            self.samples.append(s)

    @property
    def total(self) -> int:
        return sum(
            v for k, v in self.counts.items() if k not in ("skipped_bytes", "truncated_bytes")
        )

    def merge(self, other: ErrorLog) -> None:
        for k, v in other.counts.items():
            self.counts[k] = self.counts.get(k, 0) + v
        room = self.max_samples - len(self.samples)
        self.samples.extend(other.samples[: max(room, 0)])

    def to_dict(self) -> dict[str, Any]:
        return {"total": self.total, "counts": dict(self.counts), "samples": list(self.samples)}


# --------------------------------------------------------------------------- packets


@dataclass(slots=True)
class PacketBlock:
    """Whole TS packets, contiguous: ``data`` is ``n * 188`` bytes; ``offsets[i]`` is where
    packet ``i`` started in the original input (they differ from ``base + 188 i`` only after
    garbage was skipped)."""

    data: bytes
    offsets: np.ndarray

    @property
    def count(self) -> int:
        return len(self.data) // TS_PACKET_SIZE

    def array(self) -> np.ndarray:
        return np.frombuffer(self.data, dtype=np.uint8).reshape(-1, TS_PACKET_SIZE)


@dataclass(slots=True)
class SplitState:
    """What :func:`split_packets` carries from one buffer to the next when streaming: the PIDs
    seen (to judge resync candidates) and whether a sync loss is still going on (counted once)."""

    known: set[int] = field(default_factory=set)
    in_loss: bool = False


def split_packets(
    buf: bytes,
    *,
    base_offset: int = 0,
    errors: ErrorLog | None = None,
    final: bool = True,
    state: SplitState | None = None,
    following: bytes = b"",
    view: bool = False,
) -> tuple[PacketBlock, int]:
    """Find the TS packets in ``buf``.

    Returns the block of whole packets and the number of bytes consumed. Bytes that are not part
    of a packet (garbage, a packet cut short by lost bytes) are skipped and counted in
    ``errors``; a re-sync needs a sync byte followed by another one 188 bytes later (or the end
    of the buffer when ``final``). When ``final`` is False a partial packet at the end is left
    unconsumed for the next call; when True it is counted as ``truncated_bytes``.
    ``following``: the bytes that come after ``buf`` in the stream, when the caller has them
    (a read ahead): a sync byte there confirms the last packet, which then is not held back.
    ``view``: when ``buf`` is aligned, the block's data is a memoryview of it (no copy of a
    big buffer for a short-lived look); bytes otherwise.
    """
    confirmed = final or following[:1] == b"\x47"
    fast = _aligned_block(memoryview(buf) if view else buf, base_offset, confirmed, state)
    if fast is not None:
        return fast
    return _Resync(buf, base_offset, errors, final, state or SplitState()).run()


def _aligned_block(
    buf: bytes | memoryview, base_offset: int, final: bool, state: SplitState | None
) -> tuple[PacketBlock, int] | None:
    """The fast path: aligned from the start, every packet followed by a sync byte (or, when
    ``final``, by the end of the buffer); streaming holds the last packet back when nothing
    follows it yet. None when the buffer is not that."""
    n = len(buf)
    arr = np.frombuffer(buf, dtype=np.uint8)
    whole = n - n % TS_PACKET_SIZE
    if not whole:
        return None
    # bytes 0-3 of each packet as one big-endian word: the sync bytes and (for the resync
    # state) the PIDs from one strided pass over the buffer
    head = arr[:whole].reshape(-1, TS_PACKET_SIZE)[:, :4].view(">u4")[:, 0].astype(np.uint32)
    if not bool(np.all((head >> 24) == SYNC_BYTE)):
        return None
    take = -1
    if n == whole:
        take = whole if final else whole - TS_PACKET_SIZE
    elif arr[whole] == SYNC_BYTE:
        take = whole
    if take <= 0:
        return None
    offs = base_offset + np.arange(0, take, TS_PACKET_SIZE, dtype=np.int64)
    if state is not None:
        state.in_loss = False
        pids = (head[: take // TS_PACKET_SIZE] >> 8) & 0x1FFF
        state.known.update(present_pids(pids).tolist())
    return PacketBlock(cast("bytes", buf if take == n else buf[:take]), offs), take


def _pids_of(arr: np.ndarray, pos: int, count: int) -> list[int]:
    """The PIDs of ``count`` packets from ``arr[pos]`` (ascending)."""
    rows = arr[pos : pos + count * TS_PACKET_SIZE].reshape(-1, TS_PACKET_SIZE)
    # bytes 1-2 of each packet as one big-endian word: one strided pass
    return present_pids(rows[:, 1:3].view(">u2")[:, 0] & 0x1FFF).tolist()


def pid_in(pid: np.ndarray, values: Iterable[int]) -> np.ndarray:
    """``pid`` is one of ``values`` (a few PIDs: one comparison each, cheaper than np.isin)."""
    vals = list(values)
    if len(vals) > 8:
        return np.isin(pid, vals)
    mask = np.zeros(pid.shape, dtype=bool)
    for v in vals:
        mask |= pid == v
    return mask


def present_pids(pids: np.ndarray) -> np.ndarray:
    """The distinct values of an array of PIDs, ascending. A stream has long runs of one PID:
    the values are those where the PID changes (one comparison pass); with many changes, a
    count per PID value (linear, where ``np.unique`` sorts)."""
    if not pids.size:
        return np.zeros(0, dtype=np.intp)
    at = np.flatnonzero(pids[1:] != pids[:-1])
    if at.size > 256:
        return np.flatnonzero(np.bincount(pids))
    vals = set(pids[at + 1].tolist())
    vals.add(int(pids[0]))
    return np.array(sorted(vals), dtype=np.intp)


class _Resync:
    """The slow path of :func:`split_packets`: runs of aligned packets, and between them the
    search for a confirmed sync byte, each skip counted once per loss of sync."""

    def __init__(
        self,
        buf: bytes,
        base_offset: int,
        errors: ErrorLog | None,
        final: bool,
        state: SplitState,
    ) -> None:
        self.buf = buf
        self.n = len(buf)
        self.arr = np.frombuffer(buf, dtype=np.uint8)
        self.base = base_offset
        self.errors = errors
        self.final = final
        self.st = state
        self.stop = 0  # where step() ended the buffer
        self.pieces: list[bytes] = []
        self.offsets: list[np.ndarray] = []

    def keep(self, pos: int, count: int) -> None:
        """Take ``count`` whole packets from ``pos``."""
        if count > 0:
            self.pieces.append(self.buf[pos : pos + count * TS_PACKET_SIZE])
            self.offsets.append(self.base + pos + TS_PACKET_SIZE * np.arange(count, dtype=np.int64))

    def skipped(self, start: int, upto: int, what: str) -> None:
        """Bytes ``start..upto`` skipped; the loss of sync is reported once."""
        if self.errors is not None:
            if not self.st.in_loss:
                self.errors.add("sync_loss", what, offset=self.base + start)
            self.errors.add("skipped_bytes", "bytes skipped", n=upto - start)

    def confirmed_sync(self, q: int, inside_until: int) -> int:
        """The first sync byte at or after q followed by two more a packet apart (fewer when
        the buffer ends first: then only when ``final`` or the rest is one partial packet).
        A candidate inside the previous packet (before ``inside_until``) must also carry a PID
        already seen: otherwise the previous packet is taken as whole and garbage after it.
        -1: none; -2: cannot tell yet (streaming: wait for more data)."""
        buf, n, known = self.buf, self.n, self.st.known
        while True:
            c = buf.find(b"\x47", q)
            if c < 0:
                return -1
            if (
                c < inside_until
                and known
                and c + 2 < n
                and (((buf[c + 1] & 0x1F) << 8) | buf[c + 2]) not in known
            ):
                q = c + 1
                continue
            verdict = self._two_ahead(c)
            if verdict != 0:
                return c if verdict > 0 else -2
            q = c + 1

    def _two_ahead(self, c: int) -> int:
        """1 when the sync byte at ``c`` is confirmed, 0 when it is not, -1 when it cannot be
        told yet."""
        for k in (1, 2):
            nxt = c + k * TS_PACKET_SIZE
            if nxt < self.n:
                if self.buf[nxt] != SYNC_BYTE:
                    return 0
            elif not self.final:
                return -1
            elif nxt == self.n:
                return 1
            else:
                return 1 if k > 1 else 0
        return 1

    def run(self) -> tuple[PacketBlock, int]:
        pos = 0
        while pos + TS_PACKET_SIZE <= self.n:
            nxt = self.step(pos)
            if nxt is None:
                pos = self.stop
                break
            pos = nxt
        return self.result(pos)

    def step(self, pos: int) -> int | None:
        """Take the run of aligned packets at ``pos`` and resync after it; the position to go on
        from, or None when this buffer is done (``self.stop`` says where)."""
        n, arr, st = self.n, self.arr, self.st
        end = pos + (n - pos) // TS_PACKET_SIZE * TS_PACKET_SIZE
        heads = arr[pos:end:TS_PACKET_SIZE] == SYNC_BYTE
        if end < n:  # the head of the partial packet after them counts too
            heads = np.append(heads, arr[end] == SYNC_BYTE)
        bad = np.flatnonzero(~heads)
        if not bad.size:
            run = (end - pos) // TS_PACKET_SIZE
            if not self.final and end == n:
                run -= 1  # nothing after the last packet yet: hold it back
            if run > 0:
                st.in_loss = False
                self.keep(pos, run)
            self.stop = pos + max(run, 0) * TS_PACKET_SIZE
            return None
        # sync lost after `run` packets: the next confirmed sync tells whether the last of
        # them was whole (garbage came after it) or cut short (the next packet starts inside)
        run = int(bad[0])
        last = pos + (run - 1) * TS_PACKET_SIZE
        if run:
            st.known.update(_pids_of(arr, pos, run))
        found = self.confirmed_sync(
            last + 1 if run else pos + 1, last + TS_PACKET_SIZE if run else -1
        )
        if found == -2:
            # streaming, and the end of the buffer comes before the resync can be confirmed:
            # keep what is certain, look at the rest again with the next chunk
            self.keep(pos, run - 1)
            self.stop = last if run else pos
            return None
        keep = run - 1 if run and 0 <= found < last + TS_PACKET_SIZE else run
        self.keep(pos, keep)
        start = pos + keep * TS_PACKET_SIZE
        if keep:
            st.in_loss = False
        if found < 0:
            self.stop = n if self.final else max(start, n - TS_PACKET_SIZE + 1)
            self.skipped(start, self.stop, "no sync byte")
            st.in_loss = True
            return None
        self.skipped(start, found, f"{found - start} bytes without TS sync skipped")
        st.in_loss = False
        return found

    def result(self, pos: int) -> tuple[PacketBlock, int]:
        consumed = pos
        if self.final and pos < self.n:
            if self.errors is not None:
                self.errors.add(
                    "truncated_bytes",
                    "partial TS packet at the end",
                    offset=self.base + pos,
                    n=self.n - pos,
                )
            consumed = self.n
        data = b"".join(self.pieces)
        offs = np.concatenate(self.offsets) if self.offsets else np.zeros(0, dtype=np.int64)
        return PacketBlock(data, offs), consumed


def iter_blocks(
    stream: Any, *, chunk_packets: int = 8192, errors: ErrorLog | None = None
) -> Iterator[PacketBlock]:
    """Blocks of whole packets read from a binary file object (or ``bytes``)."""
    if isinstance(stream, bytes | bytearray | memoryview):
        block, _ = split_packets(bytes(stream), errors=errors, final=True)
        if block.count:
            yield block
        return
    chunk = chunk_packets * TS_PACKET_SIZE
    pending = b""
    base = 0
    state = SplitState()
    # one chunk read ahead: when it starts with a sync byte, an aligned chunk is a block as
    # it is (no copy of its bytes, nothing held back to go in front of the next one)
    data = stream.read(chunk)
    while True:
        eof = not data
        nxt = stream.read(chunk) if data else b""
        buf = pending + data if pending else data
        if not buf:
            return
        block, used = split_packets(
            buf, base_offset=base, errors=errors, final=eof, state=state, following=nxt[:1]
        )
        if block.count:
            yield block
        pending = buf[used:]
        base += used
        if eof:
            return
        data = nxt


@dataclass(slots=True)
class PacketFields:
    """Vectorised header fields of a block (one numpy array per field)."""

    pid: np.ndarray
    pusi: np.ndarray
    tei: np.ndarray
    afc: np.ndarray
    cc: np.ndarray
    has_af: np.ndarray
    af_len: np.ndarray
    af_flags: np.ndarray

    @property
    def has_payload(self) -> np.ndarray:
        return (self.afc & 1).astype(bool)

    @property
    def has_pcr(self) -> np.ndarray:
        return self.has_af & (self.af_len > 0) & ((self.af_flags & 0x10) != 0)

    @property
    def discontinuity(self) -> np.ndarray:
        return self.has_af & (self.af_len > 0) & ((self.af_flags & 0x80) != 0)


def count_transport_errors(f: PacketFields, offsets: np.ndarray, errors: ErrorLog) -> None:
    """Count the packets of a block whose transport_error_indicator is set (located at the
    first)."""
    tei = np.flatnonzero(f.tei)
    if tei.size:
        errors.add(
            "transport_error",
            "transport_error_indicator set",
            offset=int(offsets[tei[0]]),
            pid=int(f.pid[tei[0]]),
            n=int(tei.size),
        )


def packet_fields(arr: np.ndarray) -> PacketFields:
    """The TS header fields of every packet of ``arr`` (shape ``(n, 188)``), (ISO/IEC 13818-1 2.4.3.2)."""
    # the 4 header bytes and the adaptation field's length and flags bytes of each packet, read
    # as one big-endian word each (two strided passes over the block; every field is then
    # taken from those small contiguous arrays, not by a pass of its own over the block)
    w = arr[:, :4].view(">u4")[:, 0].astype(np.uint32)
    af = arr[:, 4:6].view(">u2")[:, 0].astype(np.uint16)
    has_af = (w & 0x20) != 0
    return PacketFields(
        pid=((w >> 8) & 0x1FFF).astype(np.uint16),
        pusi=(w & 0x400000) != 0,
        tei=(w & 0x800000) != 0,
        afc=((w >> 4) & 3).astype(np.uint8),
        cc=(w & 0x0F).astype(np.uint8),
        has_af=has_af,
        af_len=((af >> 8) * has_af).astype(np.uint8),
        af_flags=((af & 0xFF) * has_af).astype(np.uint8),
    )


def packet_pids(data: bytes) -> np.ndarray:
    """PIDs of every packet of an aligned buffer: ``((b1 & 0x1F) << 8) | b2``."""
    arr = np.frombuffer(data, dtype=np.uint8).reshape(-1, TS_PACKET_SIZE)
    return ((arr[:, 1].astype(np.uint16) & 0x1F) << 8) | arr[:, 2]


class ContinuityChecker:
    """Continuity counters per PID across blocks (ISO/IEC 13818-1 2.4.3.3).

    The counter increments on every packet with payload; one duplicate is allowed; the null PID
    is not checked; a set discontinuity_indicator restarts the count.
    """

    def __init__(self) -> None:
        self.last: dict[int, int] = {}

    def check(
        self,
        fields: PacketFields,
        offsets: np.ndarray,
        errors: ErrorLog,
        pids: Iterable[int] | None = None,
    ) -> int:
        """Count the counter jumps of a block (``pids``: only those PIDs' packets), logged per
        PID in ascending PID order. Returns the number of jumps."""
        pid = fields.pid
        payload = (fields.afc & 1) != 0
        if pids is not None:
            payload &= pid_in(pid, pids)
        discontinuity = fields.discontinuity
        cc_all = fields.cc
        last = self.last
        found = 0
        # (the PIDs present: a count per PID value, linear; np.unique sorts)
        for p in present_pids(pid).tolist():
            if p == NULL_PID:
                continue
            # the PID's packets with payload, by index: one pass over the block, then the
            # counters and flags of just those (most PIDs have a few packets per block)
            at = np.flatnonzero((pid == p) & payload)
            if not at.size:
                continue
            cc = cc_all[at].astype(np.int16)
            prev = last.get(p)
            if prev is not None:
                d = (cc - np.concatenate(((prev,), cc[:-1]))) & 15
                disc = discontinuity[at]
            else:
                d = (cc[1:] - cc[:-1]) & 15
                disc = discontinuity[at[1:]]
            bad = (d != 1) & (d != 0) & ~disc
            nbad = int(np.count_nonzero(bad))
            if nbad:
                first = int(np.flatnonzero(bad)[0])
                j = at[first if prev is not None else first + 1]
                errors.add(
                    "continuity",
                    f"continuity counter jump on PID 0x{p:04X} ({nbad} in this block)",
                    offset=int(offsets[j]),
                    pid=p,
                    n=nbad,
                )
                found += nbad
            last[p] = int(cc[-1])
        return found


def read_pcr(packet: bytes | memoryview) -> int | None:
    """The PCR (27 MHz units) of one packet (at least its first 12 bytes), or None."""
    if not (packet[3] & 0x20) or packet[4] < 7 or not (packet[5] & 0x10):
        return None
    v = int.from_bytes(packet[6:12], "big")  # 33 bits base, 6 reserved, 9 bits extension
    return (v >> 15) * 300 + (v & 0x1FF)


def payload_offset(packet: bytes | memoryview) -> int:
    """Offset of the payload in a packet (188 when it has none)."""
    afc = (packet[3] >> 4) & 3
    if not afc & 1:
        return TS_PACKET_SIZE
    if afc & 2:
        return min(5 + packet[4], TS_PACKET_SIZE)
    return 4


# --------------------------------------------------------------------------- writing packets


def ts_header(pid: int, cc: int, *, pusi: bool, afc: int = 1) -> bytes:
    return bytes(
        (SYNC_BYTE, (0x40 if pusi else 0) | (pid >> 8), pid & 0xFF, (afc << 4) | (cc & 15))
    )


def packetize(pid: int, payload: bytes, cc: int, *, stuff_psi: bool = False) -> tuple[bytes, int]:
    """Cut ``payload`` (a whole PES packet, or pointer_field + PSI sections) into TS packets.

    The first packet has payload_unit_start_indicator set. The last one is filled with
    adaptation-field stuffing (PES) or with 0xFF after the section (PSI, ``stuff_psi``).
    Returns the packets and the next continuity counter.
    """
    n = len(payload)
    hi, lo = pid >> 8, pid & 0xFF
    full, rest = divmod(n, 184)
    out: list[bytes] = []
    for k in range(full):
        out.append(bytes((SYNC_BYTE, (0 if k else 0x40) | hi, lo, 0x10 | ((cc + k) & 15))))
        out.append(payload[k * 184 : (k + 1) * 184])
    if rest or not full:  # the short last packet (the only one of an empty payload)
        pusi, c = (0 if full else 0x40) | hi, (cc + full) & 15
        stuffing = 184 - rest
        if stuff_psi:  # 0xFF after the section
            out += (
                bytes((SYNC_BYTE, pusi, lo, 0x10 | c)),
                payload[full * 184 :],
                b"\xff" * stuffing,
            )
        else:  # an adaptation field of this many bytes (incl. its length byte)
            af = (
                b"\x00" if stuffing == 1 else bytes((stuffing - 1, 0x00)) + b"\xff" * (stuffing - 2)
            )
            out += (bytes((SYNC_BYTE, pusi, lo, 0x30 | c)), af, payload[full * 184 :])
        full += 1
    return b"".join(out), (cc + full) & 15


def psi_section(table_id: int, table_id_extension: int, version: int, body: bytes) -> bytes:
    """One long-form PSI section (section_number 0 of 0) with its CRC-32."""
    length = 5 + len(body) + 4
    if length > 1021:
        raise LimitError(
            "PSI section too long",
            field="section_length",
            rule="ISO/IEC 13818-1 2.4.4.9: section_length <= 1021",
            expected="<= 1021",
            got=length,
        )
    head = pack_fields(
        PSI_SECTION_HEADER,
        {
            "table_id": table_id,
            "section_syntax_indicator": 1,
            "private_indicator": 0,
            "section_length": length,
            "table_id_extension": table_id_extension,
            "version_number": version & 31,
            "current_next_indicator": 1,
            "section_number": 0,
            "last_section_number": 0,
        },
    )
    sec = head + body
    return sec + crc32_mpeg2(sec).to_bytes(4, "big")


# --------------------------------------------------------------------------- PSI tables


@dataclass(slots=True)
class Descriptor:
    tag: int
    data: bytes

    def to_bytes(self) -> bytes:
        return bytes((self.tag, len(self.data))) + self.data

    @property
    def registration(self) -> bytes | None:
        """format_identifier of a registration_descriptor (tag 5)."""
        return self.data[:4] if self.tag == 0x05 and len(self.data) >= 4 else None

    @property
    def metadata_format_identifier(self) -> bytes | None:
        """format identifier of a metadata_descriptor (tag 0x26) with metadata_format 0xFF."""
        if self.tag != 0x26 or len(self.data) < 3:
            return None
        pos = 2
        if self.data[0:2] == b"\xff\xff":
            pos = 6
        if len(self.data) < pos + 1:
            return None
        if self.data[pos] == 0xFF:
            return self.data[pos + 1 : pos + 5]
        return None

    @property
    def metadata_service_id(self) -> int | None:
        if self.tag != 0x26:
            return None
        pos = 6 if self.data[0:2] == b"\xff\xff" else 2
        pos += 5 if len(self.data) > pos and self.data[pos] == 0xFF else 1
        return self.data[pos] if len(self.data) > pos else None


def parse_descriptors(data: bytes, offset: int = 0) -> list[Descriptor]:
    out: list[Descriptor] = []
    pos = 0
    while pos + 2 <= len(data):
        tag, ln = data[pos], data[pos + 1]
        if pos + 2 + ln > len(data):
            raise ParseError(
                "descriptor runs past its loop",
                offset=offset + pos,
                field=f"descriptor 0x{tag:02X}",
                rule="ISO/IEC 13818-1 2.6 descriptor_length",
                expected=f"<= {len(data) - pos - 2}",
                got=ln,
            )
        out.append(Descriptor(tag, bytes(data[pos + 2 : pos + 2 + ln])))
        pos += 2 + ln
    return out


@dataclass(slots=True)
class ElementaryStream:
    stream_type: int
    pid: int
    descriptors: list[Descriptor] = field(default_factory=list)

    @property
    def kind(self) -> str:
        if self.stream_type in VIDEO_STREAM_TYPES:
            return "video"
        if self.is_klv:
            return "klv"
        return "other"

    @property
    def carriage(self) -> str | None:
        """'sync' (0x15 with a KLVA metadata_descriptor), 'async' (0x06 + KLVA), or None."""
        if not self.is_klv:
            return None
        return "sync" if self.stream_type == STREAM_TYPE_METADATA_PES else "async"

    @property
    def is_klv(self) -> bool:
        if self.stream_type == STREAM_TYPE_METADATA_PES:
            return any(
                d.metadata_format_identifier == KLVA or d.registration == KLVA
                for d in self.descriptors
            )
        if self.stream_type == STREAM_TYPE_PRIVATE_PES:
            return any(d.registration == KLVA for d in self.descriptors)
        return False

    @property
    def codec(self) -> str:
        return STREAM_TYPES.get(self.stream_type, f"stream_type 0x{self.stream_type:02X}")

    def to_bytes(self) -> bytes:
        info = b"".join(d.to_bytes() for d in self.descriptors)
        return (
            pack_fields(
                PMT_ES_ENTRY,
                {
                    "stream_type": self.stream_type,
                    "elementary_pid": self.pid,
                    "es_info_length": len(info),
                },
            )
            + info
        )


@dataclass(slots=True)
class Program:
    """One PMT: program number, its PMT PID, PCR PID, descriptors and streams."""

    program_number: int
    pmt_pid: int
    pcr_pid: int = NULL_PID
    version: int = 0
    descriptors: list[Descriptor] = field(default_factory=list)
    streams: list[ElementaryStream] = field(default_factory=list)

    def stream(self, pid: int) -> ElementaryStream | None:
        for s in self.streams:
            if s.pid == pid:
                return s
        return None

    @property
    def video(self) -> ElementaryStream | None:
        for s in self.streams:
            if s.kind == "video":
                return s
        return None

    @property
    def klv_streams(self) -> list[ElementaryStream]:
        prog_klva = any(d.registration == KLVA for d in self.descriptors)
        out = []
        for s in self.streams:
            if s.is_klv or (prog_klva and s.stream_type == STREAM_TYPE_PRIVATE_PES):
                out.append(s)
        return out

    def section(self) -> bytes:
        """This program's PMT as one section (table_id 2)."""
        info = b"".join(d.to_bytes() for d in self.descriptors)
        body = pack_fields(PMT_HEADER, {"pcr_pid": self.pcr_pid, "program_info_length": len(info)})
        body += info + b"".join(s.to_bytes() for s in self.streams)
        return psi_section(0x02, self.program_number, self.version, body)


def parse_pat(section: bytes, offset: int = 0) -> tuple[int, int, dict[int, int]]:
    """(transport_stream_id, version, {program_number: PMT PID}) of a checked PAT section."""
    h = unpack_fields(PSI_SECTION_HEADER, section)
    if h["table_id"] != 0:
        raise ParseError(
            "not a PAT",
            offset=offset,
            field="table_id",
            rule="ISO/IEC 13818-1 2.4.4.3",
            expected=0,
            got=h["table_id"],
        )
    progs: dict[int, int] = {}
    end = 3 + h["section_length"] - 4
    for pos in range(8, end - 3, 4):
        e = unpack_fields(PAT_ENTRY, section, pos)
        if e["program_number"] != 0:
            progs[e["program_number"]] = e["pid"]
    return h["table_id_extension"], h["version_number"], progs


def parse_pmt(section: bytes, pmt_pid: int, offset: int = 0) -> Program:
    """The program of a checked PMT section."""
    h = unpack_fields(PSI_SECTION_HEADER, section)
    if h["table_id"] != 2:
        raise ParseError(
            "not a PMT",
            offset=offset,
            field="table_id",
            rule="ISO/IEC 13818-1 2.4.4.8",
            expected=2,
            got=h["table_id"],
        )
    end = 3 + h["section_length"] - 4
    ph = unpack_fields(PMT_HEADER, section, 8)
    pos = 12
    pil = ph["program_info_length"]
    if pos + pil > end:
        raise ParseError(
            "program_info_length runs past the section",
            offset=offset + 10,
            field="program_info_length",
            rule="ISO/IEC 13818-1 2.4.4.8",
            expected=f"<= {end - pos}",
            got=pil,
        )
    prog = Program(
        program_number=h["table_id_extension"],
        pmt_pid=pmt_pid,
        pcr_pid=ph["pcr_pid"],
        version=h["version_number"],
        descriptors=parse_descriptors(section[pos : pos + pil], offset + pos),
    )
    pos += pil
    while pos + 5 <= end:
        e = unpack_fields(PMT_ES_ENTRY, section, pos)
        ln = e["es_info_length"]
        if pos + 5 + ln > end:
            raise ParseError(
                "ES_info_length runs past the section",
                offset=offset + pos + 3,
                field="ES_info_length",
                rule="ISO/IEC 13818-1 2.4.4.8",
                expected=f"<= {end - pos - 5}",
                got=ln,
            )
        prog.streams.append(
            ElementaryStream(
                e["stream_type"],
                e["elementary_pid"],
                parse_descriptors(section[pos + 5 : pos + 5 + ln], offset + pos + 5),
            )
        )
        pos += 5 + ln
    return prog


def pat_section(transport_stream_id: int, version: int, programs: dict[int, int]) -> bytes:
    body = b"".join(
        pack_fields(PAT_ENTRY, {"program_number": n, "pid": pid})
        for n, pid in sorted(programs.items())
    )
    return psi_section(0x00, transport_stream_id, version, body)


def check_section(section: bytes, offset: int = 0) -> None:
    """Raise ParseError unless ``section`` is a whole long-form section with a good CRC."""
    if len(section) < 12:
        raise ParseError(
            "PSI section too short",
            offset=offset,
            field="section_length",
            rule="ISO/IEC 13818-1 2.4.4",
            expected=">= 12 bytes",
            got=len(section),
        )
    if not section[1] & 0x80:
        raise ParseError(
            "section_syntax_indicator is 0",
            offset=offset,
            field="section_syntax_indicator",
            rule="ISO/IEC 13818-1 2.4.4.5",
            expected=1,
            got=0,
        )
    if crc32_mpeg2(section) != 0:
        raise ParseError(
            "PSI CRC-32 mismatch",
            offset=offset,
            field="CRC_32",
            rule="ISO/IEC 13818-1 Annex A",
            expected=f"0x{crc32_mpeg2(section[:-4]):08X}",
            got=f"0x{int.from_bytes(section[-4:], 'big'):08X}",
        )


class SectionAssembler:
    """PSI sections of one PID, reassembled across packets (pointer_field aware)."""

    __slots__ = ("buf", "offset")

    def __init__(self) -> None:
        self.buf: bytearray | None = None
        self.offset = 0

    def reset(self) -> None:
        self.buf = None

    def push(
        self, payload: bytes, pusi: bool, offset: int, errors: ErrorLog, pid: int
    ) -> list[tuple[bytes, int]]:
        out: list[tuple[bytes, int]] = []
        if pusi:
            if not payload:
                return out
            ptr = payload[0]
            if 1 + ptr > len(payload):
                errors.add("psi", "pointer_field past the packet", offset=offset, pid=pid)
                self.buf = None
                return out
            if self.buf is not None:
                self.buf += payload[1 : 1 + ptr]
                self._drain(out, errors, pid)
            self.buf = bytearray(payload[1 + ptr :])
            self.offset = offset + 4 + 1 + ptr
        elif self.buf is not None:
            self.buf += payload
        else:
            return out
        self._drain(out, errors, pid)
        return out

    def _drain(self, out: list[tuple[bytes, int]], errors: ErrorLog, pid: int) -> None:
        buf = self.buf
        while buf is not None and len(buf) >= 3:
            if buf[0] == 0xFF:  # stuffing: rest of the packet is padding
                self.buf = None
                return
            ln = ((buf[1] & 0x0F) << 8) | buf[2]
            if ln > 1021:
                errors.add("psi", f"section_length {ln} > 1021", offset=self.offset, pid=pid)
                self.buf = None
                return
            if len(buf) < 3 + ln:
                return
            out.append((bytes(buf[: 3 + ln]), self.offset))
            del buf[: 3 + ln]
            self.offset += 3 + ln
        if buf is not None and len(buf) == 0:
            self.buf = bytearray()


# --------------------------------------------------------------------------- PES


@dataclass(slots=True)
class PesHeader:
    stream_id: int
    packet_length: int  #: PES_packet_length (0 = unbounded, video only)
    header_size: int  #: bytes before the payload
    pts: int | None = None
    dts: int | None = None
    data_alignment: bool = False


def parse_pes_header(b: bytes | memoryview, offset: int = 0) -> PesHeader:
    """The PES header at the start of ``b`` (ISO/IEC 13818-1 2.4.3.6)."""
    if len(b) < 6:
        raise ParseError(
            "PES header cut short",
            offset=offset,
            field="PES_packet_length",
            rule="ISO/IEC 13818-1 2.4.3.6",
            expected=">= 6 bytes",
            got=len(b),
        )
    if b[0] != 0 or b[1] != 0 or b[2] != 1:
        raise ParseError(
            "no PES start code",
            offset=offset,
            field="packet_start_code_prefix",
            rule="ISO/IEC 13818-1 2.4.3.6",
            expected="00 00 01",
            got=bytes(b[:3]).hex(" "),
        )
    sid = b[3]
    plen = (b[4] << 8) | b[5]
    if sid in _NO_OPTIONAL_HEADER:
        return PesHeader(sid, plen, 6)
    if len(b) < 9:
        raise ParseError(
            "PES header cut short",
            offset=offset,
            field="PES_header_data_length",
            rule="ISO/IEC 13818-1 2.4.3.6",
            expected=">= 9 bytes",
            got=len(b),
        )
    if b[6] & 0xC0 != 0x80:
        raise ParseError(
            "PES optional header does not start with '10'",
            offset=offset + 6,
            field="marker_bits",
            rule="ISO/IEC 13818-1 2.4.3.6",
            expected="10",
            got=f"{b[6] >> 6:02b}",
        )
    flags = b[7] >> 6
    hlen = b[8]
    size = 9 + hlen
    if len(b) < size:
        raise ParseError(
            "PES header cut short",
            offset=offset,
            field="PES_header_data_length",
            rule="ISO/IEC 13818-1 2.4.3.6",
            expected=f">= {size} bytes",
            got=len(b),
        )
    if plen and plen + 6 < size:
        raise ParseError(
            "PES header longer than the PES packet",
            offset=offset + 4,
            field="PES_packet_length",
            rule="ISO/IEC 13818-1 2.4.3.6",
            expected=f">= {size - 6}",
            got=plen,
        )
    pts = dts = None
    if flags == 1:
        raise ParseError(
            "PTS_DTS_flags '01' is forbidden",
            offset=offset + 7,
            field="PTS_DTS_flags",
            rule="ISO/IEC 13818-1 2.4.3.7",
            expected="00, 10 or 11",
            got="01",
        )
    if flags & 2:
        if hlen < 5:
            raise ParseError(
                "PTS does not fit in the PES header",
                offset=offset + 8,
                field="PES_header_data_length",
                rule="ISO/IEC 13818-1 2.4.3.7",
                expected=">= 5",
                got=hlen,
            )
        pts = decode_timestamp(b, 9)
        if flags == 3:
            if hlen < 10:
                raise ParseError(
                    "DTS does not fit in the PES header",
                    offset=offset + 8,
                    field="PES_header_data_length",
                    rule="ISO/IEC 13818-1 2.4.3.7",
                    expected=">= 10",
                    got=hlen,
                )
            dts = decode_timestamp(b, 14)
    return PesHeader(sid, plen, size, pts, dts, bool(b[6] & 0x04))


def pes_packet(
    stream_id: int, payload: bytes, *, pts: int | None = None, aligned: bool = True
) -> bytes:
    """A bounded PES packet with the optional header (PTS only when given)."""
    opt = encode_timestamp(pts) if pts is not None else b""
    length = 3 + len(opt) + len(payload)
    if length > 0xFFFF:
        raise LimitError(
            "PES packet too long",
            field="PES_packet_length",
            rule="ISO/IEC 13818-1 2.4.3.7: PES_packet_length <= 65535",
            expected="<= 65535",
            got=length,
        )
    head = bytes(
        (
            0,
            0,
            1,
            stream_id,
            length >> 8,
            length & 0xFF,
            0x84 if aligned else 0x80,
            0x80 if pts is not None else 0x00,
            len(opt),
        )
    )
    return head + opt + payload


# --------------------------------------------------------------------------- demuxer


@dataclass(slots=True)
class PesUnit:
    """One reassembled PES packet."""

    pid: int
    stream_id: int
    pts: int | None
    dts: int | None
    data: bytes  #: payload after the PES header
    offset: int  #: byte offset of its first TS packet
    data_alignment: bool
    random_access: bool = False
    complete: bool = True


@dataclass(slots=True)
class VideoFrame:
    """A video PES start: one access unit."""

    pid: int
    index: int
    pts: int | None
    dts: int | None
    offset: int
    random_access: bool


class _PesState:
    __slots__ = ("buf", "offset", "random_access", "want")

    def __init__(self) -> None:
        self.buf: bytearray | None = None
        self.offset = 0
        self.random_access = False
        self.want = 0


class TsDemuxer:
    """A lenient demuxer: PAT, PMT, PES of selected PIDs, video frame starts, PCR.

    ``payload_pids`` are reassembled as PES (by default every non-video elementary stream);
    video PIDs only have their PES headers read (``VideoFrame``) unless ``video_payload``;
    ``frames=False``: not even those (no ``frames``: the PSI, PCRs and PID counts only).
    Faults are counted in ``errors`` (``continuity=False``: not the continuity counters',
    for a look whose faults are counted elsewhere); nothing short of a programming error
    raises.
    """

    def __init__(
        self,
        *,
        source: str | None = None,
        video_payload: bool = False,
        payload_pids: set[int] | None = None,
        frames: bool = True,
        continuity: bool = True,
    ) -> None:
        self.errors = ErrorLog(source)
        self.check_continuity = continuity
        self.video_payload = video_payload
        self.read_frames = frames
        self.payload_pids_override = payload_pids
        self.transport_stream_id: int | None = None
        self.pat_version: int | None = None
        self.pat: dict[int, int] = {}
        self.programs: dict[int, Program] = {}  #: by program number
        self.pes_units: list[PesUnit] = []
        self.frames: list[VideoFrame] = []
        self.pcrs: list[tuple[int, int, int]] = []  #: (offset, pid, pcr 27 MHz)
        self.psi_offsets: dict[int, list[int]] = {}  #: pid -> offsets of good sections (PAT/PMT)
        self.packets = 0
        self.pid_counts: dict[int, int] = {}
        self._sections: dict[int, SectionAssembler] = {}
        self._good: dict[int, bytes] = {}  # the last good section of each PSI PID
        self._pes: dict[int, _PesState] = {}
        self._cc = ContinuityChecker()
        self._frame_index = 0

    # ---- what the PMTs say
    def stream_for(self, pid: int) -> tuple[Program, ElementaryStream] | None:
        for prog in self.programs.values():
            s = prog.stream(pid)
            if s is not None:
                return prog, s
        return None

    @property
    def video_pids(self) -> set[int]:
        return {s.pid for p in self.programs.values() for s in p.streams if s.kind == "video"}

    @property
    def klv_pids(self) -> set[int]:
        return {s.pid for p in self.programs.values() for s in p.klv_streams}

    def _payload_pids(self) -> set[int]:
        if self.payload_pids_override is not None:
            return set(self.payload_pids_override)
        pids = {s.pid for p in self.programs.values() for s in p.streams if s.kind != "video"}
        if self.video_payload:
            pids |= self.video_pids
        return pids

    # ---- feeding
    def feed_file(self, path: str, *, chunk_packets: int = 8192) -> TsDemuxer:
        with open(path, "rb") as f:
            for block in iter_blocks(f, chunk_packets=chunk_packets, errors=self.errors):
                self.feed_block(block)
        self.flush()
        return self

    def feed_bytes(self, data: bytes) -> TsDemuxer:
        for block in iter_blocks(data, errors=self.errors):
            self.feed_block(block)
        self.flush()
        return self

    def feed_block(self, block: PacketBlock) -> None:
        arr = block.array()
        f = packet_fields(arr)
        offsets = block.offsets
        n = block.count
        self.packets += n
        counts = np.bincount(f.pid)
        upid = np.flatnonzero(counts)
        for p, c in zip(upid.tolist(), counts[upid].tolist(), strict=True):
            self.pid_counts[p] = self.pid_counts.get(p, 0) + c
        count_transport_errors(f, offsets, self.errors)
        if self.check_continuity:
            self._cc.check(f, offsets, self.errors)
        for j in np.flatnonzero(f.has_pcr).tolist():
            pcr = read_pcr(block.data[j * TS_PACKET_SIZE : j * TS_PACKET_SIZE + 12])
            if pcr is not None:
                self.pcrs.append((int(offsets[j]), int(f.pid[j]), pcr))
        data = block.data
        start = 0
        while start < n:
            psi = set(self.pat.values()) | {PAT_PID}
            payload_pids = self._payload_pids()
            video = self.video_pids - payload_pids if self.read_frames else set()
            pid = f.pid[start:]
            mask = pid_in(pid, psi | payload_pids)
            if video:
                mask |= pid_in(pid, video) & f.pusi[start:]
            idx = np.flatnonzero(mask) + start
            changed = False
            for j in idx.tolist():
                p = int(f.pid[j])
                pkt = data[j * TS_PACKET_SIZE : (j + 1) * TS_PACKET_SIZE]
                off = int(offsets[j])
                if f.tei[j]:
                    if p in self._pes:
                        self._pes[p].buf = None
                    continue
                if p in psi:
                    if self._psi_packet(p, pkt, bool(f.pusi[j]), off):
                        changed = True
                        start = j + 1
                        break
                elif p in payload_pids:
                    self._pes_packet(
                        p,
                        pkt,
                        bool(f.pusi[j]),
                        off,
                        bool(f.has_af[j] and f.af_len[j] and f.af_flags[j] & 0x40),
                    )
                else:
                    self._video_start(
                        p, pkt, off, bool(f.has_af[j] and f.af_len[j] and f.af_flags[j] & 0x40)
                    )
            if not changed:
                break

    def flush(self) -> None:
        for pid, st in self._pes.items():
            if st.buf:
                self._finish_pes(pid, st, complete=st.want == 0)
            st.buf = None

    # ---- PSI
    def _psi_packet(self, pid: int, pkt: bytes, pusi: bool, off: int) -> bool:
        asm = self._sections.setdefault(pid, SectionAssembler())
        po = payload_offset(pkt)
        changed = False
        for sec, soff in asm.push(pkt[po:], pusi, off, self.errors, pid):
            if self._good.get(pid) == sec:  # a repetition: checked and applied already
                self.psi_offsets[pid].append(off)
                continue
            try:
                check_section(sec, soff)
            except ParseError as exc:
                self.errors.add(
                    "crc" if exc.field == "CRC_32" else "psi", exc.message, offset=soff, pid=pid
                )
                continue
            self.psi_offsets.setdefault(pid, []).append(off)
            try:
                if pid == PAT_PID and sec[0] == 0x00:
                    tsid, ver, progs = parse_pat(sec, soff)
                    if progs != self.pat or ver != self.pat_version:
                        self.pat = progs
                        self.pat_version = ver
                        self.transport_stream_id = tsid
                        changed = True
                elif sec[0] == 0x02:
                    prog = parse_pmt(sec, pid, soff)
                    old = self.programs.get(prog.program_number)
                    if old != prog:
                        self.programs[prog.program_number] = prog
                        changed = True
                self._good[pid] = sec
            except ParseError as exc:
                self.errors.add("psi", exc.message, offset=exc.offset, pid=pid)
        return changed

    # ---- PES
    def _video_start(self, pid: int, pkt: bytes, off: int, rai: bool) -> None:
        po = payload_offset(pkt)
        pts = dts = None
        try:
            h = parse_pes_header(pkt[po:], off + po)
            pts, dts = h.pts, h.dts
        except ParseError as exc:
            self.errors.add("pes", exc.message, offset=exc.offset, pid=pid)
        self.frames.append(VideoFrame(pid, self._frame_index, pts, dts, off, rai))
        self._frame_index += 1

    def _pes_packet(self, pid: int, pkt: bytes, pusi: bool, off: int, rai: bool) -> None:
        st = self._pes.get(pid)
        if st is None:
            st = self._pes[pid] = _PesState()
        payload = pkt[payload_offset(pkt) :]
        if pusi:
            if st.buf is not None and st.buf:
                self._finish_pes(pid, st, complete=st.want == 0)
            st.buf = bytearray(payload)
            st.offset = off
            st.random_access = rai
            st.want = 0
            if len(payload) >= 6 and payload[:3] == b"\x00\x00\x01":
                plen = (payload[4] << 8) | payload[5]
                st.want = plen + 6 if plen else 0
            if self.video_pids and pid in self.video_pids:
                self._video_start(pid, pkt, off, rai)
        elif st.buf is None:
            return
        else:
            st.buf += payload
            if len(st.buf) > MAX_PES_BYTES:
                self.errors.add(
                    "pes", "PES larger than the buffer limit, dropped", offset=st.offset, pid=pid
                )
                st.buf = None
                return
        if st.want and len(st.buf) >= st.want:
            self._finish_pes(pid, st, complete=True)
            st.buf = None

    def _finish_pes(self, pid: int, st: _PesState, *, complete: bool) -> None:
        buf = bytes(st.buf or b"")
        if st.want and len(buf) > st.want:
            buf = buf[: st.want]
        try:
            h = parse_pes_header(buf, st.offset)
        except ParseError as exc:
            self.errors.add("pes", exc.message, offset=exc.offset, pid=pid)
            return
        if st.want and len(buf) < st.want:
            self.errors.add(
                "pes", f"PES cut short ({len(buf)} of {st.want} bytes)", offset=st.offset, pid=pid
            )
            complete = False
        self.pes_units.append(
            PesUnit(
                pid,
                h.stream_id,
                h.pts,
                h.dts,
                buf[h.header_size :],
                st.offset,
                h.data_alignment,
                st.random_access,
                complete,
            )
        )


# --------------------------------------------------------------------------- codec sniffing


def sniff_video_codec(es: bytes) -> int | None:
    """Guess the stream_type of a video elementary-stream start (for streams without a PMT)."""
    i = es.find(b"\x00\x00\x01")
    while 0 <= i < len(es) - 4:
        nal = es[i + 3]
        if nal == 0xB3:  # MPEG-1/2 sequence header
            return 0x02
        if nal in (0x00, 0xB5, 0xB8):  # MPEG-2 picture / extension / GOP
            return 0x02
        if nal & 0x80 == 0:
            t264 = nal & 0x1F
            t265 = (nal >> 1) & 0x3F
            if es[i + 4 : i + 5] == b"\x01" and t265 in (32, 33, 34, 35, 19, 20, 1):
                return 0x24
            if t264 in (7, 8, 9, 5, 1, 6):
                return 0x1B
        i = es.find(b"\x00\x00\x01", i + 3)
    return None


__all__ = [
    "KLVA",
    "METADATA_DESCRIPTOR",
    "METADATA_STD_DESCRIPTOR",
    "PAT_ENTRY",
    "PAT_PID",
    "PCR_CLOCK",
    "PMT_ES_ENTRY",
    "PMT_HEADER",
    "PSI_SECTION_HEADER",
    "PTS_CLOCK",
    "STREAM_TYPES",
    "TS_PACKET_SIZE",
    "VIDEO_STREAM_TYPES",
    "ContinuityChecker",
    "Descriptor",
    "ElementaryStream",
    "ErrorLog",
    "PacketBlock",
    "PesHeader",
    "PesUnit",
    "Program",
    "TsDemuxer",
    "VideoFrame",
    "check_section",
    "count_transport_errors",
    "crc32_mpeg2",
    "decode_timestamp",
    "encode_timestamp",
    "iter_blocks",
    "pack_fields",
    "packet_fields",
    "packet_pids",
    "packetize",
    "parse_descriptors",
    "parse_pat",
    "parse_pes_header",
    "parse_pmt",
    "pat_section",
    "pes_packet",
    "pid_in",
    "present_pids",
    "psi_section",
    "pts_diff",
    "read_pcr",
    "sniff_video_codec",
    "split_packets",
    "timestamp_bits",
    "unpack_fields",
]
