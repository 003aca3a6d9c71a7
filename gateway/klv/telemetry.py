"""DLI telemetry for KLV: time-ordered decoded state from a recording, a CSV or a live link.

The telemetry messages of seed Table B2-5.1 (L21661-21765) are #4000 Inertial States,
#3009 Air and Ground Relative States, #3002 Vehicle Operating States, #3 Vehicle ID and
#21101 EO/IR/Laser Operating State (legacy prefixes 0101, 0102, 0104, 0020, 0302). They are
decoded with the project's DLI codec (:mod:`gateway.dli_upload.codec`) and kept per message
type as samples ``(time, fields)``; :meth:`TelemetrySeries.at` gives the state at any time:

* numeric fields (``scaled``, ``float``, ``bam``) are interpolated linearly between the two
  samples around ``t``; BAM angles with the full -pi..pi range (heading, roll, azimuth,
  sensor roll, longitude) the short way round (unwrapped), so 179 deg -> -179 deg passes
  through 180; latitude and pitch (-pi/2..pi/2) linearly. Over a gap longer than
  ``max_gap_s`` (default 5 s) nothing is interpolated: the earlier sample holds.
* other fields (enumerations, bitmaps, text, IDs, plain integers) hold their latest value.
* before the first sample of a type the type is absent; after the last one the last sample
  holds (no extrapolation); :class:`TelemetryState` says how old each type's sample is.

Times are POSIX seconds. A sample's time is the message's own Time Stamp (field 1, "the time
the data ... was captured", seed L4384-4391; ms since 2000-01-01, seed L3555-3559) when it has
one (``clock="message"``), else the time it was recorded / received; ``clock="receipt"`` always
uses the latter.

Sources: :func:`read_mcap_telemetry` (the mission recorder's MCAP: raw DLI datagrams on
channels with message_encoding ``stanag4586-dli``, topics ``/dli/rx`` and ``/dli/tx``),
:class:`DliUdpListener` (live UDP), and the telemetry CSV of :mod:`gateway.klv.csv_source`
(ST 0601-level columns; see docs/klv_telemetry.md).
"""

from __future__ import annotations

import contextlib
import math
import os
import selectors
import socket
import threading
import time
from bisect import bisect_right
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from gateway.errors import DecodeError, GatewayError, ParseError, ValidationError

#: the DLI messages Table B2-5.1 draws on (seed L21661-21765; notes/dli.md §5)
#: plus #3000 Vehicle Configuration for 0100.06 Propulsion Fuel Capacity (seed L6765, tag 58)
TELEMETRY_TYPES: tuple[int, ...] = (4000, 3009, 3002, 3, 21101, 3000)
#: DLI time 0 = 2000-01-01T00:00:00Z (seed L3555-3559) in POSIX seconds
DLI_EPOCH_POSIX = 946_684_800.0
#: the 5-byte DLI time stamp (LSB 1 ms, seed L3555-3559) wraps after 2^40 ms (~34.8 years,
#: 2034-11-03T19:53:47.776Z)
DLI_TIME_PERIOD_S = 2**40 / 1000.0


def unwrap_dli_time(seconds: float, reference: float | None = None) -> float:
    """POSIX time of a decoded DLI time stamp (s since 2000, modulo 2^40 ms) in the roll-over
    period of ``reference`` (POSIX s: the recording's or the receipt time; None or before 2000:
    the system clock), or the period before when that puts the stamp more than half a period
    after the reference. Without this, a stamp after 2034-11-03 jumps back to 2000."""
    ref = reference if reference is not None and reference > DLI_EPOCH_POSIX else time.time()
    base = DLI_EPOCH_POSIX + float(seconds) % DLI_TIME_PERIOD_S
    k = math.floor((ref - DLI_EPOCH_POSIX) / DLI_TIME_PERIOD_S)
    t = base + k * DLI_TIME_PERIOD_S
    if k > 0 and t > ref + DLI_TIME_PERIOD_S / 2:
        t -= DLI_TIME_PERIOD_S
    return t


