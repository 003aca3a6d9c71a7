"""Publishing a transport stream to C4I consumers over UDP, paced by its PCR.

STANAG 4586 publishes the motion imagery and its KLV "on the same interface as the payload
data" to C4I nodes (seed L16455-16463; IER matrix L18150-18156: continuous, to any capable C4
node). The usual transport is MPEG-TS over UDP, 7 TS packets (1316 bytes) per datagram, unicast
or multicast, sent at the stream's own rate: each datagram leaves when the program clock
(interpolated between PCRs by byte position, ISO/IEC 13818-1 2.4.2.2) says it is due.

:func:`publish` sends, :class:`UdpReceiver` is a bounded receiver (tests, the demo's consumer).
IPv4 only.
"""

from __future__ import annotations

import ipaddress
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, BinaryIO
from urllib.parse import parse_qs, urlparse

import numpy as np

from gateway.errors import ValidationError

from .ts import (
    PCR_CLOCK,
    TS_PACKET_SIZE,
    ErrorLog,
    PacketBlock,
    iter_blocks,
    packet_fields,
    read_pcr,
)

PACKETS_PER_DATAGRAM = 7
PCR_WRAP = (1 << 33) * 300


@dataclass(slots=True)
class UdpTarget:
    host: str
    port: int
    ttl: int | None = None
    packets_per_datagram: int = PACKETS_PER_DATAGRAM
    multicast: bool = False
    interface: str | None = None  #: local address to send multicast from (``localaddr=``)


def parse_udp_url(url: str, *, ttl: int | None = None) -> UdpTarget:
    """``udp://HOST:PORT[?ttl=N&pkt_size=BYTES&localaddr=IP]`` (FFmpeg-style options)."""
    u = urlparse(url)
    if u.scheme != "udp" or not u.hostname or u.port is None:
        raise ValidationError(
            "not a udp://HOST:PORT URL",
            field="--to",
            rule="udp://HOST:PORT[?ttl=N&pkt_size=1316]",
            expected="udp://HOST:PORT",
            got=url,
        )
    q = parse_qs(u.query)
    try:
        if "ttl" in q and ttl is None:
            ttl = int(q["ttl"][0])
        ppd = PACKETS_PER_DATAGRAM
        if "pkt_size" in q:
            size = int(q["pkt_size"][0])
            if size < TS_PACKET_SIZE or size % TS_PACKET_SIZE:
                raise ValueError(size)
            ppd = size // TS_PACKET_SIZE
    except ValueError as exc:
        raise ValidationError(
            "bad udp URL option",
            field="--to",
            rule="ttl: 0-255; pkt_size: a multiple of 188",
            got=str(exc),
        ) from None
    if ttl is not None and not 0 <= ttl <= 255:
        raise ValidationError("TTL out of range", field="ttl", expected="0-255", got=ttl)
    try:
        host = socket.gethostbyname(u.hostname)
    except OSError as exc:
        raise ValidationError(
            "cannot resolve host", field="--to", got=u.hostname, expected="an IPv4 host"
        ) from exc
    mc = ipaddress.ip_address(host).is_multicast
    iface = q["localaddr"][0] if "localaddr" in q else None
    if iface is not None:
        try:
            ipaddress.IPv4Address(iface)
        except ValueError:
            raise ValidationError(
                "localaddr is not an IPv4 address", field="localaddr", got=iface
            ) from None
    return UdpTarget(host, u.port, ttl, ppd, mc, iface)


def open_sender(target: UdpTarget) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if target.multicast:
        s.setsockopt(
            socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1 if target.ttl is None else target.ttl
        )
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        if target.interface:
            s.setsockopt(
                socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(target.interface)
            )
    elif target.ttl is not None:
        s.setsockopt(socket.IPPROTO_IP, socket.IP_TTL, target.ttl)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    return s


@dataclass(slots=True)
class PublishReport:
    target: str
    datagrams: int = 0
    packets: int = 0
    bytes: int = 0
    loops: int = 0
    stream_s: float = 0.0  #: program-clock time covered
    wall_s: float = 0.0
    max_late_s: float = 0.0  #: worst lateness of a datagram against its PCR schedule
    paced: bool = True
    pcr_pid: int | None = None
    warnings: list[str] = field(default_factory=list)
    errors: dict[str, Any] = field(default_factory=dict)

    @property
    def mbit_per_s(self) -> float:
        return self.bytes * 8 / 1e6 / self.wall_s if self.wall_s > 0 else 0.0


