"""KLV in MPEG-2 transport streams, MISB ST 1402: reading both carriages, and inserting.

STANAG 4586 requires the CCI's motion imagery to follow STANAG 4609 with EG0601 KLV metadata
(seed L17256-17257, L17708-17716; IER matrix L18150-18156: "KLV Metadata ... Continuous ...
metadata as the video is transmitted"), time-tagged against a common time reference with the
payload data (seed L16455-16461). STANAG 4609 carries that KLV per MISB ST 1402:

* **synchronous**: PMT stream_type 0x15 with a metadata_descriptor (format identifier "KLVA")
  and a metadata_STD_descriptor; PES stream_id 0xFC with the PTS of the video frame the
  metadata describes; the PES payload is a metadata access unit of AU cells (5-byte header);
* **asynchronous**: stream_type 0x06 with a registration descriptor "KLVA"; PES stream_id 0xBD
  without PTS.

Writing is strict (exactly the above); reading is lenient: stream_id 0xBD or 0xFC, a PTS or
not (FFmpeg writes async KLV as 0xFC with a PTS), AU cells only when stream_type is 0x15 and the
bytes really are cells, KLV packets reassembled across PES by their BER length, and several KLV
PIDs per program.

:func:`insert_klv` adds (or replaces) a KLV PID in an existing stream while copying every
packet of the video PID through byte for byte; its per-frame hook ``packet_for_frame(frame_index,
pts_90k) -> bytes | None`` is where telemetry sources (CSV, packets file, DLI recordings, live
DLI) plug in.
"""

from __future__ import annotations

import heapq
import itertools
import os
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, BinaryIO, Literal, cast

import numpy as np

from gateway.errors import ParseError, ValidationError

from .ts import (
    KLV_KEY_PREFIX,
    KLVA,
    METADATA_DESCRIPTOR,
    METADATA_STD_DESCRIPTOR,
    NULL_PID,
    PAT_PID,
    PCR_CLOCK,
    PTS_CLOCK,
    PTS_MODULO,
    STREAM_ID_METADATA,
    STREAM_ID_PRIVATE_1,
    STREAM_TYPE_METADATA_PES,
    STREAM_TYPE_PRIVATE_PES,
    TS_PACKET_SIZE,
    VIDEO_STREAM_TYPES,
    ContinuityChecker,
    Descriptor,
    ElementaryStream,
    ErrorLog,
    PacketBlock,
    PacketFields,
    Program,
    SectionAssembler,
    TsDemuxer,
    VideoFrame,
    check_section,
    count_transport_errors,
    iter_blocks,
    pack_fields,
    packet_fields,
    packetize,
    parse_pat,
    parse_pes_header,
    parse_pmt,
    pat_section,
    payload_offset,
    pes_packet,
    pid_in,
    pts_diff,
    read_pcr,
    sniff_video_codec,
    timestamp_bits,
)
from .tstd import MAX_METADATA_DELAY_S, MetadataStd, TstdResult, descriptor_for, simulate

Mode = Literal["sync", "async"]
PCR_MODULO = (1 << 33) * 300
#: PCR steps longer than this are taken as discontinuities, not measured (a rate from them
#: would be meaningless)
MAX_PCR_GAP_S = 5.0
PacketForFrame = Callable[[int, int], "bytes | None"]

# ----------------------------------------------------------------------------- descriptors

#: CBR mode: a queued packet waits at most this many frames for a null slot (ST 1402 wants
#: synchronous metadata in the decoder for at most 1 s)
CBR_MAX_WAIT_FRAMES = 10
#: PSI pacing: the packet gap between PSI repetitions is set from the slowest packet rate of
#: this many recent PCR intervals (a conservative gap when the bit rate varies)
PSI_RATE_WINDOW = 2
#: ... times this factor (1: positions and rates both count output places, and the slowest of
#: the recent intervals already errs on the short side)
PSI_GAP_MARGIN = 0.9
#: a frame start carries the PSI (rather than a paced slot between frames) once this share of
#: the gap has passed, so that at ordinary frame rates the tables still go out ahead of frames
PSI_FRAME_SHARE = 0.9
#: synchronous metadata is held back (in presentation order) while it would otherwise wait
#: longer than this in the decoder (ST 1402: at most 1 s; the margin covers the estimate)
SYNC_TARGET_DELAY_S = 0.8
#: ... but never so long that it might reach the decoder less than this ahead of its PTS
SYNC_GUARD_S = 0.15
#: buffers per system call when :func:`insert_klv` writes a block's pieces to its own output
#: file (one ``writev``: the pieces go from the input's buffers to the file, no copy between)
IOV_MAX = os.sysconf("SC_IOV_MAX") if hasattr(os, "sysconf") else 1024
#: a null packet (PID 0x1FFF), filler in CBR mode
NULL_PACKET = bytes((0x47, 0x1F, 0xFF, 0x10)) + b"\xff" * 184

#: registration_descriptor "KLVA" (ST 1402: in the ES loop of the KLV stream)
KLVA_REGISTRATION = Descriptor(0x05, KLVA)


def metadata_descriptor(service_id: int = 0) -> Descriptor:
    """metadata_descriptor: application format 0x0100, format 0xFF + "KLVA", the service id,
    decoder_config_flags 000, DSM-CC flag 0, reserved 1111 (``26 09 01 00 FF 4B 4C 56 41 ss 0F``)."""
    body = pack_fields(
        METADATA_DESCRIPTOR,
        {
            "metadata_application_format": 0x0100,
            "metadata_format": 0xFF,
            "metadata_format_identifier": int.from_bytes(KLVA, "big"),
            "metadata_service_id": service_id & 0xFF,
            "decoder_config_flags": 0,
            "dsm_cc_flag": 0,
        },
    )
    return Descriptor(0x26, body)


#: metadata_STD_descriptor with zero leak rates and buffer size (``27 09 C0 00 00`` x3), as
#: every writer examined puts it: a T-STD with these values delivers nothing (tstd.py). Kept
#: for reference; the inserter writes :func:`metadata_std_descriptor` of real values.
METADATA_STD = Descriptor(0x27, pack_fields(METADATA_STD_DESCRIPTOR, {}))


def metadata_std_descriptor(std: MetadataStd | None = None) -> Descriptor:
    """metadata_STD_descriptor (tag 0x27) with the given leak rates and buffer size (default:
    :func:`gateway.klv.tstd.descriptor_for` an unknown rate)."""
    return Descriptor(0x27, (std or descriptor_for(None)).to_bytes())


def klv_stream(
    pid: int, mode: Mode, service_id: int = 0, std: MetadataStd | None = None
) -> ElementaryStream:
    """The PMT entry of a KLV stream in the given carriage."""
    if mode == "sync":
        return ElementaryStream(
            STREAM_TYPE_METADATA_PES,
            pid,
            [KLVA_REGISTRATION, metadata_descriptor(service_id), metadata_std_descriptor(std)],
        )
    return ElementaryStream(STREAM_TYPE_PRIVATE_PES, pid, [KLVA_REGISTRATION])


# ----------------------------------------------------------------------------- AU cells

#: cell_fragment_indication values (ISO/IEC 13818-1 Table 2-97)
FRAG_COMPLETE, FRAG_FIRST, FRAG_MIDDLE, FRAG_LAST = 0b11, 0b10, 0b00, 0b01
MAX_CELL_DATA = 0xFFFF - 3 - 5 - 5  #: one cell per PES with PTS
MAX_ASYNC_PES_DATA = 0xFFFF - 3


def au_cell(
    data: bytes,
    sequence_number: int,
    *,
    service_id: int = 0,
    fragment: int = FRAG_COMPLETE,
    random_access: bool = True,
) -> bytes:
    """A metadata AU cell: service id, sequence number, flags, 16-bit length, data."""
    flags = (fragment << 6) | (0x10 if random_access else 0) | 0x0F
    n = len(data)
    return bytes((service_id & 0xFF, sequence_number & 0xFF, flags, n >> 8, n & 0xFF)) + data


@dataclass(slots=True)
class AuCell:
    service_id: int
    sequence_number: int
    fragment: int
    random_access: bool
    data: bytes


def parse_au_cells(payload: bytes, offset: int = 0) -> list[AuCell]:
    """The AU cells of a synchronous metadata PES payload; ParseError if they do not tile it."""
    cells: list[AuCell] = []
    pos = 0
    n = len(payload)
    while pos < n:
        if pos + 5 > n:
            raise ParseError(
                "AU cell header cut short",
                offset=offset + pos,
                field="au_cell_data_length",
                rule="ISO/IEC 13818-1 2.12.4 metadata AU cell",
                expected="5 header bytes",
                got=n - pos,
            )
        flags = payload[pos + 2]
        ln = (payload[pos + 3] << 8) | payload[pos + 4]
        if flags & 0x0F != 0x0F:
            raise ParseError(
                "AU cell reserved bits are not 1111",
                offset=offset + pos + 2,
                field="reserved",
                rule="ISO/IEC 13818-1 2.12.4 metadata AU cell",
                expected="1111",
                got=f"{flags & 0x0F:04b}",
            )
        if pos + 5 + ln > n:
            raise ParseError(
                "AU cell longer than its PES",
                offset=offset + pos + 3,
                field="au_cell_data_length",
                rule="ISO/IEC 13818-1 2.12.4 metadata AU cell",
                expected=f"<= {n - pos - 5}",
                got=ln,
            )
        cells.append(
            AuCell(
                payload[pos],
                payload[pos + 1],
                flags >> 6,
                bool(flags & 0x10),
                payload[pos + 5 : pos + 5 + ln],
            )
        )
        pos += 5 + ln
    return cells


# ----------------------------------------------------------------------------- KLV framing


def klv_packet_length(buf: bytes | bytearray, pos: int = 0) -> int | None:
    """Total length of the KLV packet (16-byte key + BER length + value) at ``pos``; None when
    ``buf`` does not hold its whole length field yet. ParseError on a bad BER length."""
    if len(buf) < pos + 17:
        return None
    b = buf[pos + 16]
    if b < 0x80:
        return 17 + b
    nb = b & 0x7F
    if nb == 0 or nb > 8:
        raise ParseError(
            "bad BER length",
            offset=pos + 16,
            field="length",
            rule="SMPTE ST 336 BER length (1 to 8 bytes)",
            expected="0x81-0x88",
            got=f"0x{b:02X}",
        )
    if len(buf) < pos + 17 + nb:
        return None
    return 17 + nb + int.from_bytes(buf[pos + 17 : pos + 17 + nb], "big")