#: MCAP layout of the mission recorder (gateway/dli_upload/recorder.py)
DLI_MESSAGE_ENCODING = "stanag4586-dli"
DLI_TOPICS = ("/dli/rx", "/dli/tx")

_TWO_PI = 2.0 * math.pi


def _modes(msg_type: int) -> dict[str, str]:
    """Per field key: "lin" (interpolate), "ang" (interpolate the short way round), "step"."""
    from gateway.dli_upload.database import load_database

    out: dict[str, str] = {}
    d = load_database().get(msg_type)
    if d is None:
        return out
    for f in d.fields:
        if f.kind in ("scaled", "float"):
            out[f.key] = "lin"
        elif f.kind == "bam":
            span = (f.max or 0.0) - (f.min or 0.0)
            out[f.key] = "ang" if span > math.pi + 1e-6 else "lin"
        elif f.kind == "time":
            out[f.key] = "skip"
        else:
            out[f.key] = "step"
    return out


_MODES: dict[int, dict[str, str]] = {}


def field_modes(msg_type: int) -> dict[str, str]:
    m = _MODES.get(msg_type)
    if m is None:
        m = _MODES[msg_type] = _modes(msg_type)
    return m


@dataclass(slots=True)
class TelemetryState:
    """The telemetry at one time: per message type, its fields (engineering units of the DLI
    codec: radians, metres, m/s, K, %...) and how old the sample behind them is (s)."""

    time: float
    messages: dict[int, dict[str, Any]] = field(default_factory=dict)
    ages: dict[int, float] = field(default_factory=dict)

    def get(self, msg_type: int, key: str, default: Any = None) -> Any:
        m = self.messages.get(msg_type)
        if m is None:
            return default
        v = m.get(key)
        return default if v is None else v


class _Track:
    __slots__ = ("modes", "samples", "times")

    def __init__(self, msg_type: int) -> None:
        self.times: list[float] = []
        self.samples: list[dict[str, Any]] = []
        self.modes = field_modes(msg_type)

    def add(self, t: float, fields: dict[str, Any], max_samples: int | None) -> None:
        if not self.times or t >= self.times[-1]:
            self.times.append(t)
            self.samples.append(fields)
        else:
            i = bisect_right(self.times, t)
            self.times.insert(i, t)
            self.samples.insert(i, fields)
        if max_samples is not None and len(self.times) > max_samples:
            drop = len(self.times) - max_samples
            del self.times[:drop]
            del self.samples[:drop]

    def at(self, t: float, max_gap: float) -> tuple[dict[str, Any], float] | None:
        times = self.times
        # 1 us of slack: a frame time computed as start + n / fps that lands on a sample's
        # (ms-resolution) time within float rounding takes that sample, not the one before
        i = bisect_right(times, t + 1e-6) - 1
        if i < 0:
            return None
        a = self.samples[i]
        age = max(t - times[i], 0.0)
        if i + 1 >= len(times) or t <= times[i] or times[i + 1] - times[i] > max_gap:
            return dict(a), age
        b = self.samples[i + 1]
        w = (t - times[i]) / (times[i + 1] - times[i])
        out: dict[str, Any] = {}
        modes = self.modes
        for k, va in a.items():
            mode = modes.get(k, "step")
            vb = b.get(k)
            if mode == "step" or vb is None or va is None or mode == "skip":
                out[k] = va
            elif mode == "lin":
                out[k] = va + (vb - va) * w
            else:  # "ang": the short way round, back into -pi..pi
                d = (vb - va + math.pi) % _TWO_PI - math.pi
                v = va + d * w
                out[k] = (v + math.pi) % _TWO_PI - math.pi
        return out, age


