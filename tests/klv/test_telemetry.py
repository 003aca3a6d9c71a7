"""DLI telemetry sources: interpolation, MCAP recordings (the recorder's layout), the UDP
listener, and the whole path recording -> packets -> video -> PyAV / klvdata."""

from __future__ import annotations

import math
import os
import socket
import time

import numpy as np
import pytest

from gateway.dli_upload.codec import DliMessage, encode_datagram
from gateway.errors import ParseError, ValidationError
from gateway.klv.dli_mapping import DliPacketSource, MappingOptions, packet_items
from gateway.klv.st0601 import decode_packet
from gateway.klv.telemetry import (
    DLI_EPOCH_POSIX,
    DliUdpListener,
    ListenerGroup,
    TelemetrySeries,
    iter_mcap_datagrams,
    read_mcap_telemetry,
    synthetic_datagrams,
    synthetic_flight,
    write_dli_mcap,
)

T0 = 1_797_163_200.0


# ----------------------------------------------------------------------------- interpolation


def test_angles_interpolate_the_short_way_and_positions_linearly():
    s = TelemetrySeries()
    s.add(
        4000,
        T0,
        {
            "psi": math.radians(179),
            "latitude": 0.5,
            "longitude": math.radians(179.9),
            "altitude_type": 3,
            "altitude": 100.0,
        },
    )
    s.add(
        4000,
        T0 + 1,
        {
            "psi": math.radians(-179),
            "latitude": 0.6,
            "longitude": math.radians(-179.9),
            "altitude_type": 2,
            "altitude": 200.0,
        },
    )
    m = s.at(T0 + 0.5).messages[4000]
    assert abs(abs(m["psi"]) - math.pi) < 1e-9  # through 180, not through 0
    assert m["latitude"] == pytest.approx(0.55)
    assert abs(abs(m["longitude"]) - math.pi) < 1e-9  # across the antimeridian
    assert m["altitude"] == pytest.approx(150.0)
    assert m["altitude_type"] == 3  # enumerations hold
    q = s.at(T0 + 0.25).messages[4000]
    assert math.degrees(q["psi"]) == pytest.approx(179.5)


def test_before_after_and_gaps():
    s = TelemetrySeries(max_gap_s=2.0)
    s.add(4000, T0, {"psi": 0.0})
    s.add(4000, T0 + 10, {"psi": 1.0})
    assert 4000 not in s.at(T0 - 1).messages
    st = s.at(T0 + 5)  # gap of 10 s > 2 s: hold
    assert st.messages[4000]["psi"] == 0.0 and st.ages[4000] == pytest.approx(5.0)
    st = s.at(T0 + 12)  # after the end: hold the last, no extrapolation
    assert st.messages[4000]["psi"] == 1.0 and st.ages[4000] == pytest.approx(2.0)


def test_out_of_order_samples_are_sorted_and_bounded():
    s = TelemetrySeries(max_samples=3)
    for t in (3, 1, 2, 5, 4):
        s.add(4000, T0 + t, {"psi": float(t)})
    assert s.times(4000) == [T0 + 3, T0 + 4, T0 + 5]
    assert s.start == T0 + 3 and s.end == T0 + 5 and s.last_time(4000) == T0 + 5


def test_message_time_stamp_or_receipt_time():
    dg = encode_datagram([DliMessage(4000, {"time_stamp": T0 - DLI_EPOCH_POSIX, "psi": 0.1})])
    a = TelemetrySeries()
    a.add_datagram(dg, T0 + 7.0)
    assert a.times(4000) == [pytest.approx(T0)]
    b = TelemetrySeries()
    b.add_datagram(dg, T0 + 7.0, clock="receipt")
    assert b.times(4000) == [T0 + 7.0]


def test_bad_datagrams_and_other_messages_are_counted():
    s = TelemetrySeries()
    s.add_datagram(b"\x00\x01garbage", T0)
    good = encode_datagram([DliMessage(4000, {"psi": 0.1}), DliMessage(17000, {})])
    s.add_datagram(good, T0)
    broken = bytearray(encode_datagram([DliMessage(4000, {"psi": 0.1})]))
    broken[16:19] = b"\xff\xff\xff"  # presence vector bits past the last field
    s.add_datagram(bytes(broken), T0)
    st = s.stats
    assert st["datagrams"] == 3 and st["bad_datagrams"] == 1
    assert st["bad_messages"] == 1 and st["ignored_messages"] == 1
    assert s.stats["by_type"] == {4000: 1}
    assert st["errors"]


# ----------------------------------------------------------------------------- MCAP


