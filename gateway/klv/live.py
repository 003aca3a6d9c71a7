"""Live KLV insertion: a transport stream in on UDP, DLI telemetry in on UDP, the stream with
EG0601 KLV out on UDP, with the added latency measured.

``gateway klv live --video udp://IN --telemetry udp://DLI --to udp://OUT [--sync|--async]``

* Video: every datagram is fed to the streaming :class:`gateway.klv.st1402.KlvInserter` as it
  arrives (packet-aligned datagrams are trusted, so nothing waits for the next one); the output
  goes out at once in datagrams of up to 7 TS packets. Video packets are copied byte for byte.
* Telemetry: :class:`gateway.klv.telemetry.DliUdpListener` decodes #4000, #3009, #3002, #3 and
  #21101 as they come and stamps them with their arrival time; each frame gets the telemetry
  state at the moment the frame's first packet arrives (the latest sample of each message; no
  extrapolation), mapped per seed Table B2-5.1 (:mod:`gateway.klv.dli_mapping`). Frames that
  arrive before any #4000 get no KLV (counted).
* Latency: for every input datagram, the time from its arrival (after ``recv``) to the last
  ``sendto`` of what it produced; reported as count / mean / p50 / p95 / p99 / max in ms,
  together with the age of the telemetry behind each packet (how stale the DLI data was).
* Bounded: ``duration`` seconds in total, or ``idle`` seconds without video after the first
  datagram; faults of the input stream are counted, never fatal.
* Trust (issue 10 §6): with ``vsm=udp://HOST:PORT`` telemetry is taken only from that address
  and port, and (``vsm_id``) only messages with the VSM's Source ID addressed to ``cucs_id`` or
  broadcast (:class:`gateway.dli_upload.link.LinkGuard`); the rest is counted, dropped and
  named in ``LiveReport.link``. ``gateway klv live`` requires ``--vsm``.
"""

from __future__ import annotations

import socket
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from gateway.dli_upload.link import LinkGuard
from gateway.errors import DecodeError, ValidationError

from .dli_mapping import INERTIAL, DliPacketSource, MappingOptions
from .publish import PACKETS_PER_DATAGRAM, open_sender, parse_udp_url
from .telemetry import DliUdpListener, parse_listen_url
from .ts import TS_PACKET_SIZE


def _stats_ms(values: list[float]) -> dict[str, float | int]:
    if not values:
        return {"count": 0}
    a = np.asarray(values) * 1000.0
    return {
        "count": int(a.size),
        "mean": round(float(a.mean()), 3),
        "p50": round(float(np.percentile(a, 50)), 3),
        "p95": round(float(np.percentile(a, 95)), 3),
        "p99": round(float(np.percentile(a, 99)), 3),
        "max": round(float(a.max()), 3),
    }