class TelemetrySeries:
    """Decoded DLI telemetry by message type, in time order (thread-safe for one writer)."""

    def __init__(
        self,
        *,
        types: Iterable[int] = TELEMETRY_TYPES,
        max_gap_s: float = 5.0,
        max_samples: int | None = None,
        source: str | None = None,
    ) -> None:
        self.types = frozenset(types)
        self.max_gap_s = float(max_gap_s)
        self.max_samples = max_samples
        self.source = source
        self._tracks: dict[int, _Track] = {}
        self._lock = threading.Lock()
        #: counts the samples added: unchanged, the series reads as it did (nothing came)
        self.version = 0
        self.stats: dict[str, Any] = {
            "datagrams": 0,
            "bad_datagrams": 0,
            "messages": 0,
            "bad_messages": 0,
            "ignored_messages": 0,
            "by_type": {},
            "errors": [],
        }

    # ------------------------------------------------------------------ filling
    def add(self, msg_type: int, t: float, fields: Mapping[str, Any]) -> None:
        """One decoded message's fields at POSIX time ``t``."""
        with self._lock:
            tr = self._tracks.get(msg_type)
            if tr is None:
                tr = self._tracks[msg_type] = _Track(msg_type)
            tr.add(float(t), dict(fields), self.max_samples)
            self.version += 1
            bt = self.stats["by_type"]
            bt[msg_type] = bt.get(msg_type, 0) + 1

    def _error(self, text: str) -> None:
        errs = self.stats["errors"]
        if len(errs) < 20:
            errs.append(text)

    def add_datagram(
        self, data: bytes, received: float, *, clock: str = "message", where: str = ""
    ) -> int:
        """Decode one DLI datagram (lenient: a bad message is counted, the others kept) and add
        its telemetry messages; returns how many were added. Framing damage is counted."""
        from gateway.dli_upload.codec import decode_datagram

        self.stats["datagrams"] += 1
        try:
            msgs = decode_datagram(data, strict=False)
        except GatewayError as exc:
            self.stats["bad_datagrams"] += 1
            self._error(f"{where}{exc}")
            return 0
        n = 0
        for m in msgs:
            self.stats["messages"] += 1
            if m.error is not None:
                self.stats["bad_messages"] += 1
                self._error(f"{where}#{m.type}: {m.error}")
                continue
            if m.type not in self.types:
                self.stats["ignored_messages"] += 1
                continue
            t = received
            ts = m.fields.get("time_stamp")
            if clock == "message" and ts is not None:
                t = unwrap_dli_time(float(ts), received)
            self.add(m.type, t, m.fields)
            n += 1
        return n

    # ------------------------------------------------------------------ reading
    def at(self, t: float) -> TelemetryState:
        st = TelemetryState(float(t))
        with self._lock:
            for mt, tr in self._tracks.items():
                r = tr.at(t, self.max_gap_s)
                if r is not None:
                    st.messages[mt], st.ages[mt] = r
        return st

    def latest(self) -> TelemetryState:
        """The state at the newest sample of any type."""
        end = self.end
        return self.at(end if end is not None else 0.0)

    @property
    def start(self) -> float | None:
        """Time of the first #4000 sample (the platform's position), else of any sample."""
        with self._lock:
            if 4000 in self._tracks and self._tracks[4000].times:
                return self._tracks[4000].times[0]
            firsts = [tr.times[0] for tr in self._tracks.values() if tr.times]
        return min(firsts) if firsts else None

    @property
    def end(self) -> float | None:
        with self._lock:
            lasts = [tr.times[-1] for tr in self._tracks.values() if tr.times]
        return max(lasts) if lasts else None

    def last_time(self, msg_type: int) -> float | None:
        with self._lock:
            tr = self._tracks.get(msg_type)
            return tr.times[-1] if tr and tr.times else None

    def times(self, msg_type: int) -> list[float]:
        with self._lock:
            tr = self._tracks.get(msg_type)
            return list(tr.times) if tr else []

    def samples(self, msg_type: int) -> list[tuple[float, dict[str, Any]]]:
        with self._lock:
            tr = self._tracks.get(msg_type)
            return list(zip(tr.times, tr.samples, strict=True)) if tr else []

    def __len__(self) -> int:
        with self._lock:
            return sum(len(tr.times) for tr in self._tracks.values())

    def summary(self) -> dict[str, Any]:
        s = dict(self.stats)
        s["by_type"] = {str(k): v for k, v in sorted(self.stats["by_type"].items())}
        s["start"] = self.start
        s["end"] = self.end
        s["source"] = self.source
        return s