def _recording(tmp_path, seconds=6.0, rate=10.0, **kw):
    flight = synthetic_flight(seconds, start=T0, rate_hz=rate, **kw)
    dgs = synthetic_datagrams(flight)
    path = tmp_path / "flight.mcap"
    recs = []
    for i, (t, d) in enumerate(dgs):
        recs.append((int(t * 1e9) + 250_000_000, "rx", d))  # logged 0.25 s after capture
        if i % 10 == 0:  # a command going the other way, ignored
            recs.append((int(t * 1e9), "tx", encode_datagram([DliMessage(17000, {})])))
    write_dli_mcap(path, recs)
    return path, flight


def test_mcap_round_trip(tmp_path):
    path, flight = _recording(tmp_path)
    raw = list(iter_mcap_datagrams(path))
    assert {t for _l, t, _d in raw} == {"/dli/rx", "/dli/tx"}
    s = read_mcap_telemetry(path)
    assert s.stats["by_type"] == {4000: 61, 21101: 61, 3009: 13, 3002: 13, 3: 7}
    assert s.stats["ignored_messages"] == 7
    assert s.start == pytest.approx(T0)  # the messages' own time stamps
    # values come back within the DLI quantisation
    t, msgs = flight[17]
    got = s.at(t).messages[4000]
    assert got["latitude"] == pytest.approx(msgs[0].fields["latitude"], abs=2e-9)
    assert got["psi"] == pytest.approx(msgs[0].fields["psi"], abs=1e-4)
    r = read_mcap_telemetry(path, clock="receipt")
    assert r.start == pytest.approx(T0 + 0.25)
    with pytest.raises(ValidationError):
        read_mcap_telemetry(path, topics=["/dli/tx"])