@dataclass(slots=True)
class LiveReport:
    video: str
    telemetry: str
    output: str
    mode: str
    wall_s: float = 0.0
    datagrams_in: int = 0
    bytes_in: int = 0
    datagrams_out: int = 0
    bytes_out: int = 0
    frames: int = 0
    klv_packets: int = 0
    frames_without_telemetry: int = 0
    latency_ms: dict[str, Any] = field(default_factory=dict)
    telemetry_age_ms: dict[str, Any] = field(default_factory=dict)
    telemetry_stats: dict[str, Any] = field(default_factory=dict)
    insert: dict[str, Any] = field(default_factory=dict)
    stopped_by: str = ""
    link: dict[str, Any] = field(default_factory=dict)  # what the link filter dropped

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class LiveInserter:
    """Binds the video and telemetry sockets at construction (port 0 = any free port; see
    :attr:`video_port`, :attr:`telemetry_port`), then :meth:`run` works until bounded."""

    def __init__(
        self,
        video: str,
        telemetry: str,
        to: str,
        *,
        mode: str = "sync",
        rate: float | None = None,
        options: MappingOptions | None = None,
        klv_pid: int | None = None,
        psi_interval: float = 0.1,
        vsm: str | None = None,
        vsm_id: int | None = None,
        cucs_id: int | None = None,
    ) -> None:
        from .st1402 import KlvInserter

        if mode not in ("sync", "async"):
            raise ValidationError("mode must be sync or async", field="mode", got=mode)
        host, port, group = parse_listen_url(video)
        self.video_url, self.telemetry_url, self.to_url = video, telemetry, to
        self.target = parse_udp_url(to)
        self.mode = mode
        self.vsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vsock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.vsock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            self.vsock.bind((group or host, port))
        except OSError as exc:
            self.vsock.close()
            raise ValidationError(
                f"cannot listen on {video}: {exc}", field="--video", got=video
            ) from None
        if group:
            mreq = socket.inet_aton(group) + socket.inet_aton("0.0.0.0")
            self.vsock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        self.vsock.settimeout(0.02)
        self.video_port = self.vsock.getsockname()[1]
        try:
            guard = LinkGuard(None if vsm is None else _addr(vsm), vsm_id, cucs_id)
            self.listener = _GuardedListener(telemetry, guard)
        except ValidationError:
            self.vsock.close()
            raise
        self.telemetry_port = self.listener.port
        self.out = open_sender(self.target)
        self._now = time.time()
        self._ages: list[float] = []
        self._no_tm = 0
        self.source = DliPacketSource(
            self.listener.series, options=options, time_of_frame=self._frame_time
        )
        self.inserter = KlvInserter(
            self._packet_for_frame,
            mode=mode,  # type: ignore[arg-type]
            rate=rate,
            klv_pid=klv_pid,
            psi_interval=psi_interval,
            source=video,
            psi_lookahead=False,  # no added latency (the PSI pacing stays causal)
        )

        self._warm_up(options)

    @staticmethod
    def _warm_up(options: MappingOptions | None) -> None:
        """Build one packet before any video arrives, so that the first frame does not pay for
        imports (pyproj) and the encoder's compiled layouts (~100 ms once)."""
        from .dli_mapping import encode_state
        from .telemetry import TelemetryState

        st = TelemetryState(
            time.time(),
            {
                INERTIAL: {"latitude": 0.8, "longitude": 0.1, "altitude": 1000.0, "psi": 0.0},
                21101: {
                    "actual_centreline_azimuth_angle": 0.0,
                    "actual_centreline_elevation_angle": -0.8,
                    "actual_horizontal_field_of_view": 0.3,
                    "actual_vertical_field_of_view": 0.2,
                },
            },
            {INERTIAL: 0.0, 21101: 0.0},
        )
        encode_state(st, options)

    def _frame_time(self, index: int, pts: int) -> float:
        return self._now

    def _packet_for_frame(self, index: int, pts: int) -> bytes | None:
        series = self.listener.series
        last = series.last_time(INERTIAL)
        if last is None:
            self._no_tm += 1
            return None
        self._ages.append(max(self._now - last, 0.0))
        return self.source(index, pts)

    def _send(self, data: bytes, rep: LiveReport) -> None:
        step = self.target.packets_per_datagram * TS_PACKET_SIZE
        addr = (self.target.host, self.target.port)
        for k in range(0, len(data), step):
            chunk = data[k : k + step]
            self.out.sendto(chunk, addr)
            rep.datagrams_out += 1
            rep.bytes_out += len(chunk)

    def run(
        self,
        *,
        duration: float | None = None,
        idle: float | None = 5.0,
        stop: Any = None,
    ) -> LiveReport:
        """Work until ``duration`` s have passed, or ``idle`` s without video after the first
        datagram, or ``stop`` (a threading.Event) is set."""
        rep = LiveReport(self.video_url, self.telemetry_url, self.to_url, self.mode)
        lat: list[float] = []
        self.listener.start()
        t0 = time.monotonic()
        last_in: float | None = None
        try:
            while True:
                now = time.monotonic()
                if duration is not None and now - t0 >= duration:
                    rep.stopped_by = "duration"
                    break
                if idle is not None and last_in is not None and now - last_in >= idle:
                    rep.stopped_by = "idle"
                    break
                if stop is not None and stop.is_set():
                    rep.stopped_by = "stop"
                    break
                try:
                    data = self.vsock.recv(65536)
                except TimeoutError:
                    continue
                t_in = time.perf_counter()
                self._now = time.time()
                last_in = time.monotonic()
                rep.datagrams_in += 1
                rep.bytes_in += len(data)
                out = self.inserter.feed(data, trust_boundaries=True)
                if out:
                    self._send(out, rep)
                lat.append(time.perf_counter() - t_in)
            tail = self.inserter.feed(b"", final=True)
            if tail:
                self._send(tail, rep)
        finally:
            self.listener.stop()
            self.vsock.close()
            self.out.close()
        ins = self.inserter.finish()
        rep.wall_s = round(time.monotonic() - t0, 3)
        rep.frames = ins.frames
        rep.klv_packets = ins.klv_packets
        rep.frames_without_telemetry = self._no_tm
        rep.latency_ms = _stats_ms(lat)
        rep.telemetry_age_ms = _stats_ms(self._ages)
        rep.telemetry_stats = self.listener.series.summary()
        rep.link = self.listener.guard.to_dict()
        rep.insert = {
            "video_pid": ins.video_pid,
            "klv_pid": ins.klv_pid,
            "video_packets": ins.video_packets,
            "errors": ins.errors,
            "warnings": ins.warnings,
        }
        return rep


def _addr(url: str) -> tuple[str, int]:
    from gateway.dli_upload.transport import parse_udp_url as dli_url
    from gateway.dli_upload.transport import resolve

    return resolve(dli_url(url))


class _GuardedListener(DliUdpListener):
    """The telemetry listener behind the link filter: datagrams from the VSM's address only,
    messages from its ID to us (or broadcast) only."""

    def __init__(self, url: str, guard: LinkGuard) -> None:
        super().__init__(url, clock="receipt")
        self.guard = guard

    def _take(self, data: bytes, addr: Any) -> None:
        from gateway.dli_upload.codec import decode_datagram, encode_datagram

        g = self.guard
        if not g.accept_datagram(addr):
            return
        if g.source_id is not None or g.local_id is not None:
            try:
                msgs = decode_datagram(data, strict=False)
            except DecodeError:
                msgs = []  # framing damage: add_datagram counts it
            kept = [m for m in msgs if g.accept_message(m.source_id, m.dest_id, m.type)]
            if len(kept) < len(msgs):
                kept = [m for m in kept if m.error is None]
                if not kept:
                    return
                data = encode_datagram(kept)
        super()._take(data, addr)


def run_live(
    video: str,
    telemetry: str,
    to: str,
    *,
    mode: str = "sync",
    duration: float | None = None,
    idle: float | None = 5.0,
    rate: float | None = None,
    options: MappingOptions | None = None,
) -> LiveReport:
    """Bind, then insert until bounded; see :class:`LiveInserter`."""
    return LiveInserter(video, telemetry, to, mode=mode, rate=rate, options=options).run(
        duration=duration, idle=idle
    )


__all__ = ["PACKETS_PER_DATAGRAM", "LiveInserter", "LiveReport", "run_live"]