class KlvAssembler:
    """Cuts a byte stream (async PES payloads, or AU-cell data) into whole KLV packets."""

    __slots__ = ("buf", "max_bytes")

    def __init__(self, max_bytes: int = 16 * 1024 * 1024) -> None:
        self.buf = bytearray()
        self.max_bytes = max_bytes

    def push(self, data: bytes, errors: ErrorLog, *, offset: int, pid: int) -> list[bytes]:
        self.buf += data
        out: list[bytes] = []
        buf = self.buf
        while len(buf) >= 16:
            if buf[:4] != KLV_KEY_PREFIX:
                i = buf.find(KLV_KEY_PREFIX, 1)
                skip = i if i > 0 else max(len(buf) - 3, 1)
                errors.add(
                    "klv",
                    f"{skip} bytes that do not start a KLV packet skipped",
                    offset=offset,
                    pid=pid,
                )
                del buf[:skip]
                continue
            try:
                n = klv_packet_length(buf)
            except ParseError as exc:
                errors.add("klv", exc.message, offset=offset, pid=pid)
                del buf[:4]
                continue
            if n is None or n > len(buf):
                if n is not None and n > self.max_bytes:
                    errors.add(
                        "klv", f"KLV packet of {n} bytes over the limit", offset=offset, pid=pid
                    )
                    del buf[:4]
                    continue
                break
            out.append(bytes(buf[:n]))
            del buf[:n]
        return out

    def discard(self, errors: ErrorLog, *, offset: int, pid: int) -> None:
        if self.buf:
            errors.add(
                "klv", f"{len(self.buf)} bytes of an unfinished KLV packet", offset=offset, pid=pid
            )
        self.buf.clear()


# ----------------------------------------------------------------------------- reading


@dataclass(slots=True)
class KlvUnit:
    """One KLV packet read from a stream."""

    pid: int
    carriage: str  #: 'sync' or 'async' (from the PMT)
    stream_id: int
    pts: int | None  #: its own PTS (sync; FFmpeg-style async)
    offset: int  #: byte offset of the PES that started it
    data: bytes  #: the whole KLV packet (key, length, value)
    frame_index: int | None  #: the video frame it belongs to (sync: same PTS; async: current)
    video_pts: int | None  #: that frame's PTS
    service_id: int | None = None
    sequence_number: int | None = None

    @property
    def key(self) -> bytes:
        return self.data[:16]


@dataclass(slots=True)
class KlvReading:
    """What :func:`read_klv` found: programs, video frames, KLV units, faults."""

    source: str | None
    programs: list[Program]
    frames: list[VideoFrame]
    units: list[KlvUnit]
    errors: ErrorLog
    demuxer: TsDemuxer

    def by_pid(self) -> dict[int, list[KlvUnit]]:
        out: dict[int, list[KlvUnit]] = {}
        for u in self.units:
            out.setdefault(u.pid, []).append(u)
        return out


def _looks_like_cells(payload: bytes) -> bool:
    if len(payload) < 5 or payload[:4] == KLV_KEY_PREFIX:
        return False
    return payload[2] & 0x0F == 0x0F and 5 + ((payload[3] << 8) | payload[4]) <= len(payload)


def read_klv(source: str | os.PathLike[str] | bytes, *, name: str | None = None) -> KlvReading:
    """Demux ``source`` (a TS file path or its bytes) and extract every KLV packet."""
    dem = TsDemuxer(source=name or (None if isinstance(source, bytes) else str(source)))
    if isinstance(source, bytes):
        dem.feed_bytes(source)
    else:
        dem.feed_file(os.fspath(source))
    errors = dem.errors
    # video frames in stream order per PID, for pairing
    video_pids = dem.video_pids
    frames = [f for f in dem.frames if f.pid in video_pids] if video_pids else list(dem.frames)
    frame_offsets = np.array([f.offset for f in frames], dtype=np.int64)
    by_pts: dict[int, VideoFrame] = {}
    for f in frames:
        if f.pts is not None:
            by_pts.setdefault(f.pts, f)
    asm: dict[int, KlvAssembler] = {}
    units: list[KlvUnit] = []
    klv: dict[int, ElementaryStream] = {}
    for prog in dem.programs.values():
        for es in prog.klv_streams:
            klv[es.pid] = es
    for pes in dem.pes_units:
        s = klv.get(pes.pid)
        if s is None:
            continue
        carriage = s.carriage or "async"
        if pes.stream_id not in (STREAM_ID_PRIVATE_1, STREAM_ID_METADATA):
            errors.add(
                "klv",
                f"KLV PES with stream_id 0x{pes.stream_id:02X}",
                offset=pes.offset,
                pid=pes.pid,
            )
        pieces: list[tuple[bytes, int | None, int | None]] = []
        if s.stream_type == STREAM_TYPE_METADATA_PES and _looks_like_cells(pes.data):
            try:
                cells = parse_au_cells(pes.data, pes.offset)
            except ParseError as exc:
                errors.add("klv", exc.message, offset=exc.offset, pid=pes.pid)
                continue
            pieces = [(c.data, c.service_id, c.sequence_number) for c in cells]
        else:
            pieces = [(pes.data, None, None)]
        a = asm.setdefault(pes.pid, KlvAssembler())
        if not pes.complete:
            a.discard(errors, offset=pes.offset, pid=pes.pid)
        # pair with a frame: the one of the same PTS (sync), the nearest in time (a PTS that
        # matches no frame), else the next frame to start (writers put metadata ahead of its
        # frame), or the last one at the end
        fr: VideoFrame | None = None
        if pes.pts is not None:
            fr = by_pts.get(pes.pts)
            if fr is None and by_pts:
                fr = min(by_pts.values(), key=lambda f: abs(pts_diff(f.pts or 0, pes.pts or 0)))
        elif frames:
            i = int(np.searchsorted(frame_offsets, pes.offset, side="right"))
            fr = frames[min(i, len(frames) - 1)]
        for data, sid, seq in pieces:
            for pkt in a.push(data, errors, offset=pes.offset, pid=pes.pid):
                units.append(
                    KlvUnit(
                        pes.pid,
                        carriage,
                        pes.stream_id,
                        pes.pts,
                        pes.offset,
                        pkt,
                        fr.index if fr is not None else None,
                        fr.pts if fr is not None else None,
                        sid,
                        seq,
                    )
                )
    for pid, a in asm.items():
        a.discard(errors, offset=-1, pid=pid)
    return KlvReading(dem.errors.source, list(dem.programs.values()), frames, units, errors, dem)


# ----------------------------------------------------------------------------- insertion