# ----------------------------------------------------------------------------- MCAP


def iter_mcap_datagrams(path: str | os.PathLike[str]) -> Iterator[tuple[int, str, bytes]]:
    """``(log_time_ns, topic, datagram)`` of every raw DLI datagram of a recording (channels
    with message_encoding ``stanag4586-dli``), in log-time order."""
    src = os.fspath(path)
    if not os.path.isfile(src):
        raise ValidationError(
            "no such file", source=src, field="--telemetry", expected="an MCAP file", got=src
        )
    with open(src, "rb") as f:
        magic = f.read(8)
        if magic[:5] != b"\x89MCAP":
            raise ParseError(
                "not an MCAP file",
                source=src,
                offset=0,
                rule="MCAP magic 0x89 'MCAP' at byte 0",
                expected="89 4d 43 41 50",
                got=magic[:5].hex(" "),
            )
        f.seek(0)
        for _schema, channel, message in _mcap_messages(f, src):
            if channel.message_encoding != DLI_MESSAGE_ENCODING:
                continue
            yield message.log_time, channel.topic, bytes(message.data)


def _mcap_messages(f: Any, src: str) -> Iterator[Any]:
    """The mcap reader's messages in log-time order; whatever the reader raises on damaged
    input (its McapError, and struct / zstd / lz4 errors from inside it) is a ParseError. Only
    the reader's own calls are inside the try: the gateway's code is not."""
    from mcap.reader import make_reader

    try:
        it = iter(make_reader(f).iter_messages(log_time_order=True))
    except Exception as exc:  # the third-party reader on untrusted bytes
        raise _mcap_damaged(exc, src, f) from None
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except Exception as exc:  # the third-party reader on untrusted bytes
            raise _mcap_damaged(exc, src, f) from None
        yield item


def _mcap_damaged(exc: Exception, src: str, f: Any) -> ParseError:
    from mcap.exceptions import McapError

    what = str(exc) if isinstance(exc, McapError) else f"{type(exc).__name__}: {exc}"
    return ParseError(
        f"damaged MCAP recording: {what}", source=src, offset=f.tell(), rule="MCAP format"
    )


def read_mcap_telemetry(
    path: str | os.PathLike[str],
    *,
    types: Iterable[int] = TELEMETRY_TYPES,
    clock: str = "message",
    topics: Iterable[str] | None = None,
    max_gap_s: float = 5.0,
) -> TelemetrySeries:
    """The DLI telemetry of an MCAP recording (raw datagrams; any direction unless ``topics``),
    decoded and time-ordered. Datagrams that do not decode are counted in ``stats``."""
    if clock not in ("message", "receipt"):
        raise ValidationError("clock must be 'message' or 'receipt'", field="clock", got=clock)
    want = set(topics) if topics is not None else None
    src = os.fspath(path)
    series = TelemetrySeries(types=types, max_gap_s=max_gap_s, source=src)
    for log_ns, topic, data in iter_mcap_datagrams(src):
        if want is not None and topic not in want:
            continue
        series.add_datagram(data, log_ns / 1e9, clock=clock, where=f"{src}@{log_ns}: ")
    if not len(series):
        raise ValidationError(
            "no DLI telemetry in the recording",
            source=src,
            field="--telemetry",
            rule="Table B2-5.1 telemetry: #4000, #3009, #3002, #3, #21101 on stanag4586-dli channels",
            expected="at least one telemetry message",
            got=f"{series.stats['datagrams']} DLI datagrams, {series.stats['messages']} messages",
        )
    return series