def test_mcap_bad_inputs(tmp_path):
    with pytest.raises(ValidationError):
        read_mcap_telemetry(tmp_path / "missing.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(ParseError) as ei:
        read_mcap_telemetry(bad)
    assert ei.value.offset == 0
    empty = tmp_path / "empty.mcap"
    write_dli_mcap(empty, [])
    with pytest.raises(ValidationError):
        read_mcap_telemetry(empty)
    path, _ = _recording(tmp_path, seconds=1.0)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    try:
        s = read_mcap_telemetry(cut)
    except (ParseError, ValidationError):
        pass  # a truncated recording is reported as such ...
    else:
        assert len(s) > 0  # ... or read up to the damage


def test_mcap_with_damaged_datagrams(tmp_path):
    flight = synthetic_flight(2.0, start=T0)
    recs = [(int(t * 1e9), "rx", d) for t, d in synthetic_datagrams(flight)]
    recs.insert(3, (recs[3][0], "rx", b"\x12\x34"))
    recs.insert(5, (recs[5][0], "rx", recs[5][2][:-3]))
    path = tmp_path / "d.mcap"
    write_dli_mcap(path, recs)
    s = read_mcap_telemetry(path)
    assert s.stats["bad_datagrams"] + s.stats["bad_messages"] >= 2
    assert s.stats["by_type"][4000] == len(flight)


# ----------------------------------------------------------------------------- the whole path


def _frame_times(n, fps, t0):
    return [t0 + i / fps for i in range(n)]


def test_recording_to_video_read_back_by_pyav_and_klvdata(tmp_path):
    av = pytest.importorskip("av")
    from gateway.klv.st1402 import insert_klv
    from gateway.klv.synth import synth_video

    path, _flight = _recording(tmp_path, seconds=5.0)
    series = read_mcap_telemetry(path)
    video = tmp_path / "v.ts"
    frames = 120
    synth_video(video, frames=frames, width=64, height=48, fps=30)
    out = tmp_path / "klv.ts"
    source = DliPacketSource(series, options=MappingOptions(mission_id="X", geoid_offset_m=0.0))
    rep = insert_klv(video, out, source, mode="sync")
    assert rep.klv_packets == frames
    times = source.frame_times
    assert times == pytest.approx(_frame_times(frames, 30, series.start))

    with av.open(str(out)) as c:
        kinds = [s.type for s in c.streams]
        assert "data" in kinds and "video" in kinds
        payloads, vid = [], 0
        for p in c.demux():
            if p.size == 0:
                continue
            if p.stream.type == "data":
                payloads.append(bytes(p))
            elif p.stream.type == "video":
                vid += 1
    assert vid == frames and len(payloads) == frames

    klvdata = pytest.importorskip("klvdata")
    for i in (0, 37, 119):
        expected = packet_items(
            series.at(times[i]), MappingOptions(mission_id="X", geoid_offset_m=0.0)
        )
        ours = decode_packet(payloads[i]).values
        assert ours[2] == expected[2] == round(times[i] * 1e6)
        for tag, tol in (
            (13, 1e-6),
            (14, 1e-6),
            (5, 0.006),
            (18, 1e-6),
            (19, 1e-6),
            (23, 1e-6),
            (24, 1e-6),
            (21, 2.0),
        ):
            assert ours[tag] == pytest.approx(expected[tag], abs=tol), (i, tag)
        assert ours[59] == "GW4586" and ours[3] == "DEMO01"
        # the frame centre is on the orbit's centre (stabilised sensor)
        assert ours[23] == pytest.approx(50.85, abs=1e-4)
        assert ours[24] == pytest.approx(4.35, abs=1e-4)
        meta = {
            int(k): v for k, v in next(klvdata.StreamParser(payloads[i])).MetadataList().items()
        }
        assert float(meta[13][3]) == pytest.approx(ours[13], abs=1e-6)
        assert float(meta[14][3]) == pytest.approx(ours[14], abs=1e-6)
        assert float(meta[23][3]) == pytest.approx(ours[23], abs=1e-6)
    # positions move between frames (interpolated, not held at the 10 Hz samples)
    lats = [decode_packet(p).values[13] for p in payloads[:4]]
    assert len(set(np.round(lats, 8))) == 4


def test_cli_insert_with_mcap_telemetry(tmp_path, capsys):
    from gateway.cli import main
    from gateway.klv.synth import synth_video

    path, _ = _recording(tmp_path, seconds=3.0)
    video = tmp_path / "v.ts"
    synth_video(video, frames=60, width=64, height=48, fps=30)
    out = tmp_path / "o.ts"
    rc = main(
        [
            "klv",
            "insert",
            str(video),
            "--telemetry",
            str(path),
            "-o",
            str(out),
            "--classification",
            "NATO RESTRICTED",
        ]
    )
    assert rc == 0
    assert main(["klv", "check", str(out)]) == 0
    from gateway.klv.st1402 import read_klv

    units = read_klv(str(out)).units
    assert len(units) == 60
    p = decode_packet(units[10].data)
    assert p.values[48].classification.name == "RESTRICTED"
    assert p.values[59] == "GW4586"
    capsys.readouterr()


def test_csv_source_gets_geometry(tmp_path):
    from gateway.klv.dli_mapping import telemetry_packet_source

    csv = tmp_path / "t.csv"
    csv.write_text(
        "time,lat,lon,alt,heading,pitch,roll,sensor_az,sensor_el,hfov,vfov\n"
        f"{T0},45.0,7.0,1000,0,0,0,0,-90,20,15\n"
        f"{T0 + 1},45.001,7.0,1000,0,0,0,0,-90,20,15\n"
    )
    src, info = telemetry_packet_source(csv, options=MappingOptions(geoid_offset_m=0.0))
    assert info["source"] == str(csv)
    v = decode_packet(src(0, 900)).values
    assert v[23] == pytest.approx(45.0, abs=1e-6) and v[21] == pytest.approx(1000.0, abs=1)
    v = decode_packet(src(1, 900 + 45000)).values  # 0.5 s later
    assert v[23] == pytest.approx(45.0005, abs=1e-6)
    with pytest.raises(ValidationError):
        telemetry_packet_source(tmp_path / "t.txt")


# ----------------------------------------------------------------------------- live UDP


def test_udp_listener_receives_telemetry():
    with DliUdpListener("udp://127.0.0.1:0") as li:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            for _t, d in synthetic_datagrams(synthetic_flight(0.5, start=T0)):
                tx.sendto(d, ("127.0.0.1", li.port))
            tx.sendto(b"junk", ("127.0.0.1", li.port))
            deadline = time.monotonic() + 5
            while li.series.stats["datagrams"] < 7 and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            tx.close()
    s = li.series
    assert s.stats["by_type"][4000] == 6
    assert s.stats["bad_datagrams"] == 1
    now = time.time()
    assert abs(s.last_time(4000) - now) < 5  # receipt clock
    with pytest.raises(ValidationError):
        DliUdpListener("http://127.0.0.1:1")


# ----------------------------------------------------------------------------- fuzz

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from gateway.errors import GatewayError  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=600))
def test_any_datagram_is_counted_never_raises(data):
    s = TelemetrySeries()
    s.add_datagram(data, T0)
    assert s.stats["datagrams"] == 1
    assert s.stats["bad_datagrams"] + s.stats["messages"] >= 1 or data == b""


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=400), st.integers(0, 2000), st.integers(0, 255))
def test_damaged_recordings_raise_only_project_errors(tmp_path_factory, junk, pos, byte):
    d = tmp_path_factory.mktemp("fz")
    path = d / "r.mcap"
    flight = synthetic_flight(0.3, start=T0)
    write_dli_mcap(path, [(int(t * 1e9), "rx", g) for t, g in synthetic_datagrams(flight)])
    raw = bytearray(path.read_bytes())
    if pos < len(raw):
        raw[pos] = byte
    bad = d / "bad.mcap"
    bad.write_bytes(bytes(raw[: max(len(raw) - len(junk), 0)]) + junk)
    try:
        s = read_mcap_telemetry(bad)
    except GatewayError:
        return
    assert len(s) >= 0