@dataclass(slots=True)
class InsertReport:
    """What :func:`insert_klv` did, and what it found wrong in its input."""

    source: str | None = None
    output: str | None = None
    mode: str = "sync"
    rate: float | None = None
    program_number: int | None = None
    pmt_pid: int | None = None
    video_pid: int | None = None
    video_codec: str | None = None
    klv_pid: int | None = None
    replaced_pids: list[int] = field(default_factory=list)
    synthesized_psi: bool = False
    input_bytes: int = 0
    output_bytes: int = 0
    input_packets: int = 0
    output_packets: int = 0
    video_packets: int = 0
    frames: int = 0
    frames_without_pts: int = 0
    klv_packets: int = 0
    klv_bytes: int = 0
    klv_ts_packets: int = 0
    psi_sections: int = 0
    psi_ts_packets: int = 0
    dropped_packets: int = 0
    discontinuities: int = 0  #: video timestamp jumps (back > 0.5 s, forward > 5 s)
    cbr: bool = False
    null_replaced: int = 0  #: CBR mode: null packets that now carry KLV/PSI
    cbr_overflow_packets: int = 0  #: CBR mode: packets added because no null slot came in time
    first_pts: int | None = None
    last_pts: int | None = None
    #: sync: decoder delay of the metadata AUs (PTS minus arrival by the PCR), seconds
    klv_delay_min_s: float | None = None
    klv_delay_max_s: float | None = None
    video_delay_max_s: float | None = None  #: sync: the same for the video frames
    tstd: dict[str, Any] | None = None  #: sync: the metadata T-STD model over the output
    elapsed_s: float = 0.0
    warnings: list[str] = field(default_factory=list)
    errors: dict[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        if self.first_pts is None or self.last_pts is None:
            return 0.0
        return max(pts_diff(self.last_pts, self.first_pts), 0) / PTS_CLOCK

    @property
    def mb_per_s(self) -> float:
        return self.input_bytes / 1e6 / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def error_count(self) -> int:
        return int(self.errors.get("total", 0))

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        d = asdict(self)
        d["duration_s"] = round(self.duration_s, 3)
        d["mb_per_s"] = round(self.mb_per_s, 1)
        return d


class CbrSlots:
    """CBR mode: the packets the inserter adds wait for a place of the input -- a null packet, or
    a dropped input packet's -- so that the output keeps the input's packet rate; packets that
    waited more than :data:`CBR_MAX_WAIT_FRAMES` frames go out as added packets (counted in
    ``report.cbr_overflow_packets``)."""

    def __init__(self, report: InsertReport) -> None:
        self.report = report
        self.queue: deque[tuple[int, bytes]] = deque()  # (frame queued at, packet)
        self.nulls_seen = 0
        self.first_psi_len = 0  # the first PSI goes out at once, ahead of any video

    def enqueue(self, frame: int, packets: bytes) -> None:
        self.queue.extend(
            (frame, packets[i : i + TS_PACKET_SIZE]) for i in range(0, len(packets), TS_PACKET_SIZE)
        )

    def null(self, pkt: bytes) -> bytes:
        """What goes out in place of the input's null packet ``pkt``."""
        self.nulls_seen += 1
        if self.queue:
            self.report.null_replaced += 1
            return self.queue.popleft()[1]
        return pkt

    def slot(self) -> bytes:
        """What fills the place of a dropped input packet (queued, else a null)."""
        if self.queue:
            return self.queue.popleft()[1]
        return NULL_PACKET

    def overflow(self, upto_frame: int) -> bytes:
        """The queued packets of frames up to ``upto_frame``, out now (added)."""
        out = []
        q = self.queue
        while q and q[0][0] <= upto_frame:
            out.append(q.popleft()[1])
        self.report.cbr_overflow_packets += len(out)
        return b"".join(out)

    def frame_start(self, frame: int, ins: bytes, pieces: list[Any]) -> None:
        """A video frame starts with ``ins`` to add: late packets go out now, the first PSI at
        once, the rest waits for slots."""
        late = frame - CBR_MAX_WAIT_FRAMES
        if self.queue and self.queue[0][0] <= late:
            pieces.append(self.overflow(late))
        if self.first_psi_len:
            k = self.first_psi_len
            pieces.append(ins[:k])
            self.report.cbr_overflow_packets += k // TS_PACKET_SIZE
            ins, self.first_psi_len = ins[k:], 0
        self.enqueue(frame, ins)

    def psi_in_slot(self, ins: bytes, pieces: list[Any]) -> None:
        """Our tables take the input's PSI slot (and the next ones at once)."""
        pieces.append(ins)
        self.report.cbr_overflow_packets += max(len(ins) // TS_PACKET_SIZE - 1, 0)
        self.first_psi_len = 0

    def drain(self) -> bytes:
        """Everything still queued (the end of the stream), as added packets."""
        out = b"".join(p for _f, p in self.queue)
        self.report.cbr_overflow_packets += len(self.queue)
        self.report.output_packets += len(self.queue)
        self.queue.clear()
        return out


class KlvInserter:
    """Streaming KLV insertion: feed :class:`PacketBlock` s, get output byte pieces back.

    * The input PAT is re-emitted as is (regenerated, so that it can be repeated); the PMT of
      the video program is re-emitted with the KLV stream added (or replacing the program's
      KLV streams when ``replace_existing``); both at least every ``psi_interval`` seconds of
      video time (ST 1402 asks for more than 4 per second) and whenever they change.
    * Every other packet, the video PID's above all, is copied through untouched: the hot path
      moves runs of 188-byte packets as slices and only looks at PAT/PMT packets and the
      video packets that start a PES (for the PTS).
    * Before each video PES start (= one frame), ``packet_for_frame(index, pts)`` is asked
      for KLV bytes (every frame, or at ``rate`` Hz) and they go out on the KLV PID just
      ahead of the frame: sync = PES 0xFC with the frame's PTS and one AU cell, async = PES
      0xBD without PTS.
    * Faults of the input are counted in ``errors`` and never stop the work.
    * ``psi_lookahead`` (default): the PAT/PMT pacing of each PCR interval uses that
      interval's own packet rate, so the input from the last PCR packet on is held until the
      next PCR arrives (one PCR interval of latency, <= 100 ms on a conforming input). Off
      (live mode), the pacing uses the slowest of the last intervals: no latency, but an
      interval slower than those stretches one repetition by the rate ratio (docs/ts.md).
    """

    def __init__(
        self,
        packet_for_frame: PacketForFrame,
        *,
        mode: Mode = "sync",
        rate: float | None = None,
        klv_pid: int | None = None,
        replace_existing: bool = True,
        psi_interval: float = 0.1,
        service_id: int = 0,
        program_number: int | None = None,
        source: str | None = None,
        layout: Program | None = None,
        used_pids: set[int] | None = None,
        cbr: bool = False,
        rate_hint: float | None = None,
        metadata_std: MetadataStd | None = None,
        psi_lookahead: bool = True,
    ) -> None:
        if mode not in ("sync", "async"):
            raise ValidationError(
                "mode must be 'sync' or 'async'", field="mode", expected="sync|async", got=mode
            )
        if rate is not None and rate <= 0:
            raise ValidationError("rate must be positive", field="rate", expected="> 0", got=rate)
        if klv_pid is not None and not 0x0010 <= klv_pid <= 0x1FFE:
            raise ValidationError(
                "KLV PID out of range",
                field="klv_pid",
                rule="ISO/IEC 13818-1 Table 2-3: 0x0010-0x1FFE",
                expected="0x0010-0x1FFE",
                got=klv_pid,
            )
        self.packet_for_frame = packet_for_frame
        self.cbr = cbr
        self.metadata_std = metadata_std or descriptor_for(None)
        self._psi_ever = False
        self._pat_passed = False
        self._psi_at_slot = False
        self.mode: Mode = mode
        self._sync = mode == "sync"
        self.rate = rate
        self.requested_klv_pid = klv_pid
        self.replace_existing = replace_existing
        self.psi_ticks = max(int(psi_interval * PTS_CLOCK), 1)
        self.service_id = service_id
        self.program_number = program_number
        self.errors = ErrorLog(source)
        self.report = InsertReport(source=source, mode=mode, rate=rate, cbr=cbr)
        self._cbr = CbrSlots(self.report)
        self.used_pids: set[int] = set(used_pids or ())
        # input tables
        self.tsid = 1
        self.pat_version = 0
        self.pat: dict[int, int] | None = None
        self.programs: dict[int, Program] = {}  # by PMT PID, as parsed from the input
        self._sections: dict[int, Any] = {}
        self._last_section: dict[int, bytes] = {}
        self._psi_repeat: dict[int, bytes | None] = {}  # see _input_psi
        # target state
        self.target: Program | None = None
        self.video_pid: int | None = None
        self.klv_pid: int | None = None
        self.drop: set[int] = set()
        self._pat_out: bytes | None = None
        self._pmt_out: bytes | None = None
        self._pmt_body: bytes | None = None
        self._pmt_version: int | None = None
        self._input_pmt_version: int | None = None
        self._psi_due = True
        self._last_psi_t: int | None = None
        # PSI pacing between frames (by packet count at the rate measured from the PCRs):
        self.psi_interval = psi_interval
        # positions count output places: the input packets that are kept (copied through; the
        # dropped ones, old KLV and input PSI, leave none) plus the packets added
        self._pos = 0  # kept-packet position of the packet being handled
        self._kbase = 0  # kept packets before the current block
        self._added = 0  # packets added so far (KLV, PSI): they take output places too
        self._kidx: np.ndarray | None = None  # kept packets before each packet of the block
        self._last_psi_pkt: int | None = None  # position where our PSI last went out
        self._psi_gap: int | None = None  # kept packets per psi_interval (slowest rate seen)
        self._pcr_last: tuple[int, int] | None = None  # (position, PCR 27 MHz)
        self._pcr_rates: deque[float] = deque(maxlen=PSI_RATE_WINDOW)  # packets per second
        # packets of one PAT+PMT repetition: the gap is never shorter (a very low rate stream
        # would otherwise be nothing but tables)
        self._psi_len = 2
        self._gap_changes: deque[tuple[int, int, int]] = deque()  # (index, kept pos, PCR)
        # PSI pacing looks one PCR interval ahead: a block is processed up to (not including)
        # its last PCR packet of the PCR PID, the rest is held for the next call; so every PCR
        # the loop passes knows the next one, and the rate of the interval it opens
        self.psi_lookahead = psi_lookahead
        self._held: PacketBlock | None = None
        self._held_fields: PacketFields | None = None
        self._next_pcr: int | None = None  # the next PCR past the block being processed
        self._next_pcr_kept = 0  # input packets kept between the block's end and that PCR
        self._look: tuple[int, int] | None = None  # (kept pos, PCR) of the next PCR, past the block
        if rate_hint is not None and rate_hint > 0:
            self._psi_gap = max(int(rate_hint * psi_interval * PSI_GAP_MARGIN), 3)
            self._pcr_rates.append(rate_hint)  # one of the recent rates until measured out
        self._cc: dict[int, int] = {}
        self._psi_cache: dict[tuple[int, int, bytes], tuple[bytes, int]] = {}
        self._seq = 0
        # the last KLV packet sent in one PES (see _klv_packets): (klv, PID, its TS packets as
        # built, and by first continuity counter (sync: cut around the PTS and the AU cell's
        # first two bytes), their header sizes, the offset of the PTS)
        self._klv_last: tuple[bytes, int, bytes, list[Any], list[int], int] | None = None
        self._klv_last_heads: list[int] = []  # header sizes of the packets just built
        self._frame = 0
        self._last_t: int | None = None  # unwrapped 90 kHz time of the last frame
        self._last_raw: int | None = None  # its raw 33-bit DTS/PTS
        self._t_wrap = 0
        self._frame_ticks: int | None = None
        self._next_klv_t: float | None = None
        self._pts_delay: int | None = None
        #: sync: (unwrapped PTS, frame index, PTS) of frames whose metadata waits for its turn
        self._sync_pending: list[tuple[int, int, int]] = []
        # sync: output place and PTS of each metadata AU and video frame (two lists each),
        # (output place, PCR) of each PCR: the decoder delays of the report
        self._klv_at: list[int] = []
        self._klv_pts: list[int] = []
        #: the header size of each packet of those AUs, a list per AU (the same list for
        #: repeated packets)
        self._klv_heads: list[list[int]] = []
        self._frame_at: list[int] = []
        self._frame_pts: list[int] = []
        self._frame_place_pts: int | None = None  # the PTS of the frame starting, when placed
        self._now90: int | None = None  # sync: the program clock (90 kHz) at a frame start
        self._pcr_track: list[tuple[int, int]] = []
        self._split: Any = None
        self._pending = b""
        self._fed = 0
        self._checker = ContinuityChecker()
        if layout is not None:
            self.report.synthesized_psi = True
            self.pat = {layout.program_number: layout.pmt_pid}
            self.programs[layout.pmt_pid] = layout
            self._select()

    # ---------------------------------------------------------------- tables
    def _select(self) -> None:
        """Choose the program with video, the KLV PID, the PIDs to drop; rebuild the PMT."""
        if self.pat is None:
            return
        cands = [self.programs[pid] for n, pid in sorted(self.pat.items()) if pid in self.programs]
        if self.program_number is not None:
            cands = [p for p in cands if p.program_number == self.program_number]
        prog = next((p for p in cands if p.video is not None), None)
        if prog is None:
            return
        video = prog.video
        assert video is not None
        old_klv = prog.klv_streams if self.replace_existing else []
        drop = {s.pid for s in old_klv}
        if prog.pcr_pid in drop:
            drop.discard(prog.pcr_pid)
            self.report.warnings.append(
                f"KLV PID 0x{prog.pcr_pid:04X} carries the PCR: kept, not replaced"
            )
        in_use = (
            {s.pid for p in self.programs.values() for s in p.streams}
            | set(self.programs)
            | self.used_pids
        )
        in_use |= {PAT_PID, NULL_PID}
        if self.requested_klv_pid is not None:
            klv_pid = self.requested_klv_pid
            if klv_pid in in_use - drop:
                raise ValidationError(
                    f"KLV PID 0x{klv_pid:04X} is already used by the stream",
                    field="klv_pid",
                    rule="a PID carries one elementary stream",
                    expected="an unused PID",
                    got=f"0x{klv_pid:04X}",
                )
        elif self.klv_pid is not None and self.klv_pid not in in_use - drop:
            klv_pid = self.klv_pid
        elif drop:
            klv_pid = min(s.pid for s in old_klv if s.pid in drop)
        else:
            klv_pid = (
                next(p for p in range(video.pid + 1, 0x1FFF) if p not in in_use)
                if video.pid < 0x1FFE
                else 0x1FFE
            )
            if klv_pid in in_use:
                klv_pid = next(p for p in range(0x20, 0x1FFF) if p not in in_use)
        streams: list[ElementaryStream] = []
        placed = False
        for s in prog.streams:
            if s.pid in drop:
                if not placed:
                    streams.append(
                        klv_stream(klv_pid, self.mode, self.service_id, self.metadata_std)
                    )
                    placed = True
                continue
            streams.append(s)
        if not placed:
            streams.append(klv_stream(klv_pid, self.mode, self.service_id, self.metadata_std))
        out = Program(
            prog.program_number,
            prog.pmt_pid,
            prog.pcr_pid,
            prog.version,
            list(prog.descriptors),
            streams,
        )
        body = out.section()[8:-4]
        if body != self._pmt_body or self._input_pmt_version != prog.version:
            if self._pmt_version is None or self._input_pmt_version != prog.version:
                version = prog.version
            else:
                version = (self._pmt_version + 1) & 31
            out.version = version
            self._pmt_version = version
            self._input_pmt_version = prog.version
            self._pmt_body = body
            self._pmt_out = out.section()
            self._psi_due = True
        self.target = prog
        self.video_pid = video.pid
        self.klv_pid = klv_pid
        self.drop = drop  # input packets of replaced KLV PIDs (ours included) are dropped
        r = self.report
        r.program_number = prog.program_number
        r.pmt_pid = prog.pmt_pid
        r.video_pid = video.pid
        r.video_codec = video.codec
        r.klv_pid = klv_pid
        r.replaced_pids = sorted(drop)
        pat = pat_section(self.tsid, self.pat_version, self.pat)
        if pat != self._pat_out:
            self._pat_out = pat
            self._psi_due = True

    def _input_psi(self, pid: int, pkt: bytes, pusi: bool, off: int) -> bool:
        asm = self._sections.get(pid)
        if asm is None:
            asm = self._sections[pid] = SectionAssembler()
        payload = pkt[payload_offset(pkt) :]
        # a packet that starts from an idle assembler (no section open) and is the same as the
        # last one of its PID that did nothing there (only repeated sections, ended by
        # stuffing, no fault) does nothing again: the tables repeat every 0.1 s
        idle = pusi and asm.buf is None
        if idle and self._psi_repeat.get(pid) == payload:
            return False
        faults = self.errors.total
        fresh = False
        changed = False
        for sec, soff in asm.push(payload, pusi, off, self.errors, pid):
            if self._last_section.get(pid) == sec:
                continue  # a repetition: already checked and applied
            fresh = True
            try:
                check_section(sec, soff)
                self._last_section[pid] = sec
                if pid == PAT_PID and sec[0] == 0x00:
                    tsid, ver, progs = parse_pat(sec, soff)
                    if progs != self.pat or ver != self.pat_version or tsid != self.tsid:
                        self.tsid, self.pat_version, self.pat = tsid, ver, progs
                        if self.report.synthesized_psi:
                            self.report.warnings.append(
                                "a PAT appeared after the PSI was synthesized"
                            )
                        changed = True
                elif sec[0] == 0x02:
                    prog = parse_pmt(sec, pid, soff)
                    if self.programs.get(pid) != prog:
                        self.programs[pid] = prog
                        changed = True
            except ParseError as exc:
                self.errors.add(
                    "crc" if exc.field == "CRC_32" else "psi",
                    exc.message,
                    offset=exc.offset,
                    pid=pid,
                )
        quiet = idle and not fresh and asm.buf is None and self.errors.total == faults
        self._psi_repeat[pid] = payload if quiet else None
        if changed:
            self._select()
        return changed

    def _emit(self, pid: int, payload: bytes, *, psi: bool = False) -> bytes:
        cc = self._cc.get(pid, 0)
        pkts, cc = packetize(pid, payload, cc, stuff_psi=psi)
        self._cc[pid] = cc
        return pkts

    def _emit_psi(self, pid: int, section: bytes) -> bytes:
        """A PSI section's packets at the PID's current continuity counter, cached: the same
        tables repeat every 0.1 s with one of 16 counters."""
        cc = self._cc.get(pid, 0)
        key = (pid, cc, section)
        hit = self._psi_cache.get(key)
        if hit is None:
            if len(self._psi_cache) > 256:
                self._psi_cache.clear()
            hit = self._psi_cache[key] = packetize(pid, b"\x00" + section, cc, stuff_psi=True)
        pkts, self._cc[pid] = hit
        return pkts

    def _psi_packets(self, *, skip_pat: bool = False) -> bytes:
        out = b""
        if self._pat_out is not None and not skip_pat:
            out += self._emit_psi(PAT_PID, self._pat_out)
            self.report.psi_sections += 1
        if self._pmt_out is not None and self.target is not None:
            out += self._emit_psi(self.target.pmt_pid, self._pmt_out)
            self.report.psi_sections += 1
        self.report.psi_ts_packets += len(out) // TS_PACKET_SIZE
        self._psi_due = False
        self._psi_at_slot = False
        if out:
            self._psi_len = len(out) // TS_PACKET_SIZE
        self._last_psi_pkt = self._pos
        if not self._psi_ever:
            self._psi_ever = True
            self._cbr.first_psi_len = len(out)
        return out

    def _klv_packets(self, klv: bytes, pts: int | None) -> bytes:
        """The TS packets of one KLV packet: sync, one PES (PTS, one AU cell) per cell of at
        most MAX_CELL_DATA bytes (fragmented when longer); async, PES of at most
        MAX_ASYNC_PES_DATA bytes. Their header sizes go to ``_klv_last_heads``.

        A KLV packet that goes out in one PES, the same as the last one (a prepared packet
        sent every frame), takes the last one's TS packets with its continuity counters (kept
        per first counter, 16 at most), PTS and AU sequence number written in: everything else
        in them depends only on the KLV bytes and the PID."""
        pid = self.klv_pid
        assert pid is not None
        n = len(klv)
        sync = self._sync
        prev = self._klv_last
        if prev is not None and prev[1] == pid and (prev[0] is klv or prev[0] == klv):
            _k, _p, built, by_cc, heads, at_pts = prev
            cc = self._cc.get(pid, 0)
            tpl = by_cc[cc]
            if tpl is None:  # the packets with their counters from cc on
                b = bytearray(built)
                for i, k in enumerate(range(3, len(b), TS_PACKET_SIZE)):
                    b[k] = (b[k] & 0xF0) | ((cc + i) & 15)
                tpl = bytes(b)
                if sync:  # the bytes before the PTS, the cell's byte after it, the rest
                    tpl = (tpl[:at_pts], tpl[at_pts + 5], tpl[at_pts + 7 :])
                by_cc[cc] = tpl
            self._cc[pid] = (cc + len(heads)) & 15
            if not sync:
                out = tpl
            else:
                # the PTS, the cell's first byte and its sequence number: 7 bytes in a row
                assert pts is not None
                pre, cell0, rest = tpl
                seq = self._seq
                out = (
                    pre
                    + ((timestamp_bits(pts) << 16) | (cell0 << 8) | seq).to_bytes(7, "big")
                    + rest
                )
                self._seq = (seq + 1) & 0xFF
        else:
            if sync:
                assert pts is not None
                last = max(n - 1, 0) // MAX_CELL_DATA  # index of the last cell
                parts = []
                for k in range(last + 1):
                    if not last:
                        frag = FRAG_COMPLETE
                    elif k == 0:
                        frag = FRAG_FIRST
                    else:
                        frag = FRAG_LAST if k == last else FRAG_MIDDLE
                    chunk = klv[k * MAX_CELL_DATA : (k + 1) * MAX_CELL_DATA] if last else klv
                    cell = au_cell(chunk, self._seq, service_id=self.service_id, fragment=frag)
                    self._seq = (self._seq + 1) & 0xFF
                    parts.append(self._emit(pid, pes_packet(STREAM_ID_METADATA, cell, pts=pts)))
            else:
                parts = [
                    self._emit(
                        pid, pes_packet(STREAM_ID_PRIVATE_1, klv[i : i + MAX_ASYNC_PES_DATA])
                    )
                    for i in range(0, max(n, 1), MAX_ASYNC_PES_DATA)
                ]
            out = parts[0] if len(parts) == 1 else b"".join(parts)
            # each packet's header size (4, + its adaptation field): from its bytes 3 and 4,
            # taken a packet apart by slicing
            heads = [
                5 + a if b & 0x20 else 4
                for b, a in zip(out[3::TS_PACKET_SIZE], out[4::TS_PACKET_SIZE], strict=True)
            ]
            if len(parts) == 1:
                # the PES starts the first packet: the PTS at its byte 9, the AU cell at
                # byte 14 (its header: 9 + 5 bytes of PTS), its sequence number at byte 15
                po = heads[0]
                fresh: list[Any] = [None] * 16  # (filled in when needed)
                self._klv_last = (klv, pid, out, fresh, heads, po + 9)
            else:
                self._klv_last = None
        self._klv_last_heads = heads
        r = self.report
        r.klv_packets += 1
        r.klv_bytes += n
        r.klv_ts_packets += len(heads)
        return out

    # ---------------------------------------------------------------- frames
    def _frame_start(self, pkt: bytes, off: int) -> bytes:
        """Packets to put before the video packet ``pkt`` that starts a PES."""
        r = self.report
        po = payload_offset(pkt)
        pts = dts = None
        try:
            h = parse_pes_header(pkt[po:], off + po)
            pts, dts = h.pts, h.dts
        except ParseError as exc:
            self.errors.add("pes", exc.message, offset=exc.offset, pid=self.video_pid)
        index = self._frame
        self._frame += 1
        r.frames += 1
        jumped = False
        if self._sync:
            # the program clock at this packet: its own PCR, else the last one extrapolated
            pcr = (
                read_pcr(pkt)
                if self.target is not None and self.target.pcr_pid == self.video_pid
                else None
            )
            last = self._pcr_last
            if pcr is not None:
                self._now90 = pcr // 300
            elif last is not None and self._pcr_rates:
                self._now90 = last[1] // 300 + int(
                    (self._pos - last[0]) / self._pcr_rates[-1] * PTS_CLOCK
                )
            else:
                self._now90 = None
        # unwrapped decode-order time of this frame
        raw = dts if dts is not None else pts
        t: int | None = None
        if raw is not None:
            if self._last_t is not None and self._last_raw is not None:
                step = pts_diff(raw, self._last_raw)
                if step < -PTS_CLOCK // 2 or step > 5 * PTS_CLOCK:
                    # a timestamp discontinuity (splice, concatenated files, encoder restart):
                    # continue the time line one frame on, so PSI and rate timers keep going
                    r.discontinuities += 1
                    jumped = True
                    if r.discontinuities <= 3:
                        r.warnings.append(
                            f"video timestamp discontinuity at byte {off} ({step / PTS_CLOCK:+.3f} s)"
                        )
                    step = self._frame_ticks or PTS_CLOCK // 30
                elif 0 < step < PTS_CLOCK and (
                    self._frame_ticks is None or step < self._frame_ticks
                ):
                    self._frame_ticks = step
                t = self._last_t + step
            else:
                t = raw
            self._last_t = t
            self._last_raw = raw
        if pts is None:
            r.frames_without_pts += 1
        else:
            if r.first_pts is None:
                r.first_pts = pts
            r.last_pts = pts
        out = b""
        if self._psi_at_slot and not self._psi_due:
            # the tables just went out in the input's PAT/PMT slot: this frame counts as their time
            self._psi_at_slot = False
            self._last_psi_t = t
        elif (
            self._psi_due
            or (
                # paced by packets (between frames too) once the rate is known, else by frames
                self._psi_gap is not None
                and self._last_psi_pkt is not None
                and not self.cbr
                and self._pos - self._last_psi_pkt >= self._psi_gap * PSI_FRAME_SHARE
            )
            or (
                (self._psi_gap is None or self.cbr)
                and t is not None
                and (self._last_psi_t is None or t - self._last_psi_t >= self.psi_ticks)
            )
        ):
            out += self._psi_packets()
            self._last_psi_t = t
        if self.rate is not None:
            if t is None:
                return out
            period = PTS_CLOCK / self.rate
            tol = (self._frame_ticks or 1) / 2
            if self._next_klv_t is not None and t < self._next_klv_t - tol:
                return out
            self._next_klv_t = (self._next_klv_t if self._next_klv_t is not None else t) + period
            while self._next_klv_t <= t - tol:
                self._next_klv_t += period
        if self._sync:
            if pts is None:
                self.errors.add(
                    "timestamp",
                    "video frame without PTS: no synchronous KLV for it",
                    offset=off,
                    pid=self.video_pid,
                )
                return out
            # metadata access units go out in presentation order (a demuxer wants the PTS of
            # a PTS-only stream to increase): this frame's waits until no later frame in
            # decode order can present before it, i.e. until a frame whose decode time is at
            # or past its PTS; every later frame has PTS >= its DTS >= that decode time
            assert t is not None and raw is not None
            self._frame_place_pts = pts  # (its place: see _video_start)
            if jumped:
                out += self._release_sync(None)  # the old time line ends here
            # (unwrapped PTS: the decode time when the frame has no DTS, raw is its PTS)
            heapq.heappush(
                self._sync_pending, (t if raw is pts else t + pts_diff(pts, raw), index, pts)
            )
            return out + self._release_sync(t, lead=len(out) // TS_PACKET_SIZE)
        # asynchronous metadata goes out in decode order and is "current" on arrival: hand the
        # source a monotonic time, the decode time shifted by the stream's initial PTS-DTS
        # delay (= the PTS itself when there are no B-frames). A PES with a PTS only has
        # DTS = PTS (ISO/IEC 13818-1 2.4.3.7): a B-frame's decode time is its PTS.
        if dts is None:
            dts = pts
        if dts is not None and pts is not None and self._pts_delay is None:
            self._pts_delay = pts_diff(pts, dts)
        if dts is not None:
            when = (dts + (self._pts_delay or 0)) % PTS_MODULO
        else:
            when = t % PTS_MODULO if t is not None else 0
        klv = self.packet_for_frame(index, when)
        if klv:
            out += self._klv_packets(klv if type(klv) is bytes else bytes(klv), None)
        return out

    def _release_sync(self, upto: int | None, *, lead: int = 0) -> bytes:
        """Synchronous metadata AUs waiting in ``_sync_pending`` whose (unwrapped) PTS is at
        or before the decode time ``upto`` (all of them when None), in PTS order. ``lead``:
        packets that go out ahead of them at the current place (the PSI)."""
        q = self._sync_pending
        if not q or (upto is not None and q[0][0] > upto):
            return b""
        out = b""
        held = upto is not None and self._now90 is not None  # (the clock is known here)
        # where the AUs go (output place, PTS, their packets' header sizes): the T-STD model
        # of the report (decoder delay, buffers) is run at the end
        record = not self.cbr
        place = self._pos + lead
        while q and (upto is None or q[0][0] <= upto):
            if held and not self._due(q[0][2]):
                break  # the input's video is far ahead of its PTS: keep it nearer (<= 1 s)
            _pts_u, index, pts = heapq.heappop(q)
            klv = self.packet_for_frame(index, pts)
            if klv:
                pk = self._klv_packets(klv if type(klv) is bytes else bytes(klv), pts)
                if record:
                    self._klv_at.append(place)
                    self._klv_pts.append(pts)
                    self._klv_heads.append(self._klv_last_heads)
                    place += len(pk) // TS_PACKET_SIZE
                out = out + pk if out else pk
        return out

    def _due(self, pts: int) -> bool:
        """Whether a synchronous AU of PTS ``pts``, released by the order (a frame decodes at
        or after its PTS), goes out at the current frame start (the program clock there is
        known: ``_now90``).

        Yes unless, by the program clock here (the PCR of this video packet when it has one,
        else the last PCR extrapolated at the measured rate), it would wait in the decoder
        over ``SYNC_TARGET_DELAY_S`` and holding it to the next frame start (about 1.5 frames
        on) still leaves it ``SYNC_GUARD_S`` ahead of its PTS. Inputs whose video arrives
        over a second ahead of its PTS thus get their metadata within ST 1402's 1 s. (The
        clock, not the decode time, bounds the hold.)"""
        step = self._frame_ticks or PTS_CLOCK // 30
        now = self._now90
        assert now is not None
        wait = pts_diff(pts, now % PTS_MODULO)
        return wait <= SYNC_TARGET_DELAY_S * PTS_CLOCK or wait - 1.5 * step < (
            SYNC_GUARD_S * PTS_CLOCK
        )

    def _delays(self) -> None:
        """Decoder delays of the synchronous metadata and of the video frames (PTS minus the
        arrival of the first byte, PCR-interpolated by output place), into the report."""
        r = self.report
        track = self._pcr_track
        if len(track) < 2 or not self._klv_at:
            return
        pos_pcr = np.array(track, dtype=np.float64)  # (n, 2): output place, PCR
        pos = pos_pcr[:, 0]
        pcr = pos_pcr[:, 1] / 300.0
        pcr[1:] += np.cumsum(np.where(np.diff(pcr) < -PTS_MODULO / 2, float(PTS_MODULO), 0.0))

        def delays(places: list[int], pts_of: list[int]) -> np.ndarray:
            at = np.array(places, dtype=np.float64)
            arrival = np.interp(at, pos, pcr)
            if pos[-1] > pos[0]:  # extrapolate past the ends at the mean rate
                slope = (pcr[-1] - pcr[0]) / (pos[-1] - pos[0])
                arrival = np.where(at > pos[-1], pcr[-1] + (at - pos[-1]) * slope, arrival)
                arrival = np.where(at < pos[0], pcr[0] - (pos[0] - at) * slope, arrival)
            pts = np.array(pts_of, dtype=np.int64)
            d = (pts - np.round(arrival).astype(np.int64)) % PTS_MODULO
            return np.where(d >= PTS_MODULO // 2, d - PTS_MODULO, d) / PTS_CLOCK

        # the AUs' and the frames' in one pass (elementwise: the same values as apart)
        nk = len(self._klv_at)
        kv = delays(self._klv_at + self._frame_at, self._klv_pts + self._frame_pts)
        k = kv[:nk]
        r.klv_delay_min_s = round(float(k.min()), 4)
        r.klv_delay_max_s = round(float(k.max()), 4)
        if self._frame_at:
            r.video_delay_max_s = round(float(kv[nk:].max()), 4)
        # the metadata T-STD over our own packets (the same model as `klv check`)
        npk = np.fromiter(map(len, self._klv_heads), dtype=np.int64, count=len(self._klv_heads))
        first = np.zeros(npk.size, dtype=np.int64)
        np.cumsum(npk[:-1], out=first[1:])
        au_places = np.array(self._klv_at, dtype=np.int64)
        # each packet's place: its AU's first place + its index in the AU
        offs = (
            np.repeat(au_places - first, npk) + np.arange(int(npk.sum()), dtype=np.int64)
        ) * TS_PACKET_SIZE
        hdr = np.fromiter(
            itertools.chain.from_iterable(self._klv_heads), dtype=np.int64, count=int(npk.sum())
        )
        t0 = pcr[0] / PTS_CLOCK
        slope = (pcr[-1] - pcr[0]) / (pos[-1] - pos[0]) / PTS_CLOCK if pos[-1] > pos[0] else 0.0

        def time_at(b: np.ndarray) -> np.ndarray:
            at = b / TS_PACKET_SIZE
            out = np.interp(at, pos, pcr) / PTS_CLOCK
            out = np.where(at > pos[-1], pcr[-1] / PTS_CLOCK + (at - pos[-1]) * slope, out)
            return np.where(at < pos[0], t0 - (pos[0] - at) * slope, out)

        arrival0 = time_at(offs[first].astype(np.float64))
        pts_s = arrival0 + k  # PTS on the unwrapped PCR time line (delay = PTS - arrival)
        res: TstdResult = simulate(self.metadata_std, offs, hdr, first, pts_s, time_at)
        r.tstd = res.to_dict()
        if res.transport_overflows or res.main_overflows or res.underflows:
            r.warnings.append(
                f"metadata T-STD: {res.transport_overflows} transport-buffer overflows, "
                f"{res.main_overflows} main-buffer overflows, {res.underflows} underflows "
                f"(metadata_STD_descriptor: {self.metadata_std.input_leak_rate} bit/s, "
                f"{self.metadata_std.buffer_size} bytes)"
            )
        if r.klv_delay_max_s > MAX_METADATA_DELAY_S:
            own = r.video_delay_max_s
            if own is not None and own > MAX_METADATA_DELAY_S:
                r.warnings.append(
                    f"synchronous metadata waits up to {r.klv_delay_max_s:.3f} s in the decoder "
                    f"(ST 1402: at most {MAX_METADATA_DELAY_S:g} s): the input's own video "
                    f"frames wait up to {own:.3f} s (PTS minus arrival)"
                )
            else:
                r.warnings.append(
                    f"synchronous metadata waits up to {r.klv_delay_max_s:.3f} s in the decoder "
                    f"(ST 1402: at most {MAX_METADATA_DELAY_S:g} s)"
                )
        if r.klv_delay_min_s < 0:
            r.warnings.append(
                f"synchronous metadata arrives up to {-r.klv_delay_min_s:.3f} s after its PTS"
            )

    # ---------------------------------------------------------------- blocks
    def process(self, block: PacketBlock) -> list[Any]:
        """Output pieces (bytes / memoryview) for one block of input packets, in order.

        Packets from the last PCR of the program's PCR PID on are held for the next call (or
        :meth:`flush`): the PSI pacing of a PCR interval uses that interval's own rate. Until
        the program is known the block is cut after each PAT/PMT packet, so that where the
        holding starts does not depend on how the input is cut into blocks."""
        out: list[Any] = []
        f: PacketFields | None = None  # the header fields of `block`, once read
        if self._held is not None:
            block, f = self._resume_held(block, out)
        while block.count:
            if f is None:
                f = packet_fields(block.array())
            if self.target is None:
                cut = self._until_psi(block, f, out)
                if cut is None:
                    break
                block, f = _sub_block(block, cut, block.count), _sub_fields(f, cut, block.count)
                continue
            if self.psi_lookahead:
                self._hold_last_interval(block, f, out)
            else:
                out += self._process(block, f)
            break
        return out

    def _resume_held(
        self, block: PacketBlock, out: list[Any]
    ) -> tuple[PacketBlock, PacketFields | None]:
        """The packets held from the last call: when this block has the PCR that ends their
        interval they are processed now, looking ahead to it (no copy of the block); otherwise
        they go in front of the block. Returns the block to go on with and its header fields
        (None when it is a new one)."""
        held, self._held = self._held, None
        held_f, self._held_fields = self._held_fields, None
        assert held is not None
        f = packet_fields(block.array()) if block.count else None
        nxt = self._first_pcr(block, f) if f is not None else None
        if nxt is None:
            data = held.data + bytes(block.data)
            return PacketBlock(data, np.concatenate((held.offsets, block.offsets))), None
        self._next_pcr, self._next_pcr_kept = nxt
        out += self._process(held, held_f)
        self._next_pcr, self._next_pcr_kept = None, 0
        return block, f

    def _until_psi(self, block: PacketBlock, f: PacketFields, out: list[Any]) -> int | None:
        """Program not known yet: process up to and including the next PAT/PMT packet; where
        the rest of the block starts, or None when it had none."""
        psi = [PAT_PID, *(self.pat.values() if self.pat else ())]
        hit = np.flatnonzero(pid_in(f.pid, psi))
        if not hit.size:
            out += self._process(block, f)
            return None
        cut = int(hit[0]) + 1
        out += self._process(_sub_block(block, 0, cut), _sub_fields(f, 0, cut))
        return cut

    def _hold_last_interval(self, block: PacketBlock, f: PacketFields, out: list[Any]) -> None:
        """Process the block up to its last PCR of the program's PCR PID, looking ahead to that
        PCR, and hold the rest for the next call."""
        assert self.target is not None
        pcr_at = _pcr_rows(f, self.target.pcr_pid)
        if not pcr_at.size:
            out += self._process(block, f)
            return
        last = int(pcr_at[-1])
        self._held = _sub_block(block, last, block.count, copy=True)
        self._held_fields = _sub_fields(f, last, block.count)
        self._next_pcr = read_pcr(self._held.data[:TS_PACKET_SIZE])
        if last:
            out += self._process(_sub_block(block, 0, last), _sub_fields(f, 0, last))
        self._next_pcr = None

    def _first_pcr(self, block: PacketBlock, f: PacketFields) -> tuple[int, int] | None:
        """(PCR, input packets kept before it) of the block's first PCR of the program's PCR
        PID, or None (no program yet, no lookahead, no such PCR)."""
        tg = self.target
        if tg is None or not self.psi_lookahead:
            return None
        pid = f.pid
        at = _pcr_rows(f, tg.pcr_pid)
        if not at.size:
            return None
        i = int(at[0])
        pcr = read_pcr(bytes(block.data[i * TS_PACKET_SIZE : i * TS_PACKET_SIZE + 12]))
        if pcr is None:
            return None
        gone = int(pid_in(pid[:i], [PAT_PID, tg.pmt_pid, *self.drop]).sum())
        return pcr, i - gone

    def _process(self, block: PacketBlock, f: PacketFields | None = None) -> list[Any]:
        """Output pieces of a block (``f``: its header fields when they have been read)."""
        n = block.count
        r = self.report
        r.input_packets += n
        if not n:
            return []
        if f is None:
            f = packet_fields(block.array())
        measured = False
        self._kidx = None
        offsets = block.offsets
        count_transport_errors(f, offsets, self.errors)
        self._checker.check(f, offsets, self.errors)
        data = block.data
        mv = memoryview(data)
        pieces: list[Any] = []
        last = 0
        start = 0
        pid = f.pid
        pusi = f.pusi
        while start < n:
            if not measured and self.target is not None:
                # (the whole block's PCRs: the rate of a segment is known before its packets)
                self._measure_rate(block, f)
                measured = True
            psi_pids = self._psi_pids()
            idx = self._packets_that_matter(pid[start:], pusi[start:], psi_pids) + start
            restart = None
            kidx = self._kidx
            kbase = self._kbase
            # the fields of the packets acted on, as Python values (one conversion each, not
            # a numpy scalar per packet and field)
            rows = zip(
                idx.tolist(),
                pid[idx].tolist(),
                f.tei[idx].tolist(),
                pusi[idx].tolist(),
                offsets[idx].tolist(),
                (kidx[idx] if kidx is not None else idx).tolist(),
                strict=True,
            )
            gaps = self._gap_changes
            for j, p, tei, pu, off, kept in rows:
                if kidx is not None:
                    if gaps and gaps[0][0] < j:  # a PCR before this packet: a new rate
                        self._apply_gaps(j)
                    self._pos = kbase + kept + self._added
                    if self._psi_overdue(self._pos):
                        last = self._pace(pieces, mv, last, j)
                pkt = bytes(data[j * TS_PACKET_SIZE : (j + 1) * TS_PACKET_SIZE])
                if j > last:
                    pieces.append(mv[last * TS_PACKET_SIZE : j * TS_PACKET_SIZE])
                last = j + 1
                if p == NULL_PID and self.cbr:
                    pieces.append(self._cbr.null(pkt))
                elif p == self.video_pid and p not in psi_pids:
                    self._video_start(pkt, tei, off, pieces)
                elif p in psi_pids:
                    if self._psi_packet(p, pkt, tei, pu, off, pieces):
                        restart = j + 1  # the program changed: look at the rest again
                        break
                else:  # a PID being replaced
                    self._drop(pieces)
            if restart is None:
                break
            start = restart
        if self._kidx is not None:
            if self._gap_changes:
                self._apply_gaps(n)
            if self._psi_overdue(self._kbase + int(self._kidx[n]) + self._added):
                last = self._pace(pieces, mv, last, n)
            self._kbase += int(self._kidx[n])
        else:
            self._kbase += n
        if last < n:
            pieces.append(mv[last * TS_PACKET_SIZE :])
        if self.video_pid is not None:
            r.video_packets += int((pid == self.video_pid).sum())
        r.output_packets += sum(map(len, pieces)) // TS_PACKET_SIZE
        return pieces

    def _psi_pids(self) -> list[int]:
        """The PSI PIDs to read: the PAT, the video program's PMT (every PMT until it is
        known)."""
        psi_pids = [PAT_PID]
        if self.pat is not None:
            psi_pids += [
                p for p in self.pat.values() if self.target is None or p == self.target.pmt_pid
            ]
        if self.target is None:
            psi_pids += list(self.pat.values()) if self.pat else []
        return psi_pids

    def _packets_that_matter(self, pid: Any, pusi: Any, psi_pids: list[int]) -> Any:
        """Indices of the packets the inserter acts on: PSI, replaced PIDs, video frame starts
        and (CBR) null packets; every other packet is copied through."""
        mask = pid_in(pid, [*psi_pids, *self.drop])
        if self.video_pid is not None:
            mask |= (pid == self.video_pid) & pusi
            if self.cbr:
                mask |= pid == NULL_PID
        return np.flatnonzero(mask)

    def _psi_overdue(self, pos: int) -> bool:
        """True when output packet ``pos`` is past the PSI interval since our last tables."""
        gap = self._psi_gap
        return gap is not None and self._last_psi_pkt is not None and pos - self._last_psi_pkt > gap

    def _drop(self, pieces: list[Any]) -> None:
        """An input packet that does not go out (replaced PID, input PSI): in CBR mode its place
        carries a queued packet or a null."""
        self.report.dropped_packets += 1
        if self.cbr:
            pieces.append(self._cbr.slot())

    def _video_start(self, pkt: bytes, tei: bool, offset: int, pieces: list[Any]) -> None:
        """A video packet that starts a PES: the frame's KLV (and due PSI) go just ahead."""
        if tei:
            pieces.append(pkt)
            return
        place = self._pos
        ins = self._frame_start(pkt, offset)
        if self.cbr:
            self._cbr.frame_start(self._frame, ins, pieces)
        elif ins:
            if self._psi_gap is not None and len(ins) > self._psi_gap * TS_PACKET_SIZE:
                ins = self._interleave(ins)
            pieces.append(ins)
            n = len(ins) // TS_PACKET_SIZE
            self._added += n
            place += n  # the video packet comes after them
        if self._frame_place_pts is not None:
            self._frame_at.append(place)
            self._frame_pts.append(self._frame_place_pts)
            self._frame_place_pts = None
        pieces.append(pkt)

    def _psi_packet(
        self, p: int, pkt: bytes, tei: bool, pusi: bool, offset: int, pieces: list[Any]
    ) -> bool:
        """An input PAT/PMT packet: read, and replaced by our tables when they are due. True
        when the input's tables changed (the program, chosen again, may have too)."""
        if tei:
            self._drop(pieces)
            return False
        changed = self._input_psi(p, pkt, pusi, offset)
        if (
            self.cbr
            and self.target is None
            and p == PAT_PID
            and not self._psi_ever
            and self.pat is not None
            and self._last_section.get(PAT_PID)
            == pat_section(self.tsid, self.pat_version, self.pat)
        ):
            # CBR, the program not known yet: the input PAT is what ours would be; let it
            # through and continue its continuity counter
            pieces.append(pkt)
            self._cc[PAT_PID] = (pkt[3] + 1) & 15
            self._pat_passed = True
        elif self.target is not None and (self._psi_due or (changed and self._pmt_out is not None)):
            self.report.dropped_packets += 1
            ins = self._psi_packets(skip_pat=self._pat_passed and not self._psi_ever)
            self._pat_passed = False
            self._last_psi_t = self._last_t
            self._psi_at_slot = True
            if self.cbr:
                self._cbr.psi_in_slot(ins, pieces)
            else:
                pieces.append(ins)
                self._added += len(ins) // TS_PACKET_SIZE
        else:
            self._drop(pieces)
        return changed  # (the program is chosen again only when the tables changed)

    def _measure_rate(self, block: PacketBlock, f: Any) -> None:
        """Kept-packet positions of the block, and the PCRs of the target's PCR PID in it (the
        rate is measured when the loop reaches them, see :meth:`_apply_gaps`)."""
        assert self.target is not None
        pid = f.pid
        gone = pid == PAT_PID
        for g in (self.target.pmt_pid, *self.drop):
            gone |= pid == g
        kidx = np.empty(block.count + 1, dtype=np.int64)
        kidx[0] = 0
        np.cumsum(~gone, out=kidx[1:])
        self._kidx = kidx
        self._look = (
            (self._kbase + int(kidx[block.count]) + self._next_pcr_kept, self._next_pcr)
            if self._next_pcr is not None
            else None
        )
        sel = np.flatnonzero(
            (pid == self.target.pcr_pid) & f.has_af & (f.af_len > 0) & ((f.af_flags & 0x10) != 0)
        )
        if not sel.size:
            return
        data = block.data
        kbase = self._kbase
        pending = self._gap_changes
        for j in sel.tolist():
            pcr = read_pcr(data[j * TS_PACKET_SIZE : j * TS_PACKET_SIZE + 12])
            if pcr is not None:
                pending.append((j, kbase + int(kidx[j]), pcr))

    def _apply_gaps(self, upto: int) -> None:
        """Measure the rate at the PCR packets before the block's packet ``upto``, in output
        places (kept + added packets: every insertion before a PCR packet has been made when
        the loop gets past it), and set the pacing gap from the slowest recent interval. Causal,
        so that the output does not depend on how the input is cut into blocks."""
        q = self._gap_changes
        prev = self._pcr_last
        while q and q[0][0] < upto:
            _j, k0, pcr = q.popleft()
            k = k0 + self._added
            if self._sync:
                self._pcr_track.append((k, pcr))
            gap = None
            if prev is not None and k > prev[0]:
                dt = ((pcr - prev[1]) % PCR_MODULO) / PCR_CLOCK
                if 0 < dt <= MAX_PCR_GAP_S:  # else a discontinuity: start over
                    self._pcr_rates.append((k - prev[0]) / dt)
                    gap = int(min(self._pcr_rates) * self.psi_interval * PSI_GAP_MARGIN)
            # the interval this PCR opens: its rate in input packets kept, from the next PCR
            # (output places hold those and what is added: the gap in places is then short of
            # psi_interval by the added share, never over it)
            nxt = (q[0][1], q[0][2]) if q else self._look
            if nxt is not None and nxt[0] > k0:
                dtn = ((nxt[1] - pcr) % PCR_MODULO) / PCR_CLOCK
                if 0 < dtn <= MAX_PCR_GAP_S:
                    # (+ the tables' own packets: the gap counts from where they start)
                    kept = int((nxt[0] - k0) / dtn * self.psi_interval * PSI_GAP_MARGIN)
                    gap = kept + self._psi_len
            if gap is not None:
                gap = max(gap, self._psi_len + 1)
                old_gap, last = self._psi_gap, self._last_psi_pkt
                if old_gap and last is not None and last < k and gap != old_gap:
                    # the time since the last tables went out, at the old rate, counts in
                    # places at the new one: the repetition that straddles the PCR keeps to
                    # the interval in time, not in places
                    self._last_psi_pkt = k - int((k - last) * gap / old_gap)
                self._psi_gap = gap
            prev = (k, pcr)
        self._pcr_last = prev

    def _interleave(self, ins: bytes) -> bytes:
        """A frame's added packets (PSI, KLV) longer than the PSI gap: our PAT/PMT go in among
        them every gap, so that a big KLV packet does not stretch the PSI interval."""
        gap = self._psi_gap
        assert gap is not None and self._last_psi_pkt is not None
        out: list[bytes] = []
        pos = self._pos  # output place of the first added packet
        k = 0
        n = len(ins) // TS_PACKET_SIZE
        while True:
            nxt = self._last_psi_pkt + gap - pos  # packets of ins before the next PSI
            if nxt >= n - k:
                break
            nxt = max(nxt, 0)
            out.append(ins[k * TS_PACKET_SIZE : (k + nxt) * TS_PACKET_SIZE])
            k += nxt
            pos += nxt
            self._pos = pos
            psi = self._psi_packets()
            out.append(psi)
            pos += len(psi) // TS_PACKET_SIZE
        out.append(ins[k * TS_PACKET_SIZE :])
        self._pos = pos
        return b"".join(out)

    def _pace(self, pieces: list[Any], mv: memoryview, last: int, upto: int) -> int:
        """PSI between frames: our PAT/PMT every ``_psi_gap`` kept packets before the block's
        packet ``upto``; copies the runs in between; returns the new copy cursor."""
        gap = self._psi_gap
        kidx = self._kidx
        assert gap is not None and self._last_psi_pkt is not None and kidx is not None
        kbase = self._kbase
        end = kbase + int(kidx[upto]) + self._added
        if self.cbr:
            # no packets may be added: the tables keep to frame starts (queued for null slots)
            # and the input's PAT/PMT slots; see docs/ts.md
            self._last_psi_pkt = end
            self._pos = end
            return last
        while end - self._last_psi_pkt > gap:
            want = self._last_psi_pkt + gap - kbase - self._added
            at = max(int(np.searchsorted(kidx, want, side="left")), last)
            at = min(at, upto)
            if self._gap_changes and self._gap_changes[0][0] < at:
                self._apply_gaps(at)  # a new rate from a PCR on the way: recompute
                gap = self._psi_gap
                assert gap is not None
                continue
            if at > last:
                pieces.append(mv[last * TS_PACKET_SIZE : at * TS_PACKET_SIZE])
            self._pos = kbase + int(kidx[at]) + self._added
            psi = self._psi_packets()
            pieces.append(psi)
            self._added += len(psi) // TS_PACKET_SIZE
            end += len(psi) // TS_PACKET_SIZE
            self._last_psi_t = self._last_t
            last = at
        self._pos = end
        return last

    def flush(self) -> bytes:
        """The end of the stream: synchronous metadata still waiting for its turn (the last
        frames' in presentation order), and in CBR mode the queued packets that found no null
        slot (added at the end)."""
        head = b""
        if self._held is not None:  # the last PCR interval: no PCR after it to look at
            held, self._held = self._held, None
            held_f, self._held_fields = self._held_fields, None
            head = b"".join(self._process(held, held_f))  # (counted in output_packets there)
        tail = self._release_sync(None) if self._sync_pending else b""
        if self.cbr:
            self._cbr.enqueue(self._frame, tail)
            return head + self._cbr.drain()
        self.report.output_packets += len(tail) // TS_PACKET_SIZE
        return head + tail + self._cbr.drain()

    def feed(self, data: bytes, *, final: bool = False, trust_boundaries: bool = False) -> bytes:
        """Streaming convenience (live input): raw bytes in (any split, e.g. one UDP datagram
        at a time), output bytes out. A partial packet at the end waits for the next call;
        ``final`` flushes it (counted as truncated). The last whole packet is held back until
        the next sync byte confirms it, unless ``trust_boundaries`` (packet-aligned datagrams:
        no added latency)."""
        from .ts import SplitState, split_packets

        if self._split is None:
            self._split = SplitState()
        buf = self._pending + data if self._pending else data
        last = final or (trust_boundaries and len(buf) % TS_PACKET_SIZE == 0)
        block, used = split_packets(
            buf, base_offset=self._fed, errors=self.errors, final=last, state=self._split
        )
        self._pending = buf[used:]
        self._fed += used
        self.report.input_bytes += used
        out = b"".join(self.process(block)) if block.count else b""
        if final:
            out += self.flush()
        self.report.output_bytes += len(out)
        return out

    def finish(self) -> InsertReport:
        self._delays()
        self.report.errors = self.errors.to_dict()
        warnings = self.report.warnings
        if self.video_pid is None and "no video stream found: nothing inserted" not in warnings:
            warnings.append("no video stream found: nothing inserted")
        if self.rate is not None and self._frame_ticks:
            fps = PTS_CLOCK / self._frame_ticks
            msg = (
                f"KLV rate {self.rate:g} Hz is above the video's {fps:.3g} frames/s: KLV goes in "
                "at frame starts, so one KLV packet per frame"
            )
            if self.rate > fps * 1.001 and msg not in warnings:
                warnings.append(msg)
        return self.report


# ----------------------------------------------------------------------------- layout probe


def probe_layout(
    data: bytes, *, errors: ErrorLog | None = None
) -> tuple[TsDemuxer, Program | None, set[int]]:
    """Read the start of a stream: its PSI, or (when there is none) a program guessed from the
    PES it carries. Returns the demuxer (PSI, PCRs, PID counts; no frames), the guessed program
    (None when the PSI is usable) and every PID seen."""
    from .ts import split_packets

    # (the continuity counters are the inserter's to check: it reads the head again)
    dem = TsDemuxer(payload_pids=set(), frames=False, continuity=False)
    errs = errors if errors is not None else ErrorLog()
    block, _ = split_packets(data, errors=errs, final=False, view=True)
    if block.count:
        dem.feed_block(block)
    seen = set(dem.pid_counts)
    if any(p.video is not None for p in dem.programs.values()):
        return dem, None, seen
    if not block.count:
        return dem, None, seen
    # no usable PSI: look for a video PES
    arr = block.array()
    f = packet_fields(arr)
    pcr_pids = set(f.pid[f.has_pcr].tolist())
    for j in np.flatnonzero(f.pusi).tolist():
        pkt = bytes(block.data[j * TS_PACKET_SIZE : (j + 1) * TS_PACKET_SIZE])
        po = payload_offset(pkt)
        pl = pkt[po:]
        if len(pl) < 9 or pl[:3] != b"\x00\x00\x01" or not 0xE0 <= pl[3] <= 0xEF:
            continue
        try:
            h = parse_pes_header(pl)
        except ParseError:
            continue
        st = sniff_video_codec(pl[h.header_size :])
        if st is None:
            continue
        vpid = int(f.pid[j])
        pcr = vpid if vpid in pcr_pids else (min(pcr_pids) if pcr_pids else NULL_PID)
        pmt_pid = next(p for p in range(0x1000, 0x1FFE) if p not in seen)
        prog = Program(1, pmt_pid, pcr, 0, [], [ElementaryStream(st, vpid, [])])
        return dem, prog, seen
    return dem, None, seen


def _head_rate(dem: TsDemuxer, head: bytes, *, replace_existing: bool) -> float | None:
    """Kept packets per second in the probed head: the slowest of its PCR intervals (of the video
    program's PCR PID), as the inserter's own pacing takes the slowest recent interval. Sets the
    PSI pacing gap before the inserter has measured two PCRs itself."""
    from .ts import packet_pids

    prog = next((p for p in dem.programs.values() if p.video is not None), None)
    if prog is None:
        return None
    pcrs = [(o, v) for o, p, v in dem.pcrs if p == prog.pcr_pid]
    if len(pcrs) < 2:
        return None
    usable = len(head) - len(head) % TS_PACKET_SIZE
    gone = [PAT_PID, prog.pmt_pid]
    if replace_existing:
        gone += [s.pid for s in prog.klv_streams if s.pid != prog.pcr_pid]
    kept = np.concatenate(([0], np.cumsum(~pid_in(packet_pids(head[:usable]), gone))))
    rates = []
    for (o0, v0), (o1, v1) in itertools.pairwise(pcrs):
        dt = ((v1 - v0) % PCR_MODULO) / PCR_CLOCK
        if 0 < dt <= MAX_PCR_GAP_S:
            rates.append(float(kept[o1 // TS_PACKET_SIZE] - kept[o0 // TS_PACKET_SIZE]) / dt)
    rates = [x for x in rates if x > 0]
    return min(rates[:PSI_RATE_WINDOW]) if rates else None


def _head_peak_bits(dem: TsDemuxer) -> float | None:
    """The fastest transport rate (bit/s) over the PCR intervals of the probed head (of the
    video program's PCR PID): what the metadata_STD_descriptor's leak rate is set from."""
    prog = next((p for p in dem.programs.values() if p.video is not None), None)
    if prog is None:
        return None
    pcrs = [(o, v) for o, p, v in dem.pcrs if p == prog.pcr_pid]
    best = None
    for (o0, v0), (o1, v1) in itertools.pairwise(pcrs):
        dt = ((v1 - v0) % PCR_MODULO) / PCR_CLOCK
        if 0 < dt <= MAX_PCR_GAP_S and o1 > o0:
            r = (o1 - o0) * 8 / dt
            best = r if best is None else max(best, r)
    return best


def _pcr_rows(f: PacketFields, pcr_pid: int) -> np.ndarray:
    """The packets (of the block ``f`` describes) of ``pcr_pid`` whose adaptation field carries
    a PCR."""
    return np.flatnonzero(
        (f.pid == pcr_pid) & f.has_af & (f.af_len >= 7) & ((f.af_flags & 0x10) != 0)
    )


def _sub_fields(f: PacketFields, a: int, b: int) -> PacketFields:
    """The header fields of packets ``a`` to ``b`` (views)."""
    return PacketFields(*(getattr(f, k)[a:b] for k in PacketFields.__slots__))


def _sub_block(block: PacketBlock, a: int, b: int, *, copy: bool = False) -> PacketBlock:
    """Packets ``a`` to ``b`` of a block: a view of its bytes (``copy``: bytes of their own,
    for a part that outlives the call)."""
    view = memoryview(block.data)[a * TS_PACKET_SIZE : b * TS_PACKET_SIZE]
    return PacketBlock(bytes(view) if copy else view, block.offsets[a:b])  # type: ignore[arg-type]


def head_metadata_std(data: bytes, *, probe_bytes: int = 22_000 * TS_PACKET_SIZE) -> MetadataStd:
    """The metadata_STD_descriptor values :func:`insert_klv` writes for a stream starting with
    ``data`` (leak rates from its fastest PCR interval); pass it to a live
    :class:`KlvInserter` as ``metadata_std`` for the same output."""
    head = data[:probe_bytes]
    dem, _guessed, _seen = probe_layout(head)
    return descriptor_for(_head_peak_bits(dem))


def head_packet_rate(
    data: bytes, *, replace_existing: bool = True, probe_bytes: int = 22_000 * TS_PACKET_SIZE
) -> float | None:
    """The ``rate_hint`` that :func:`insert_klv` gives :class:`KlvInserter` for a stream
    starting with ``data`` (kept packets per second of its head; None when it has < 2 PCRs)."""
    head = data[:probe_bytes]
    dem, _guessed, _seen = probe_layout(head)
    return _head_rate(dem, head, replace_existing=replace_existing)


def _writev(fd: int, pieces: list[Any]) -> None:
    """Every byte of ``pieces`` written to the file ``fd``: ``writev`` of up to IOV_MAX
    pieces a call, going on after a short write."""
    for i in range(0, len(pieces), IOV_MAX):
        batch = pieces[i : i + IOV_MAX]
        done = os.writev(fd, batch)
        if done == sum(map(len, batch)):
            continue
        for p in batch:
            n = len(p)
            if done >= n:
                done -= n
                continue
            view = memoryview(p)[done:]
            while view:
                view = view[os.write(fd, view) :]
            done = 0


class _Chain:
    """A reader that gives back the probed head first, then the rest of the file."""

    def __init__(self, head: bytes, rest: BinaryIO) -> None:
        self.first: bytes | None = head
        self.rest = rest

    def read(self, n: int) -> bytes:
        if self.first is not None:
            b, self.first = self.first, None
            if b:
                return b
        return self.rest.read(n)


def insert_klv(
    src: str | os.PathLike[str] | BinaryIO,
    dst: str | os.PathLike[str] | BinaryIO,
    packet_for_frame: PacketForFrame,
    *,
    mode: Mode = "sync",
    rate: float | None = None,
    klv_pid: int | None = None,
    replace_existing: bool = True,
    psi_interval: float = 0.1,
    program_number: int | None = None,
    chunk_packets: int = 22_000,
    probe_bytes: int = 22_000 * TS_PACKET_SIZE,
    progress: Callable[[int], None] | None = None,
    cbr: bool = False,
) -> InsertReport:
    """Insert KLV into the transport stream ``src``, writing ``dst``; see :class:`KlvInserter`.

    ``packet_for_frame(frame_index, pts_90k)`` returns the KLV bytes for a frame (or None for
    none). ``progress`` is called with the number of input bytes read since the last call.
    ``cbr``: put KLV and PSI into the input's null packets instead of adding packets, so that
    a constant-bit-rate stream keeps its rate and every video packet its position.
    ``chunk_packets``: packets read at a time after the probed head (the default, the head's
    size: each block costs some fixed work, so fewer blocks cost less; the output does not
    depend on it).
    """
    t0 = time.perf_counter()
    own_in = not hasattr(src, "read")
    own_out = not hasattr(dst, "write")
    if own_in and own_out:
        sp, dp = os.fspath(cast("str", src)), os.fspath(cast("str", dst))
        if os.path.exists(dp) and os.path.exists(sp) and os.path.samefile(sp, dp):
            raise ValidationError(
                "the output would overwrite the input",
                source=dp,
                field="output",
                rule="insertion streams the input: write another file",
                expected="a different path",
                got=dp,
            )
    fin: BinaryIO = open(os.fspath(cast("str", src)), "rb") if own_in else cast("BinaryIO", src)  # noqa: SIM115
    name = os.fspath(cast("str", src)) if own_in else getattr(src, "name", None)
    try:
        head = fin.read(probe_bytes)
        perrs = ErrorLog()
        _dem, guessed, seen = probe_layout(head, errors=perrs)
        hint = _head_rate(_dem, head, replace_existing=replace_existing)
        std = descriptor_for(_head_peak_bits(_dem))
        ins = KlvInserter(
            packet_for_frame,
            mode=mode,
            rate=rate,
            klv_pid=klv_pid,
            replace_existing=replace_existing,
            psi_interval=psi_interval,
            program_number=program_number,
            source=str(name) if name is not None else None,
            layout=guessed,
            used_pids=seen,
            cbr=cbr,
            rate_hint=hint,
            metadata_std=std,
        )
        fout: BinaryIO = (
            # unbuffered: a block's pieces (runs of input packets, a frame's KLV) go out in one
            # writev from where they are, not copied into a write buffer first
            open(os.fspath(cast("str", dst)), "wb", buffering=0)  # noqa: SIM115
            if own_out
            else cast("BinaryIO", dst)
        )
        out_fd = fout.fileno() if own_out else -1

        def write(pieces: list[Any]) -> None:
            if own_out:
                _writev(out_fd, pieces)
            else:
                fout.writelines(pieces)

        try:
            total_in = 0
            total_out = 0

            for block in iter_blocks(
                _Chain(head, fin), chunk_packets=chunk_packets, errors=ins.errors
            ):
                pieces = ins.process(block)
                write(pieces)
                total_out += sum(map(len, pieces))
                consumed = int(block.offsets[-1]) + TS_PACKET_SIZE - total_in if block.count else 0
                total_in += consumed
                if progress is not None:
                    progress(consumed)
            tail = ins.flush()
            write([tail])
            total_out += len(tail)
        finally:
            if own_out:
                fout.close()
        report = ins.finish()
        try:
            report.input_bytes = os.fstat(fin.fileno()).st_size if own_in else total_in
        except (OSError, AttributeError):
            report.input_bytes = total_in
        report.output_bytes = total_out
        report.output = os.fspath(cast("str", dst)) if own_out else getattr(dst, "name", None)
        report.elapsed_s = time.perf_counter() - t0
        if ins.video_pid is None:
            raise ValidationError(
                "no video stream found: KLV cannot be attached",
                source=str(name) if name else None,
                field="PMT",
                rule="ST 1402: KLV metadata describes the frames of a video stream",
                expected=f"a program with video ({', '.join(f'0x{t:02X}' for t in sorted(VIDEO_STREAM_TYPES))})",
                got="none (no PMT with video, and no video PES recognised)",
            )
        return report
    finally:
        if own_in:
            fin.close()


# ----------------------------------------------------------------------------- packet sources


def cycle_packets(packets: list[bytes], *, cycle: bool = True) -> PacketForFrame:
    """A ``packet_for_frame`` that hands out ``packets`` in turn, one per call: cycling when
    they run out, or (``cycle=False``) none after the last one."""
    if not packets:
        raise ValidationError("no KLV packets to insert", field="packets", expected=">= 1", got=0)
    state = {"i": 0}

    def for_frame(index: int, pts: int) -> bytes | None:
        i = state["i"]
        state["i"] = i + 1
        if not cycle and i >= len(packets):
            return None
        return packets[i % len(packets)]

    return for_frame


def split_klv_buffer(buf: bytes, *, source: str | None = None) -> Iterator[bytes]:
    """Whole KLV packets of a concatenation of packets (a ``.bin`` file)."""
    pos = 0
    n = len(buf)
    while pos < n:
        if buf[pos : pos + 4] != KLV_KEY_PREFIX:
            raise ParseError(
                "not a SMPTE ST 336 KLV key",
                source=source,
                offset=pos,
                field="key",
                rule="SMPTE ST 336: keys start 06 0E 2B 34",
                expected="06 0e 2b 34",
                got=buf[pos : pos + 4].hex(" "),
            )
        ln = klv_packet_length(buf, pos)
        if ln is None or pos + ln > n:
            raise ParseError(
                "KLV packet cut short",
                source=source,
                offset=pos,
                field="length",
                rule="SMPTE ST 336 BER length",
                expected=f"{ln} bytes" if ln else "a BER length",
                got=f"{n - pos} bytes",
            )
        yield buf[pos : pos + ln]
        pos += ln


__all__ = [
    "KLVA_REGISTRATION",
    "METADATA_STD",
    "AuCell",
    "InsertReport",
    "KlvAssembler",
    "KlvInserter",
    "KlvReading",
    "KlvUnit",
    "PacketForFrame",
    "au_cell",
    "cycle_packets",
    "head_metadata_std",
    "head_packet_rate",
    "insert_klv",
    "klv_packet_length",
    "klv_stream",
    "metadata_descriptor",
    "metadata_std_descriptor",
    "parse_au_cells",
    "probe_layout",
    "read_klv",
    "split_klv_buffer",
]