def write_dli_mcap(path: str | os.PathLike[str], records: Iterable[tuple[int, str, bytes]]) -> int:
    """Write ``(log_time_ns, direction "tx"|"rx", datagram)`` records as an MCAP in the mission
    recorder's layout (raw datagrams on ``/dli/tx`` and ``/dli/rx``, message_encoding
    ``stanag4586-dli``). For tests and tools; returns the number of records."""
    from mcap.writer import Writer

    n = 0
    with open(os.fspath(path), "wb") as f:
        w = Writer(f)
        w.start(profile="", library="stanag4586-gateway klv")
        chans: dict[str, int] = {}
        for log_ns, direction, data in records:
            topic = direction if direction.startswith("/") else f"/dli/{direction}"
            ch = chans.get(topic)
            if ch is None:
                ch = chans[topic] = w.register_channel(
                    topic=topic, message_encoding=DLI_MESSAGE_ENCODING, schema_id=0
                )
            w.add_message(
                channel_id=ch, log_time=int(log_ns), publish_time=int(log_ns), data=bytes(data)
            )
            n += 1
        w.finish()
    return n


# ----------------------------------------------------------------------------- live UDP


def parse_listen_url(url: str) -> tuple[str, int, str | None]:
    """``udp://HOST:PORT`` -> (bind host, port, multicast group or None)."""
    import ipaddress
    from urllib.parse import urlparse

    u = urlparse(url)
    if u.scheme != "udp" or not u.hostname or u.port is None:
        raise ValidationError(
            "not a udp://HOST:PORT URL",
            field="--telemetry",
            rule="udp://HOST:PORT (a multicast group is joined)",
            expected="udp://HOST:PORT",
            got=url,
        )
    try:
        mc = ipaddress.ip_address(u.hostname).is_multicast
    except ValueError:
        mc = False
    if mc:
        return "0.0.0.0", u.port, u.hostname
    return u.hostname, u.port, None


class DliUdpListener:
    """Receives DLI datagrams on UDP in a background thread and adds their telemetry to
    ``series`` (a bounded one unless given). ``clock="receipt"`` (default for live use) stamps
    each sample with its arrival time, which is what a live packet at "now" needs.

    :meth:`start` gives the listener a thread of its own; several listeners can share one
    instead (:class:`ListenerGroup`)."""

    def __init__(
        self,
        url: str,
        *,
        series: TelemetrySeries | None = None,
        clock: str = "receipt",
        max_samples: int = 2000,
    ) -> None:
        host, port, group = parse_listen_url(url)
        self.series = series or TelemetrySeries(max_samples=max_samples, source=url)
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((group or host, port))
        except OSError as exc:
            self.sock.close()
            raise ValidationError(
                f"cannot listen on {url}: {exc}", field="--telemetry", got=url
            ) from None
        if group:
            mreq = socket.inet_aton(group) + socket.inet_aton("0.0.0.0")
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        # the receiving thread blocks in a selector on the socket (see ListenerGroup)
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.last_arrival: float | None = None
        self._group: ListenerGroup | None = None
        self._closed = False

    @property
    def _thread(self) -> threading.Thread | None:
        """The thread receiving for this listener (None before it is started)."""
        return self._group._thread if self._group is not None else None

    def start(self) -> DliUdpListener:
        ListenerGroup([self]).start()
        return self

    def __enter__(self) -> DliUdpListener:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _take(self, data: bytes, addr: Any) -> None:
        """One datagram from ``addr``, as it arrives (on the receiving thread)."""
        now = time.time()
        self.last_arrival = now
        try:
            self.series.add_datagram(data, now, clock=self.clock)
        except DecodeError:  # pragma: no cover - add_datagram counts these itself
            self.series.stats["bad_datagrams"] += 1

    def stop(self) -> None:
        """Stop receiving (at once: the thread's wait ends; a group's thread ends with its last
        listener) and close the socket; a second call does nothing."""
        if self._closed:
            return
        self._closed = True
        if self._group is not None:
            self._group.discard(self)
        self.sock.close()


