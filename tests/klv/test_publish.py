"""UDP publishing on 127.0.0.1: datagram layout, byte-exact delivery, PCR pacing, loops."""

from __future__ import annotations

import threading

import pytest
from ts_helpers import synth

from gateway.errors import ValidationError
from gateway.klv.publish import UdpReceiver, parse_udp_url, publish
from gateway.klv.ts import PCR_CLOCK, TsDemuxer

pytestmark = pytest.mark.network


def _duration(data: bytes) -> float:
    dem = TsDemuxer(payload_pids=set()).feed_bytes(data)
    pcrs = [v for _o, _p, v in dem.pcrs]
    return (pcrs[-1] - pcrs[0]) / PCR_CLOCK


def test_parse_udp_url() -> None:
    t = parse_udp_url("udp://127.0.0.1:5000?ttl=3&pkt_size=376")
    assert (t.host, t.port, t.ttl, t.packets_per_datagram, t.multicast) == (
        "127.0.0.1",
        5000,
        3,
        2,
        False,
    )
    assert parse_udp_url("udp://239.1.2.3:5000").multicast
    for bad in (
        "tcp://1.2.3.4:5",
        "udp://1.2.3.4",
        "udp://1.2.3.4:5?pkt_size=100",
        "udp://1.2.3.4:5?ttl=300",
    ):
        with pytest.raises(ValidationError):
            parse_udp_url(bad)


def test_publish_paced_by_pcr_delivers_every_byte() -> None:
    path = synth("h264", frames=30)
    data = path.read_bytes()
    span = _duration(data)
    with UdpReceiver(timeout=10, idle_timeout=1.0) as rx:
        rep = publish(path, f"udp://127.0.0.1:{rx.port}", speed=2.0)
        rx.wait(5)
    assert rx.data() == data
    assert all(len(d) == 7 * 188 for d in rx.datagrams[:-1]) and len(rx.datagrams[-1]) % 188 == 0
    assert rep.datagrams == len(rx.datagrams) == -(-len(data) // (7 * 188))
    # paced at twice real time: the sending took about half the PCR span
    took = rx.arrivals[-1] - rx.arrivals[0]
    assert span / 2 * 0.8 <= took <= span / 2 * 1.5 + 0.1
    assert rep.stream_s == pytest.approx(span, abs=0.1)


def test_publish_unpaced_and_looped() -> None:
    path = synth("h264", frames=30)
    data = path.read_bytes()
    with UdpReceiver(timeout=10, idle_timeout=0.5) as rx:
        rep = publish(path, f"udp://127.0.0.1:{rx.port}", pace=False, loop=True, max_loops=3)
        rx.wait(5)
    assert rep.loops == 3 and rep.bytes == 3 * len(data)
    assert rx.data() == data * 3


def test_publish_can_be_stopped() -> None:
    path = synth("h264", frames=90)
    stop = threading.Event()
    with UdpReceiver(timeout=5, idle_timeout=2.0) as rx:
        timer = threading.Timer(0.3, stop.set)
        timer.start()
        rep = publish(path, f"udp://127.0.0.1:{rx.port}", loop=True, stop=stop)
        timer.cancel()
    assert 0 < rep.datagrams < 3 * 90
    assert rep.wall_s < 2.0


def test_multicast_ttl_socket_options() -> None:
    import socket

    from gateway.klv.publish import open_sender

    s = open_sender(parse_udp_url("udp://239.255.0.1:5999", ttl=4))
    try:
        assert s.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 4
    finally:
        s.close()
    s = open_sender(parse_udp_url("udp://127.0.0.1:5999", ttl=9))
    try:
        assert s.getsockopt(socket.IPPROTO_IP, socket.IP_TTL) == 9
    finally:
        s.close()


def test_publish_without_pcr_warns_and_sends_everything() -> None:
    from gateway.klv.ts import packetize, pat_section

    pkts, _ = packetize(0, b"\x00" + pat_section(1, 0, {1: 0x1000}), 0, stuff_psi=True)
    data = pkts * 20
    with UdpReceiver(timeout=5, idle_timeout=0.5) as rx:
        rep = publish(data, f"udp://127.0.0.1:{rx.port}")
        rx.wait(3)
    assert rx.data() == data
    assert any("no PCR" in w for w in rep.warnings)