class _Clock:
    """Program-clock seconds for every packet, from the PCRs of one PID, across blocks."""

    def __init__(self) -> None:
        self.pcr_pid: int | None = None
        self.last_idx: int | None = None  # global packet index of the last PCR
        self.last_t = 0.0  # its time (s, unwrapped, rebased over discontinuities)
        self.rate = 0.0  # seconds per packet
        self.base = 0.0
        self.prev_raw: int | None = None

    def times(self, block_pcrs: list[tuple[int, int]], start: int, n: int) -> np.ndarray | None:
        """Times of packets ``start .. start+n`` (global indexes) given PCRs (index, raw)."""
        pts: list[tuple[int, float]] = []
        for idx, raw in block_pcrs:
            if self.prev_raw is not None:
                d = (raw - self.prev_raw) % PCR_WRAP
                dt = d / PCR_CLOCK
                if dt > 1.0 or d > PCR_WRAP // 2:  # a discontinuity: continue at the current rate
                    est = (idx - (self.last_idx or idx)) * self.rate
                    t = self.last_t + est
                else:
                    t = self.last_t + dt
                if self.last_idx is not None and idx > self.last_idx:
                    r = (t - self.last_t) / (idx - self.last_idx)
                    if r > 0:
                        self.rate = r
            else:
                t = 0.0
            self.prev_raw = raw
            self.last_idx, self.last_t = idx, t
            pts.append((idx, t))
        if self.last_idx is None:
            return None
        idxs = np.arange(start, start + n, dtype=np.float64)
        if len(pts) >= 2:
            xi = np.array([p[0] for p in pts], dtype=np.float64)
            ti = np.array([p[1] for p in pts])
            out = np.interp(idxs, xi, ti)
            after = idxs > xi[-1]
            out[after] = ti[-1] + (idxs[after] - xi[-1]) * self.rate
            before = idxs < xi[0]
            out[before] = ti[0] + (idxs[before] - xi[0]) * self.rate
            return out
        return self.last_t + (idxs - self.last_idx) * self.rate


def _regroup(blocks: Iterator[PacketBlock], ppd: int) -> Iterator[PacketBlock]:
    """Blocks whose packet counts are multiples of ``ppd`` (the last one excepted), so that
    every datagram but the last carries ``ppd`` packets."""
    carry: PacketBlock | None = None
    for b in blocks:
        if carry is not None:
            b = PacketBlock(carry.data + b.data, np.concatenate((carry.offsets, b.offsets)))
            carry = None
        k = b.count - b.count % ppd
        if k < b.count:
            carry = PacketBlock(b.data[k * TS_PACKET_SIZE :], b.offsets[k:])
            b = PacketBlock(b.data[: k * TS_PACKET_SIZE], b.offsets[:k])
        if b.count:
            yield b
    if carry is not None and carry.count:
        yield carry