class ListenerGroup:
    """One thread receiving for several :class:`DliUdpListener` (one vehicle each): it blocks
    in one selector (epoll: no descriptor limit) on all their sockets and on a wake-up pair,
    so datagrams that come together are taken in one wake-up, and N vehicles need one thread
    instead of N. An idle group sleeps; its thread ends when its last listener stops."""

    def __init__(self, listeners: Iterable[DliUdpListener]) -> None:
        self._members = list(listeners)
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = socket.socketpair()
        self._selector = selectors.DefaultSelector()
        for li in self._members:
            if li._group is not None:
                raise ValueError("a listener is received by one group only")
            li._group = self
            self._selector.register(li.sock, selectors.EVENT_READ, li)
        self._selector.register(self._wake_r, selectors.EVENT_READ, None)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dli-listener", daemon=True)

    def start(self) -> ListenerGroup:
        self._thread.start()
        return self

    def _run(self) -> None:
        sel = self._selector
        while not self._stop.is_set():
            try:
                ready = sel.select()
            except (OSError, ValueError):  # closed under us
                return
            for key, _ in ready:
                li = key.data
                if li is None:  # the wake-up pair: stop
                    return
                try:
                    data, addr = li.sock.recvfrom(65536)
                except BlockingIOError:  # readable, then dropped (a bad checksum): wait again
                    continue
                except OSError:  # this socket failed (closed under us): the others go on
                    if self._forget(li):
                        return
                    continue
                li._take(data, addr)

    def _forget(self, li: DliUdpListener) -> bool:
        """Take ``li`` out of the selector; True when no listener is left."""
        with self._lock:
            if li in self._members:
                self._members.remove(li)
                with contextlib.suppress(KeyError, ValueError, OSError):
                    self._selector.unregister(li.sock)
            return not self._members

    def discard(self, li: DliUdpListener) -> None:
        """``li`` stops being received; with the last one, the thread ends (at once)."""
        if self._forget(li):
            self.stop()

    def stop(self) -> None:
        """End the thread and close the selector; a second call does nothing."""
        if self._stop.is_set():
            return
        self._stop.set()
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        self._selector.close()
        self._wake_r.close()
        self._wake_w.close()


# ----------------------------------------------------------------------------- synthetic


