"""The UDP transport, with the VSM simulator as a real separate process on 127.0.0.1."""

from __future__ import annotations

import socket

import pytest

from gateway.dli_upload.protocol import ClientConfig, UploadClient
from gateway.dli_upload.transport import UdpEndpoint, open_socket, parse_udp_url, run_client
from gateway.errors import ValidationError

from ._pair import demo_plan, synthetic_plan
from ._proc import vsm_process


def test_parse_udp_url() -> None:
    assert parse_udp_url("udp://127.0.0.1:4586") == UdpEndpoint("127.0.0.1", 4586)
    assert parse_udp_url("127.0.0.1:9") == UdpEndpoint("127.0.0.1", 9)
    assert parse_udp_url("udp://239.1.2.3:5000").multicast
    assert parse_udp_url("udp://127.0.0.1:0", allow_port_zero=True).port == 0
    for bad in (
        "tcp://127.0.0.1:1",
        "udp://127.0.0.1",
        "udp://:5",
        "udp://h:99999",
        "udp://127.0.0.1:0",
    ):
        with pytest.raises(ValidationError):
            parse_udp_url(bad)


def test_upload_over_udp_to_a_separate_process() -> None:
    with vsm_process() as (url, _proc):
        client = UploadClient(demo_plan(), ClientConfig(rto=0.1, max_rto=0.5))
        res = run_client(client, parse_udp_url(url), timeout=20.0)
    assert res.ok and res.status == "verified", res.message
    assert res.stats.datagrams_received > 0 and res.stats.acks_received >= len(client.upload)


def test_lossy_process_link_with_restart() -> None:
    with vsm_process(
        "--loss",
        "0.2",
        "--dup",
        "0.05",
        "--reorder",
        "0.05",
        "--seed",
        "3",
        "--restart-after",
        "40",
    ) as (url, _p):
        client = UploadClient(
            synthetic_plan(300), ClientConfig(rto=0.05, min_rto=0.05, max_rto=0.3, max_retries=30)
        )
        res = run_client(client, parse_udp_url(url), timeout=30.0)
    # a resumed upload (verified) or a clear failure; never success on a partial mission
    if res.ok:
        assert res.status == "verified" and res.stats.reconnects >= 1
    else:
        assert res.status == "failed" and res.message


def test_custom_ids_are_honoured() -> None:
    with vsm_process("--vsm-id", "0x1B000077") as (url, _p):
        wrong = UploadClient(demo_plan(), ClientConfig(rto=0.05, max_retries=2, link_timeout=3.0))
        res = run_client(wrong, parse_udp_url(url), timeout=10.0)
        assert not res.ok  # the VSM ignores messages for another ID
        right = UploadClient(
            demo_plan(), ClientConfig(vsm_id=0x1B000077, cucs_id=0x1B2000AA, rto=0.1)
        )
        res = run_client(right, parse_udp_url(url), timeout=20.0)
        assert res.ok, res.message


def test_upload_through_a_multicast_group_on_loopback() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    group = f"udp://239.255.45.86:{port}"
    try:
        s = open_socket(group=UdpEndpoint("239.255.45.86", port))
        s.close()
    except ValidationError as exc:  # pragma: no cover - host without multicast
        pytest.skip(f"multicast unavailable: {exc}")
    from ._proc import vsm_process as _vp

    with _vp(timeout=20.0, listen=group) as (url, _p):
        assert url == group
        client = UploadClient(demo_plan(), ClientConfig(rto=0.1))
        res = run_client(client, parse_udp_url(url), timeout=15.0)
    assert res.ok and res.status == "verified", res.message


def test_vsm_sim_delay_holds_both_directions() -> None:
    """``vsm-sim --delay MS`` delays each direction: the first answer to our #1 comes no sooner
    than two delays after it was sent."""
    import time

    from gateway.dli_upload.codec import decode_datagram

    client = UploadClient(demo_plan(), ClientConfig(rto=5.0, max_rto=5.0))
    client.start(0.0)
    first = client.datagrams_to_send()
    assert [m.type for d in first for m in decode_datagram(d)][:1] == [1]
    with (
        vsm_process("--delay", "150") as (url, _proc),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s,
    ):
        s.bind(("127.0.0.1", 0))
        s.settimeout(5.0)
        t0 = time.monotonic()
        for d in first:
            s.sendto(d, parse_udp_url(url).address)
        data = s.recv(65535)
        waited = time.monotonic() - t0
    assert 2 in {m.type for m in decode_datagram(data, strict=False)}
    assert waited >= 0.29, waited


def test_faulty_link_delay_is_exact() -> None:
    from gateway.dli_upload.vsm import Faults, FaultyLink

    link = FaultyLink(Faults(delay=0.05))
    link.send(b"a", 1.0)
    assert link.next_deadline() == pytest.approx(1.05)
    assert link.ready(1.049) == []
    assert link.ready(1.05) == [b"a"]