def publish(
    src: str | os.PathLike[str] | bytes,
    to: str | UdpTarget,
    *,
    ttl: int | None = None,
    loop: bool = False,
    max_loops: int | None = None,
    pace: bool = True,
    speed: float = 1.0,
    chunk_packets: int = 7 * 1024,
    progress: Callable[[int], None] | None = None,
    stop: threading.Event | None = None,
) -> PublishReport:
    """Send ``src`` to ``to`` (``udp://HOST:PORT`` or a :class:`UdpTarget`) at the PCR's pace
    (``speed`` times real time; ``pace=False``: as fast as possible). ``loop`` repeats the
    file (``max_loops`` times, else until ``stop`` is set)."""
    target = to if isinstance(to, UdpTarget) else parse_udp_url(to, ttl=ttl)
    if speed <= 0:
        raise ValidationError("speed must be positive", field="speed", expected="> 0", got=speed)
    rep = PublishReport(f"udp://{target.host}:{target.port}", paced=pace)
    sock = open_sender(target)
    errors = ErrorLog(None if isinstance(src, bytes) else os.fspath(src))
    ppd = target.packets_per_datagram
    dsize = ppd * TS_PACKET_SIZE
    t_wall0 = time.monotonic()
    clock = _Clock()
    stream_offset = 0.0  # added per loop
    g = 0  # global packet index
    first_t: float | None = None
    try:
        while True:
            f: BinaryIO | None = None
            if isinstance(src, bytes):
                blocks = _regroup(iter_blocks(src, errors=errors), ppd)
            else:
                f = open(os.fspath(src), "rb")  # noqa: SIM115
                blocks = _regroup(iter_blocks(f, chunk_packets=chunk_packets, errors=errors), ppd)
            loop_start_t = None
            last_t = 0.0
            try:
                for block in blocks:
                    n = block.count
                    times = None
                    if pace:
                        fl = packet_fields(block.array())
                        pcr_idx = np.flatnonzero(fl.has_pcr)
                        if clock.pcr_pid is None and pcr_idx.size:
                            clock.pcr_pid = int(fl.pid[pcr_idx[0]])
                            rep.pcr_pid = clock.pcr_pid
                        pcrs = []
                        for j in pcr_idx.tolist():
                            if int(fl.pid[j]) != clock.pcr_pid:
                                continue
                            v = read_pcr(block.data[j * TS_PACKET_SIZE : j * TS_PACKET_SIZE + 12])
                            if v is not None:
                                pcrs.append((g + j, v))
                        times = clock.times(pcrs, g, n)
                    data = block.data
                    for k in range(0, n, ppd):
                        if stop is not None and stop.is_set():
                            return rep
                        chunk = data[k * TS_PACKET_SIZE : k * TS_PACKET_SIZE + dsize]
                        if times is not None:
                            t = float(times[k]) + stream_offset
                            if first_t is None:
                                first_t = t
                            if loop_start_t is None:
                                loop_start_t = t
                            last_t = t
                            due = t_wall0 + (t - first_t) / speed
                            now = time.monotonic()
                            if due > now:
                                time.sleep(due - now)
                            else:
                                rep.max_late_s = max(rep.max_late_s, now - due)
                        sock.sendto(chunk, (target.host, target.port))
                        rep.datagrams += 1
                        rep.packets += len(chunk) // TS_PACKET_SIZE
                        rep.bytes += len(chunk)
                        if progress is not None:
                            progress(len(chunk))
                    g += n
            finally:
                if f is not None:
                    f.close()
            rep.loops += 1
            if pace and clock.last_idx is None and rep.loops == 1:
                rep.warnings.append("no PCR in the stream: sent as fast as possible")
            # next loop continues the clock one packet-time after this loop's end
            if loop_start_t is not None:
                rep.stream_s += last_t - loop_start_t
                stream_offset += (last_t - loop_start_t) + max(clock.rate, 0.0) * ppd
                clock = _Clock()
                clock.pcr_pid = rep.pcr_pid
            if not loop or (max_loops is not None and rep.loops >= max_loops):
                break
    finally:
        sock.close()
        rep.wall_s = time.monotonic() - t_wall0
        rep.errors = errors.to_dict()
    return rep


class UdpReceiver:
    """A bounded UDP receiver in a background thread: keeps datagrams until ``max_bytes`` or
    ``max_datagrams`` or ``idle_timeout`` seconds without data (after the first one) or
    ``timeout`` in total. Binds ``host:port`` (port 0 = any); joins ``group`` when given."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        group: str | None = None,
        max_bytes: int = 64 * 1024 * 1024,
        max_datagrams: int | None = None,
        timeout: float = 30.0,
        idle_timeout: float = 1.0,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind((group or host, port))
        if group:
            mreq = socket.inet_aton(group) + socket.inet_aton(
                host if host != "0.0.0.0" else "127.0.0.1"
            )
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.datagrams: list[bytes] = []
        self.arrivals: list[float] = []
        self.max_bytes = max_bytes
        self.max_datagrams = max_datagrams
        self.timeout = timeout
        self.idle_timeout = idle_timeout
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp-receiver", daemon=True)
        self.nbytes = 0

    def __enter__(self) -> UdpReceiver:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        t0 = time.monotonic()
        last = None
        while not self._stop.is_set():
            now = time.monotonic()
            if now - t0 > self.timeout or (last is not None and now - last > self.idle_timeout):
                break
            try:
                d = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            last = time.monotonic()
            self.datagrams.append(d)
            self.arrivals.append(last)
            self.nbytes += len(d)
            if self.nbytes >= self.max_bytes or (
                self.max_datagrams is not None and len(self.datagrams) >= self.max_datagrams
            ):
                break

    def wait(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.sock.close()

    def data(self) -> bytes:
        return b"".join(self.datagrams)


__all__ = [
    "PACKETS_PER_DATAGRAM",
    "PublishReport",
    "UdpReceiver",
    "UdpTarget",
    "open_sender",
    "parse_udp_url",
    "publish",
]