def synthetic_flight(
    duration_s: float,
    *,
    start: float = 1_797_163_200.0,  # 2026-12-13T12:00:00Z
    rate_hz: float = 10.0,
    target_lat: float = 50.85,
    target_lon: float = 4.35,
    radius_m: float = 1500.0,
    alt_m: float = 1200.0,
    speed_mps: float = 35.0,
    mission_id: str = "DEMO01",
    call_sign: str = "GW4586",
) -> list[tuple[float, list[Any]]]:
    """DLI telemetry of an aircraft orbiting a point clockwise with a stabilised sensor on the
    point (terrain at the ellipsoid): ``(posix_time, [DliMessage...])`` every 1/``rate_hz`` s with
    #4000 and #21101, #3009 and #3002 every 5th sample, #3 every 10th. A stand-in for the VSM
    simulator in tests and tools; every field goes through the real DLI encoder."""
    import numpy as np

    from gateway.dli_upload.codec import DliMessage

    from .frame_geometry import euler_321

    pitch_deg = 2.0
    out: list[tuple[float, list[Any]]] = []
    n = max(int(duration_s * rate_hz) + 1, 1)
    m_lat = 111_320.0
    m_lon = 111_320.0 * math.cos(math.radians(target_lat))
    omega = speed_mps / radius_m
    bank = math.atan(speed_mps**2 / (9.80665 * radius_m))
    for i in range(n):
        t = start + i / rate_hz
        dts = t - DLI_EPOCH_POSIX
        ang = -omega * (i / rate_hz)  # clockwise seen from above
        e, no = radius_m * math.cos(ang), radius_m * math.sin(ang)
        lat = target_lat + no / m_lat
        lon = target_lon + e / m_lon
        ve, vn = math.sin(ang), -math.cos(ang)  # clockwise tangent
        psi = math.atan2(ve, vn)
        # a stabilised gimbal on the target: the NED line of sight in body axes
        los = np.array([-no, -e, alt_m])
        body = euler_321(math.degrees(psi), pitch_deg, math.degrees(bank)).T @ los
        rel_az = math.atan2(body[1], body[0])
        rel_el = -math.atan2(body[2], math.hypot(body[0], body[1]))
        msgs = [
            DliMessage(
                4000,
                {
                    "time_stamp": dts,
                    "latitude": math.radians(lat),
                    "longitude": math.radians(lon),
                    "altitude": alt_m,
                    "altitude_type": 3,
                    "u_speed": vn * speed_mps,
                    "v_speed": ve * speed_mps,
                    "w_speed": 0.0,
                    "phi": bank,
                    "theta": math.radians(pitch_deg),
                    "psi": psi,
                    "magnetic_variation": math.radians(1.5),
                },
            ),
            DliMessage(
                21101,
                {
                    "time_stamp": dts,
                    "image_output_state": 1,
                    "actual_centreline_elevation_angle": rel_el,
                    "actual_vertical_field_of_view": math.radians(12.0),
                    "actual_centreline_azimuth_angle": rel_az,
                    "actual_horizontal_field_of_view": math.radians(16.0),
                    "actual_sensor_rotation_angle": 0.0,
                    "image_position": 0,
                    "laser_designator_code": 1688,
                },
            ),
        ]
        if i % 5 == 0:
            msgs.append(
                DliMessage(
                    3009,
                    {
                        "time_stamp": dts,
                        "angle_of_attack": math.radians(3.0),
                        "angle_of_sideslip": math.radians(-0.5),
                        "true_airspeed": speed_mps + 1.0,
                        "indicated_airspeed": speed_mps - 2.0,
                        "outside_air_temp": 280.15,
                        "u_wind": -4.0,
                        "v_wind": -3.0,
                        "pressure_altitude": alt_m - 20.0,
                        "u_ground": vn * speed_mps,
                        "v_ground": ve * speed_mps,
                    },
                )
            )
            msgs.append(
                DliMessage(
                    3002,
                    {"time_stamp": dts, "current_propulsion_energy_level": 80.0 - 0.01 * i},
                )
            )
        if i % 10 == 0:
            msgs.append(
                DliMessage(
                    3,
                    {
                        "time_stamp": dts,
                        "vsm_id": 0x1B600001,
                        "vehicle_type": 14,
                        "vehicle_subtype": 2,
                        "owning_country_code": 27,
                        "tail_number": "GW-4586",
                        "mission_id": mission_id,
                        "atc_call_sign": call_sign,
                    },
                )
            )
        out.append((t, msgs))
    return out


def synthetic_datagrams(flight: list[tuple[float, list[Any]]]) -> list[tuple[float, bytes]]:
    """One DLI datagram per sample of :func:`synthetic_flight` (real encoder)."""
    from gateway.dli_upload.codec import encode_datagram

    return [(t, encode_datagram(msgs)) for t, msgs in flight]


__all__ = [
    "DLI_EPOCH_POSIX",
    "DLI_MESSAGE_ENCODING",
    "DLI_TIME_PERIOD_S",
    "DLI_TOPICS",
    "TELEMETRY_TYPES",
    "DliUdpListener",
    "ListenerGroup",
    "TelemetrySeries",
    "TelemetryState",
    "field_modes",
    "iter_mcap_datagrams",
    "parse_listen_url",
    "read_mcap_telemetry",
    "synthetic_datagrams",
    "synthetic_flight",
    "unwrap_dli_time",
    "write_dli_mcap",
]