def test_reads_the_mission_recorders_files(tmp_path):
    """A recording written by gateway/dli_upload/recorder.py (raw + decoded JSON channels)
    gives the same telemetry as one written by write_dli_mcap."""
    recorder = pytest.importorskip("gateway.dli_upload.recorder")
    flight = synthetic_flight(2.0, start=T0)
    dgs = synthetic_datagrams(flight)
    theirs = tmp_path / "rec.mcap"
    rec = recorder.Recorder(theirs, role="vsm")
    for t, d in dgs:
        rec.record("tx", d, int(t * 1e9))
    rec.close()
    ours = tmp_path / "ours.mcap"
    write_dli_mcap(ours, [(int(t * 1e9), "tx", d) for t, d in dgs])
    a, b = read_mcap_telemetry(theirs), read_mcap_telemetry(ours)
    assert a.stats["by_type"] == b.stats["by_type"]
    assert a.samples(4000) == b.samples(4000)
    if hasattr(recorder, "read_recording"):
        assert [x[2] for x in recorder.read_recording(ours)] == [d for _t, d in dgs]


def _voluntary_switches(native_id: int) -> int:
    """How often a thread gave up the CPU of its own accord (slept, waited): its wake-ups."""
    with open(f"/proc/self/task/{native_id}/status") as f:
        for line in f:
            if line.startswith("voluntary_ctxt_switches:"):
                return int(line.split()[1])
    raise AssertionError("no voluntary_ctxt_switches in /proc")  # pragma: no cover


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc")
def test_udp_listener_sleeps_while_idle_and_stops_at_once():
    # the listener blocks until a datagram (or stop) comes: it polled with a 50 ms timeout
    # before, 20 wake-ups a second per vehicle for nothing
    li = DliUdpListener("udp://127.0.0.1:0").start()
    try:
        time.sleep(0.2)
        tid = li._thread.native_id
        assert tid is not None
        w0 = _voluntary_switches(tid)
        time.sleep(1.0)
        woke = _voluntary_switches(tid) - w0
    finally:
        t0 = time.monotonic()
        li.stop()
        took = time.monotonic() - t0
    assert woke <= 2
    assert not li._thread.is_alive()
    assert took < 0.5  # stop() wakes the thread: no waiting for a timeout
    li.stop()  # a second stop does nothing


def test_udp_listener_takes_datagrams_after_an_idle_spell():
    with DliUdpListener("udp://127.0.0.1:0") as li:
        time.sleep(0.3)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            for _t, d in synthetic_datagrams(synthetic_flight(0.2, start=T0)):
                tx.sendto(d, ("127.0.0.1", li.port))
            deadline = time.monotonic() + 5
            while li.series.stats["datagrams"] < 3 and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            tx.close()
        assert li.series.stats["by_type"][4000] == 3
        assert li.last_arrival is not None


def _wait(cond, timeout=5.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.02)
    return cond()


def test_one_thread_receives_for_several_listeners_until_the_last_stops():
    lis = [DliUdpListener("udp://127.0.0.1:0") for _ in range(3)]
    group = ListenerGroup(lis).start()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dgs = [d for _t, d in synthetic_datagrams(synthetic_flight(0.2, start=T0))]
    try:
        assert {li._thread for li in lis} == {group._thread}
        with pytest.raises(ValueError):
            ListenerGroup([lis[0]])  # one group per listener
        for li in lis:  # the datagrams of all three come together: one thread takes them
            for d in dgs:
                tx.sendto(d, ("127.0.0.1", li.port))
        assert _wait(lambda: all(li.series.stats["by_type"].get(4000) == 3 for li in lis))
        lis[0].stop()  # the others go on being received
        assert group._thread.is_alive()
        for d in dgs:
            tx.sendto(d, ("127.0.0.1", lis[2].port))
        assert _wait(lambda: lis[2].series.stats["by_type"][4000] == 6)
        t0 = time.monotonic()
        lis[1].stop()
        lis[2].stop()  # the last one: the thread ends at once
        assert not group._thread.is_alive() and time.monotonic() - t0 < 0.5
    finally:
        tx.close()
        for li in lis:
            li.stop()
