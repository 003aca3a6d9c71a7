"""``gateway klv check``: ST 1402 carriage and ST 0601 / ST 0902 content conformance of a TS.

Findings have a level (``error`` fails the check, ``warning`` does not), the rule, a message
and where (PID, byte offset), with a count when the same finding repeats. What is checked:

* transport: sync, continuity counters, transport errors, PSI CRCs (ISO/IEC 13818-1); PAT and
  PMT more often than 4 per second (ST 1402, notes/klv.md §2.3); PCR at most 100 ms apart
  (ISO/IEC 13818-1 2.7.2);
* carriage (ST 1402): a video program with at least one KLV stream; synchronous streams:
  stream_type 0x15, a metadata_descriptor "KLVA" and one metadata_STD_descriptor, stream_id
  0xFC, a PTS on every PES equal to a video frame's PTS, well-formed AU cells; asynchronous
  streams: stream_type 0x06 with the "KLVA" registration in the ES loop, stream_id 0xBD, no
  PTS (FFmpeg's 0xFC + PTS is a warning: readers accept it);
* content: every KLV packet decodes strictly as ST 0601 (checksum, tag 2 first, tag 65, tag 1
  last); Precision Time Stamps never go back; the ST 0902 minimum metadata set refreshed in
  every ``window_s`` (default 30 s) of Precision Time Stamp time, and ST 0102 items 1, 2, 3, 12,
  13, 22 in every tag 48; KLV rate against the frame
  rate and gaps over one second.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .st1402 import KlvReading, read_klv
from .ts import (
    PCR_CLOCK,
    PTS_CLOCK,
    STREAM_ID_METADATA,
    STREAM_ID_PRIVATE_1,
    STREAM_TYPE_METADATA_PES,
    pts_diff,
)

UAS_LS_KEY = bytes.fromhex("060e2b34020b01010e01030101000000")

#: ST 0902 minimum metadata set: each entry is a group of alternatives (notes/klv.md §1.8).
ST0902_GROUPS: tuple[tuple[int, ...], ...] = (
    (1,),
    (2,),
    (3,),
    (5,),
    (6, 90),
    (7, 91),
    (10,),
    (11,),
    (12,),
    (13,),
    (14,),
    (15, 75, 104),
    (16,),
    (17,),
    (18,),
    (19,),
    (20,),
    (21,),
    (22, 96),
    (23,),
    (24,),
    (25, 78),
    (48,),
    (65,),
)
#: ST 0102 items the ST 0902 minimum set asks for inside tag 48 (notes/klv.md §1.7-1.8):
#: 1 classification, 2 country coding method, 3 classifying country, 12 object country coding
#: method, 13 object country codes, 22 version (4/5/6 only when applicable: not checked).
ST0102_MINIMUM: tuple[tuple[int, str], ...] = (
    (1, "classification"),
    (2, "country_coding_method"),
    (3, "classifying_country"),
    (12, "object_country_coding_method"),
    (13, "object_country_codes"),
    (22, "version"),
)
MAX_PSI_INTERVAL_S = 0.25
MAX_PCR_INTERVAL_S = 0.1


@dataclass(slots=True)
class Finding:
    level: str  # "error" | "warning" | "info"
    rule: str
    message: str
    pid: int | None = None
    offset: int | None = None
    count: int = 1

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "level": self.level,
            "rule": self.rule,
            "message": self.message,
            "count": self.count,
        }
        if self.pid is not None:
            d["pid"] = self.pid
        if self.offset is not None:
            d["offset"] = self.offset
        return d


@dataclass(slots=True)
class CheckReport:
    source: str | None
    findings: list[Finding] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not any(f.level == "error" for f in self.findings)

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.level == "error"]

    def add(
        self,
        level: str,
        rule: str,
        message: str,
        *,
        pid: int | None = None,
        offset: int | None = None,
        count: int = 1,
    ) -> None:
        self.findings.append(Finding(level, rule, message, pid, offset, count))

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "ok": self.ok,
            "errors": len(self.errors),
            "warnings": sum(1 for f in self.findings if f.level == "warning"),
            "summary": self.summary,
            "findings": [f.to_dict() for f in self.findings],
        }


_TRANSPORT_RULES = {
    "sync_loss": ("ISO/IEC 13818-1 2.4.3.2 sync_byte", "bytes without TS sync skipped"),
    "continuity": (
        "ISO/IEC 13818-1 2.4.3.3 continuity_counter",
        "continuity counter errors (lost packets)",
    ),
    "transport_error": (
        "ISO/IEC 13818-1 2.4.3.2 transport_error_indicator",
        "packets flagged with transport errors",
    ),
    "crc": ("ISO/IEC 13818-1 Annex A CRC_32", "PSI sections with a bad CRC"),
    "psi": ("ISO/IEC 13818-1 2.4.4 PSI syntax", "malformed PSI sections"),
    "pes": ("ISO/IEC 13818-1 2.4.3.6 PES syntax", "malformed or cut PES packets"),
    "klv": ("SMPTE ST 336 KLV framing", "KLV data that is not a whole KLV packet"),
    "truncated_bytes": ("ISO/IEC 13818-1 2.4.3.2", "bytes of a partial packet at the end"),
}


def _time_at(pcr_off: np.ndarray, pcr_t: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return np.interp(offsets.astype(np.float64), pcr_off.astype(np.float64), pcr_t)


def check_stream(
    source: str | os.PathLike[str] | bytes,
    *,
    window_s: float = 30.0,
    reading: KlvReading | None = None,
) -> CheckReport:
    """Check a transport stream; see the module docstring."""
    from .st0601 import decode_packet

    r = reading or read_klv(source)
    dem = r.demuxer
    rep = CheckReport(r.source)
    # ---- transport
    for kind, n in sorted(r.errors.counts.items()):
        if kind == "skipped_bytes":
            continue
        rule, what = _TRANSPORT_RULES.get(kind, (kind, kind))
        first = next((s for s in r.errors.samples if s["kind"] == kind), {})
        rep.add(
            "error",
            rule,
            f"{n} {what}" + (f": {first.get('message')}" if first else ""),
            pid=first.get("pid"),
            offset=first.get("offset"),
            count=n,
        )
    video_progs = [p for p in r.programs if p.video is not None]
    rep.summary["packets"] = dem.packets
    rep.summary["programs"] = [
        {
            "program_number": p.program_number,
            "pmt_pid": p.pmt_pid,
            "pcr_pid": p.pcr_pid,
            "streams": [
                {
                    "pid": s.pid,
                    "stream_type": s.stream_type,
                    "kind": s.kind,
                    "carriage": s.carriage,
                    "codec": s.codec,
                }
                for s in p.streams
            ],
        }
        for p in r.programs
    ]
    if not r.programs:
        rep.add("error", "ISO/IEC 13818-1 2.4.4 PAT/PMT", "no PAT/PMT found")
        return rep
    if not video_progs:
        rep.add(
            "error",
            "ST 1402: metadata in a motion-imagery program",
            "no program with a video stream",
        )
    # PCR timeline (of the first video program's PCR PID)
    pcr_pid = video_progs[0].pcr_pid if video_progs else r.programs[0].pcr_pid
    pcrs = [(o, v) for o, p, v in dem.pcrs if p == pcr_pid]
    pcr_off = np.array([o for o, _ in pcrs], dtype=np.int64)
    pcr_t = np.array([v for _, v in pcrs], dtype=np.float64) / PCR_CLOCK
    if len(pcr_t) > 1:
        # unwrap the 33-bit base
        wrap = (1 << 33) * 300 / PCR_CLOCK
        d = np.diff(pcr_t)
        pcr_t = pcr_t.copy()
        pcr_t[1:] += np.cumsum(np.where(d < -wrap / 2, wrap, 0.0))
        gaps = np.diff(pcr_t)
        rep.summary["pcr_max_interval_s"] = round(float(gaps.max()), 4)
        nbad = int((gaps > MAX_PCR_INTERVAL_S + 1e-3).sum())
        if nbad:
            rep.add(
                "error",
                "ISO/IEC 13818-1 2.7.2: PCR every <= 100 ms",
                f"{nbad} PCR intervals over 100 ms (max {gaps.max():.3f} s)",
                pid=pcr_pid,
                count=nbad,
            )
        nback = int((gaps < 0).sum())
        if nback:
            rep.add(
                "error",
                "ISO/IEC 13818-1 2.4.2.2: PCR increases",
                f"PCR goes back {nback} times",
                pid=pcr_pid,
                count=nback,
            )
        stream_s = float(pcr_t[-1] - pcr_t[0])
        # PSI repetition
        for label, pids in (("PAT", [0]), ("PMT", [p.pmt_pid for p in video_progs[:1]])):
            offs = np.array(
                sorted(o for pid in pids for o in dem.psi_offsets.get(pid, [])), dtype=np.int64
            )
            if offs.size == 0:
                continue
            inside = offs[(offs >= pcr_off[0]) & (offs <= pcr_off[-1])]
            if inside.size >= 1 and stream_s > 2 * MAX_PSI_INTERVAL_S:
                at = _time_at(pcr_off, pcr_t, inside)
                at = np.concatenate(([pcr_t[0]], at, [pcr_t[-1]]))
                worst = float(np.diff(at).max())
                rep.summary[f"{label.lower()}_max_interval_s"] = round(worst, 3)
                if worst > MAX_PSI_INTERVAL_S + 0.02:
                    rep.add(
                        "error",
                        "ST 1402: PAT and PMT more than 4 times a second",
                        f"{label} interval up to {worst:.3f} s",
                        pid=int(pids[0]),
                    )
    elif video_progs:
        rep.add(
            "warning",
            "ISO/IEC 13818-1 2.4.2.2 PCR",
            "fewer than two PCRs: clock checks skipped",
            pid=pcr_pid,
        )
    # ---- carriage
    frames = r.frames
    frame_pts = {f.pts for f in frames if f.pts is not None}
    rep.summary["video_frames"] = len(frames)
    fps = None
    fpts = sorted(f.pts for f in frames if f.pts is not None)
    if len(fpts) > 2:
        steps = np.diff(np.array(fpts, dtype=np.int64))
        steps = steps[steps > 0]
        if steps.size:
            fps = PTS_CLOCK / float(np.median(steps))
            rep.summary["video_fps"] = round(fps, 3)
    klv_streams = [s for p in video_progs for s in p.klv_streams]
    if video_progs and not klv_streams:
        rep.add(
            "error",
            "STANAG 4586 (seed L17256-17257): motion imagery with EG0601 KLV",
            "no KLV stream in the video program",
        )
    pes_by_pid: dict[int, list[Any]] = {}
    for pu in dem.pes_units:
        pes_by_pid.setdefault(pu.pid, []).append(pu)
    units_by_pid = r.by_pid()
    streams_summary = []
    for s in klv_streams:
        pes = pes_by_pid.get(s.pid, [])
        units = units_by_pid.get(s.pid, [])
        info: dict[str, Any] = {
            "pid": s.pid,
            "carriage": s.carriage,
            "pes": len(pes),
            "klv_packets": len(units),
        }
        streams_summary.append(info)
        if s.carriage == "sync":
            if not any(
                d.tag == 0x26 and d.metadata_format_identifier == b"KLVA" for d in s.descriptors
            ):
                rep.add(
                    "error",
                    "ST 1402 synchronous: metadata_descriptor with format_identifier KLVA",
                    "missing metadata_descriptor",
                    pid=s.pid,
                )
            nstd = sum(1 for d in s.descriptors if d.tag == 0x27)
            if nstd != 1:
                rep.add(
                    "error",
                    "ST 1402 synchronous: exactly one metadata_STD_descriptor",
                    f"{nstd} metadata_STD_descriptors",
                    pid=s.pid,
                )
            bad_sid = [u for u in pes if u.stream_id != STREAM_ID_METADATA]
            if bad_sid:
                rep.add(
                    "error",
                    "ST 1402 synchronous: PES stream_id 0xFC",
                    f"{len(bad_sid)} PES with stream_id 0x{bad_sid[0].stream_id:02X}",
                    pid=s.pid,
                    offset=bad_sid[0].offset,
                    count=len(bad_sid),
                )
            no_pts = [u for u in pes if u.pts is None]
            if no_pts:
                rep.add(
                    "error",
                    "ST 1402 synchronous: PTS on every metadata PES",
                    f"{len(no_pts)} PES without PTS",
                    pid=s.pid,
                    offset=no_pts[0].offset,
                    count=len(no_pts),
                )
            off = [u for u in pes if u.pts is not None and u.pts not in frame_pts]
            if off and frame_pts:
                rep.add(
                    "error",
                    "ST 1402 synchronous: metadata PTS = the PTS of its video frame",
                    f"{len(off)} PES whose PTS matches no video frame",
                    pid=s.pid,
                    offset=off[0].offset,
                    count=len(off),
                )
            info["pts_aligned"] = len(pes) - len(off) - len(no_pts)
            klv_pts = {u.pts for u in pes if u.pts is not None}
            info["frames_without_klv"] = sum(1 for p in frame_pts if p not in klv_pts)
            if s.stream_type == STREAM_TYPE_METADATA_PES:
                cellless = [u for u in pes if u.data[:4] == UAS_LS_KEY[:4]]
                if cellless:
                    rep.add(
                        "error",
                        "ISO/IEC 13818-1 2.12.4: synchronous metadata PES carry AU cells",
                        f"{len(cellless)} PES without AU cells",
                        pid=s.pid,
                        offset=cellless[0].offset,
                        count=len(cellless),
                    )
            seqs = [u.sequence_number for u in units if u.sequence_number is not None]
            if len(seqs) > 1:
                nseq = sum(1 for a, b in itertools.pairwise(seqs) if (b - a) & 0xFF != 1)
                if nseq:
                    rep.add(
                        "warning",
                        "ISO/IEC 13818-1 2.12.4: AU cell sequence_number increments",
                        f"{nseq} sequence_number steps other than +1",
                        pid=s.pid,
                        count=nseq,
                    )
        else:
            if not any(d.registration == b"KLVA" for d in s.descriptors):
                rep.add(
                    "warning",
                    "ST 1402 asynchronous: KLVA registration_descriptor in the ES loop",
                    "KLVA registration only in the program loop",
                    pid=s.pid,
                )
            bd = [u for u in pes if u.stream_id != STREAM_ID_PRIVATE_1]
            if bd:
                rep.add(
                    "warning",
                    "ST 1402 asynchronous: PES stream_id 0xBD",
                    f"{len(bd)} PES with stream_id 0x{bd[0].stream_id:02X} (FFmpeg style)",
                    pid=s.pid,
                    offset=bd[0].offset,
                    count=len(bd),
                )
            wp = [u for u in pes if u.pts is not None]
            if wp:
                rep.add(
                    "warning",
                    "ST 1402 asynchronous: no PTS",
                    f"{len(wp)} PES with a PTS",
                    pid=s.pid,
                    offset=wp[0].offset,
                    count=len(wp),
                )
    rep.summary["klv_streams"] = streams_summary
    # ---- content
    all_units = [u for s in klv_streams for u in units_by_pid.get(s.pid, [])]
    if klv_streams and not all_units:
        rep.add(
            "error",
            "ST 1402: KLV stream carries KLV packets",
            "the KLV streams carry no KLV packet",
        )
    n_0601 = 0
    bad_ck = []
    bad_strict = []
    not_0601 = 0
    stamps: list[tuple[int, set[int]]] = []
    stamps_by_pid: dict[int, list[tuple[int, int]]] = {}
    pts_base: dict[int, int] = {}
    sec_missing: dict[int, int] = {}  # ST 0102 item -> packets whose tag 48 lacks it
    sec_first: Any = None
    sec_bad = 0
    for u in all_units:
        if u.key != UAS_LS_KEY:
            not_0601 += 1
            continue
        n_0601 += 1
        try:
            p = decode_packet(u.data, strict=False)
        except Exception as exc:  # the codec raises DecodeError only
            bad_strict.append((u, str(exc)))
            continue
        if not p.checksum_ok:
            bad_ck.append(u)
        strict_problems = [pr for pr in p.problems if "checksum mismatch" not in pr.message]
        if strict_problems:
            bad_strict.append((u, strict_problems[0].message))
        if 48 in p:
            try:
                sec = p[48]
            except Exception:  # DecodeError: already a strict-decode finding
                sec = None
            if sec is None or not hasattr(sec, "classification"):
                sec_bad += 1
            else:
                lacking = [t for t, attr in ST0102_MINIMUM if getattr(sec, attr) is None]
                for t in lacking:
                    sec_missing[t] = sec_missing.get(t, 0) + 1
                if lacking and sec_first is None:
                    sec_first = u
        if p.timestamp is not None:
            stamps.append((p.timestamp, set(p.tags())))
            # synchronous metadata is in decode order: check its time in presentation order
            if u.carriage == "sync" and u.pts is not None:
                base = pts_base.setdefault(u.pid, u.pts)
                order_key = pts_diff(u.pts, base)  # unwrapped across a PTS wrap
            else:
                order_key = len(stamps)
            stamps_by_pid.setdefault(u.pid, []).append((order_key, p.timestamp))
    rep.summary["st0601_packets"] = n_0601
    if sec_missing:
        n_sec = max(sec_missing.values())
        rep.add(
            "error",
            "ST 0902 minimum metadata set: ST 0102 items 1, 2, 3, 12, 13, 22 in tag 48",
            f"{n_sec} security sets (tag 48) without ST 0102 item(s) "
            + ", ".join(str(t) for t in sorted(sec_missing)),
            pid=sec_first.pid if sec_first is not None else None,
            offset=sec_first.offset if sec_first is not None else None,
            count=n_sec,
        )
    if sec_bad:
        rep.add(
            "error",
            "ST 0102 security local set (tag 48)",
            f"{sec_bad} tag 48 values that do not decode as an ST 0102 set",
            count=sec_bad,
        )
    if not_0601:
        rep.add(
            "warning",
            "ST 0601 UAS Datalink LS key",
            f"{not_0601} KLV packets with another key (not checked)",
            count=not_0601,
        )
    if bad_ck:
        rep.add(
            "error",
            "ST 0601: checksum (running 16-bit sum)",
            f"{len(bad_ck)} packets with a bad checksum",
            pid=bad_ck[0].pid,
            offset=bad_ck[0].offset,
            count=len(bad_ck),
        )
    if bad_strict:
        u, msg = bad_strict[0]
        rep.add(
            "error",
            "ST 0601 packet structure (strict decode)",
            f"{len(bad_strict)} packets fail: {msg}",
            pid=u.pid,
            offset=u.offset,
            count=len(bad_strict),
        )
    if stamps:
        ts = np.array([t for t, _ in stamps], dtype=np.int64)
        for pid, st in stamps_by_pid.items():
            ordered = [t for _k, t in sorted(st, key=lambda x: x[0])]
            back = int((np.diff(np.array(ordered, dtype=np.int64)) < 0).sum())
            if back:
                rep.add(
                    "error",
                    "ST 0601 tag 2: Precision Time Stamps increase",
                    f"timestamp goes back {back} times",
                    pid=pid,
                    count=back,
                )
            for info in streams_summary:
                if info["pid"] == pid and fps and frames:
                    info["rate_hz"] = round(len(st) / (len(frames) / fps), 3)
        span = (int(ts.max()) - int(ts.min())) / 1e6
        rep.summary["klv_time_span_s"] = round(span, 3)
        # ST 0902 minimum set per window
        win_us = int(window_s * 1e6)
        t0 = int(ts.min())
        nwin = max(int((int(ts.max()) - t0) // win_us) + 1, 1)
        missing: dict[tuple[int, ...], int] = {}
        by_win: dict[int, set[int]] = {}  # one pass over the packets (was windows x packets)
        for t, tg in stamps:
            by_win.setdefault((t - t0) // win_us, set()).update(tg)
        for w in range(nwin):
            tags = by_win.get(w, set())
            for g in ST0902_GROUPS:
                if not tags & set(g):
                    missing[g] = missing.get(g, 0) + 1
        if missing:
            names = ", ".join("|".join(str(t) for t in g) for g in missing)
            rep.add(
                "error",
                f"ST 0902 minimum metadata set (refreshed every {window_s:g} s)",
                f"missing tags: {names}",
                count=len(missing),
            )
        # rates
        if fps and frames:
            dur = len(frames) / fps
            rate = len(stamps) / dur if dur > 0 else 0.0
            rep.summary["klv_rate_hz"] = round(rate, 3)
            rep.summary["klv_per_frame"] = round(len(stamps) / len(frames), 3)
        tsort = np.sort(ts)
        if tsort.size > 1:
            gap = float(np.diff(tsort).max()) / 1e6
            rep.summary["klv_max_gap_s"] = round(gap, 3)
            if gap > 1.0:
                rep.add(
                    "warning",
                    "ST 0902: metadata with the imagery it describes",
                    f"KLV gap of {gap:.3f} s",
                )
    # sync timing: the KLV time moves with the PTS
    sync_units = [
        u for u in all_units if u.carriage == "sync" and u.pts is not None and u.key == UAS_LS_KEY
    ]
    if len(sync_units) > 2:
        drift = []
        ref: tuple[int, int] | None = None
        for u in sync_units:
            try:
                p = decode_packet(u.data, strict=False)
            except Exception:
                continue
            if p.timestamp is None or u.pts is None:
                continue
            if ref is None:
                ref = (p.timestamp, u.pts)
                continue
            dt_klv = (p.timestamp - ref[0]) / 1e6
            dt_pts = pts_diff(u.pts, ref[1]) / PTS_CLOCK
            drift.append(abs(dt_klv - dt_pts))
        if drift:
            worst = max(drift)
            rep.summary["sync_time_drift_s"] = round(worst, 4)
            if worst > 0.1:
                rep.add(
                    "warning",
                    "ST 1402 synchronous: Precision Time Stamp follows the PTS",
                    f"KLV time and PTS drift apart by up to {worst:.3f} s",
                )
    return rep


__all__ = ["ST0102_MINIMUM", "ST0902_GROUPS", "CheckReport", "Finding", "check_stream"]
