"""ST 1402 carriage: insertion (sync / async, add / replace, rate), the read side on real
writers' files (KWIVER, FFmpeg), and independent readers (PyAV, stanag4609)."""

from __future__ import annotations

import io
import json
import zlib
from pathlib import Path

import pytest
from conftest import corpus_file
from ts_helpers import TS0, pid_packets, pyav_read, synth, video_pid

from gateway.errors import ParseError, ValidationError
from gateway.klv.conformance import check_stream
from gateway.klv.st0601 import decode_packet, encode_packet
from gateway.klv.st1402 import (
    FRAG_COMPLETE,
    KlvAssembler,
    au_cell,
    cycle_packets,
    insert_klv,
    klv_packet_length,
    metadata_descriptor,
    parse_au_cells,
    read_klv,
    split_klv_buffer,
)
from gateway.klv.ts import PTS_CLOCK, ErrorLog, TsDemuxer, pts_diff


def frame_packet(index: int, pts: int) -> bytes:
    """A small ST 0601 packet that records which frame it was made for."""
    return encode_packet(
        {
            3: f"F{index}",
            5: (index * 7.5) % 360,
            13: 50.0 + index * 1e-4,
            14: 4.0 - index * 1e-4,
            15: 1000.0 + index,
        },
        timestamp=TS0 + round(pts_diff(pts, 0) * 1e6 / PTS_CLOCK),
    )


def test_descriptors_and_cells_have_the_st1402_bytes() -> None:
    assert metadata_descriptor(0).to_bytes() == bytes.fromhex(
        "260901 00ff4b4c5641000f".replace(" ", "")
    )
    cell = au_cell(b"\x06\x0e\x2b\x34", 9)
    assert cell[:5] == bytes.fromhex("0009df0004")
    (c,) = parse_au_cells(cell)
    assert (c.service_id, c.sequence_number, c.fragment, c.random_access, c.data) == (
        0,
        9,
        FRAG_COMPLETE,
        True,
        b"\x06\x0e\x2b\x34",
    )
    with pytest.raises(ParseError):
        parse_au_cells(cell[:-1])
    with pytest.raises(ParseError):
        parse_au_cells(b"\x00\x00\xd0\x00\x00")  # reserved bits not 1111


def test_klv_framing() -> None:
    pkt = frame_packet(1, 3000)
    assert klv_packet_length(pkt) == len(pkt)
    assert klv_packet_length(pkt[:16]) is None
    assert list(split_klv_buffer(pkt + pkt)) == [pkt, pkt]
    with pytest.raises(ParseError):
        list(split_klv_buffer(pkt + b"\x00\x01"))
    errs = ErrorLog()
    a = KlvAssembler()
    got = a.push(b"junk" + pkt[:50], errs, offset=0, pid=1) + a.push(
        pkt[50:] + pkt, errs, offset=0, pid=1
    )
    assert got == [pkt, pkt] and errs.counts["klv"] == 1


@pytest.mark.parametrize("codec", ["h264", "hevc", "mpeg2"])
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_insert_keeps_video_and_pyav_reads_it(tmp_path: Path, codec: str, mode: str) -> None:
    src = synth(codec, bframes=2 if codec != "hevc" else 0)
    out = tmp_path / "out.ts"
    rep = insert_klv(src, out, frame_packet, mode=mode)
    data_in, data_out = src.read_bytes(), out.read_bytes()
    vpid = video_pid(src)
    # every video packet byte-identical, in order
    assert pid_packets(data_out, vpid) == pid_packets(data_in, vpid)
    assert rep.frames == 45 and rep.klv_packets == 45 and rep.error_count == 0
    assert rep.video_packets == len(pid_packets(data_in, vpid))
    # libavformat sees the KLV data stream and every frame
    av_in, av_out = pyav_read(src), pyav_read(out)
    assert av_out["types"] == ["video", "data"]
    assert av_out["video_packets"] == av_in["video_packets"] == 45
    assert av_out["decoded_frames"] == av_in["decoded_frames"] == 45
    assert av_out["data_packets"] == 45
    # PyAV strips the AU cell of the sync carriage: its payloads are our packets
    ours = [decode_packet(p) for p in av_out["data_payloads"]]  # type: ignore[union-attr]
    assert sorted(p[3] for p in ours) == sorted(f"F{i}" for i in range(45))
    # our own reader: carriage, PTS, pairing
    r = read_klv(out)
    assert r.errors.total == 0
    (pid,) = r.by_pid()
    assert pid == rep.klv_pid
    assert {u.carriage for u in r.units} == {mode}
    for u in r.units:
        idx = int(decode_packet(u.data)[3][1:])
        assert u.frame_index == idx
        if mode == "sync":
            assert u.stream_id == 0xFC and u.pts == r.frames[idx].pts
        else:
            assert u.stream_id == 0xBD and u.pts is None
    # and the conformance check passes on the transport side
    chk = check_stream(out)
    transport = [f for f in chk.errors if not f.rule.startswith("ST 0902")]
    assert transport == []
    assert chk.summary["pat_max_interval_s"] <= 0.25 and chk.summary["pmt_max_interval_s"] <= 0.25


def test_output_continuity_and_psi(tmp_path: Path) -> None:
    src = synth("h264", frames=90)
    out = tmp_path / "o.ts"
    rep = insert_klv(src, out, frame_packet, mode="sync", psi_interval=0.1)
    dem = TsDemuxer().feed_file(str(out))
    assert dem.errors.total == 0  # continuity counters valid on every PID, CRCs good
    (prog,) = dem.programs.values()
    assert [s.pid for s in prog.streams] == [rep.video_pid, rep.klv_pid]
    klv = prog.stream(rep.klv_pid)
    assert klv is not None and klv.stream_type == 0x15
    tags = [d.tag for d in klv.descriptors]
    assert tags.count(0x27) == 1 and 0x26 in tags
    # PAT/PMT about every 0.1 s of the 3 s of video
    assert 25 <= len(dem.psi_offsets[0]) <= 45
    assert len(dem.psi_offsets[prog.pmt_pid]) == len(dem.psi_offsets[0])


def test_rate_and_none(tmp_path: Path) -> None:
    src = synth("h264", frames=90)
    rep = insert_klv(src, tmp_path / "s.ts", frame_packet, mode="sync", rate=10)
    assert 29 <= rep.klv_packets <= 31
    (info,) = check_stream(tmp_path / "s.ts").summary["klv_streams"]
    assert (
        info["frames_without_klv"] == 90 - rep.klv_packets
        and info["pts_aligned"] == rep.klv_packets
    )
    rep = insert_klv(src, tmp_path / "a.ts", frame_packet, mode="async", rate=10)
    assert 29 <= rep.klv_packets <= 31
    units = read_klv(tmp_path / "a.ts").units
    frames = [u.frame_index for u in units]
    assert frames[:4] == [0, 3, 6, 9]
    rep = insert_klv(src, tmp_path / "b.ts", lambda i, pts: frame_packet(i, pts) if i % 2 else None)
    assert rep.klv_packets == 45


def test_large_klv_spans_packets_and_reads_back(tmp_path: Path) -> None:
    big = encode_packet({3: "M", 59: "C" * 100, 4: "T" * 100, 10: "P" * 100}, timestamp=TS0)
    assert len(big) > 300
    for mode in ("sync", "async"):
        out = tmp_path / f"{mode}.ts"
        insert_klv(synth("h264"), out, cycle_packets([big]), mode=mode)
        units = read_klv(out).units
        assert len(units) == 45 and all(u.data == big for u in units)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_a_repeated_klv_packet_gets_its_own_pts_sequence_and_counters(
    tmp_path: Path, mode: str
) -> None:
    # a packet sent again (the same object, an equal copy) reuses the TS packets built for it
    # the last time with the PTS, AU sequence number and continuity counters written in; a
    # different one between them (small, or spanning TS packets) is built anew
    small = encode_packet({3: "S", 15: 1000.0}, timestamp=TS0)
    big = encode_packet({3: "M", 59: "C" * 100, 4: "T" * 100, 10: "P" * 100}, timestamp=TS0)
    plan = [small, small, bytes(bytearray(small)), big, big, small, big, bytes(bytearray(big))]
    out = tmp_path / "o.ts"
    rep = insert_klv(synth("h264"), out, lambda i, pts: plan[i % len(plan)], mode=mode)
    r = read_klv(out)
    assert r.errors.total == 0  # continuity counters valid on every PID
    units = r.by_pid()[rep.klv_pid]
    assert [u.data for u in units] == [plan[i % len(plan)] for i in range(45)]
    assert rep.klv_ts_packets == len(pid_packets(out.read_bytes(), rep.klv_pid)) > 45
    if mode == "sync":
        assert [u.pts for u in units] == [f.pts for f in r.frames]
        assert [u.sequence_number for u in units] == [i & 0xFF for i in range(45)]


def test_bad_arguments() -> None:
    with pytest.raises(ValidationError):
        insert_klv(synth("h264"), io.BytesIO(), frame_packet, mode="both")  # type: ignore[arg-type]
    with pytest.raises(ValidationError):
        insert_klv(synth("h264"), io.BytesIO(), frame_packet, rate=0)
    with pytest.raises(ValidationError) as exc:
        insert_klv(synth("h264"), io.BytesIO(), frame_packet, klv_pid=video_pid(synth("h264")))
    assert exc.value.field == "klv_pid"
    with pytest.raises(ValidationError):
        insert_klv(io.BytesIO(b"\x47" + bytes(187 * 3)), io.BytesIO(), frame_packet)


# ------------------------------------------------------------------------- real writers


def _expected(name: str) -> list[dict]:
    return json.loads(zlib.decompress(corpus_file("klv", name).read_bytes()))


def _val(item: dict) -> object:
    v = item["value"]
    return v["value"] if isinstance(v, dict) and "value" in v else v


@pytest.mark.parametrize(
    ("ts", "expected"),
    [
        ("kwiver_h264_klv.ts", "kwiver_video_stream_klv.json.zz"),
        ("kwiver_h265_klv.ts", "kwiver_video_stream_klv.json.zz"),
        ("kwiver_mpeg2_klv.ts", "kwiver_video_stream_klv.json.zz"),
        ("kwiver_h265_tricky_klv.ts", "kwiver_video_stream_tricky_klv.json.zz"),
    ],
)
def test_kwiver_streams_match_their_expected_json(ts: str, expected: str) -> None:
    r = read_klv(corpus_file("klv", ts))
    exp = _expected(expected)
    pids = sorted(r.by_pid())
    by_index = {1: r.by_pid()[pids[0]], 2: r.by_pid()[pids[1]] if len(pids) > 1 else []}
    counts = {k: 0 for k in by_index}
    checked = 0
    for e in exp:
        k = e["stream-index"]
        u = by_index[k][counts[k]]
        counts[k] += 1
        assert u.frame_index is not None and u.frame_index + 1 == e["frame"]
        p = decode_packet(u.data, strict=False)
        assert p.checksum_ok
        want = {it["key"]["integer"]: _val(it) for it in e["value"] if "integer" in it["key"]}
        for tag in (2, 3, 4, 5, 6, 7, 10, 13, 14, 15, 16, 23, 24, 65):
            if tag in want:
                got = p[tag]
                if isinstance(want[tag], float):
                    assert got == pytest.approx(want[tag], rel=1e-9, abs=1e-9), tag
                else:
                    assert got == want[tag], tag
                checked += 1
        # the frame's time: microseconds since the first frame
        if r.frames and u.video_pts is not None:
            assert (u.video_pts - r.frames[0].pts) * 1e6 / PTS_CLOCK == pytest.approx(
                e["microseconds"], abs=1
            )
    assert counts == {k: len(v) for k, v in by_index.items()}
    assert checked > 5 * len(exp)


def test_kwiver_sync_carriage_reads_cells_and_pts() -> None:
    r = read_klv(corpus_file("klv", "kwiver_h265_tricky_klv.ts"))
    sync = r.by_pid()[0x101]
    assert [u.pts for u in sync] == [f.pts for f in r.frames]
    assert all(u.carriage == "sync" and u.service_id == 0 for u in sync)
    assert len(r.by_pid()[0x102]) == 60


def test_ffmpeg_style_async_with_pts() -> None:
    # KWIVER's aphill file (stream_id 0xFC + PTS on an async stream) and PyAV's own output
    r = read_klv(corpus_file("klv", "kwiver_aphill_klv_10s.ts"))
    assert len(r.units) == 300
    assert all(u.stream_id == 0xFC and u.pts is not None and u.carriage == "async" for u in r.units)
    assert r.units[0].data[:16].hex() == "060e2b34020101010e01010201010000"  # EG 0104


def test_pyav_written_klv_is_read(tmp_path: Path) -> None:
    from gateway.klv.synth import synth_video

    path = tmp_path / "ff.ts"
    info = synth_video(path, frames=30, klv=lambda i: frame_packet(i, i * 3000))
    r = read_klv(path)
    assert len(r.units) == info.klv_packets == 30
    assert all(u.stream_id == 0xFC and u.pts is not None for u in r.units)
    assert [decode_packet(u.data)[3] for u in r.units] == [f"F{i}" for i in range(30)]
    assert [u.frame_index for u in r.units] == list(range(30))


@pytest.mark.parametrize(
    "name",
    [
        "kwiver_h264_klv.ts",
        "kwiver_h265_tricky_klv.ts",
        "kwiver_mpeg2_klv.ts",
        "kwiver_h264_no_klv.ts",
    ],
)
@pytest.mark.parametrize("keep", [False, True])
def test_insert_into_real_streams(tmp_path: Path, name: str, keep: bool) -> None:
    src = corpus_file("klv", name)
    before = read_klv(src)
    out = tmp_path / "o.ts"
    rep = insert_klv(src, out, frame_packet, mode="sync", replace_existing=not keep)
    vpid = rep.video_pid
    assert vpid is not None
    assert pid_packets(out.read_bytes(), vpid) == pid_packets(src.read_bytes(), vpid)
    after = read_klv(out)
    assert after.errors.total == 0
    old = set(before.by_pid())
    if keep:
        assert rep.replaced_pids == [] and rep.klv_pid not in old
        for pid in old:
            assert [u.data for u in after.by_pid()[pid]] == [u.data for u in before.by_pid()[pid]]
    else:
        assert set(rep.replaced_pids) == {s.pid for p in before.programs for s in p.klv_streams}
        assert set(after.by_pid()) == {rep.klv_pid}
        if old:
            assert rep.klv_pid == min(rep.replaced_pids)
    ours = after.by_pid()[rep.klv_pid]
    assert len(ours) == len(before.frames)
    assert pyav_read(out)["video_packets"] == pyav_read(src)["video_packets"]


def test_stanag4609_validates_our_program_maps(tmp_path: Path) -> None:
    demux = pytest.importorskip("stanag4609.transport.demux")
    st1402 = pytest.importorskip("stanag4609.st1402")
    for mode in ("sync", "async"):
        out = tmp_path / f"{mode}.ts"
        insert_klv(synth("h264"), out, frame_packet, mode=mode)
        d = demux.TransportDemuxer()
        events = d.feed(out.read_bytes()) + d.finish()
        pmts = [e for e in events if isinstance(e, demux.PMTEvent)]
        assert pmts
        for e in pmts:
            assert st1402.validate_st1402_metadata_program(e.table) == ()


def test_klvdata_decodes_the_inserted_packets(tmp_path: Path) -> None:
    klvdata = pytest.importorskip("klvdata")
    out = tmp_path / "k.ts"
    insert_klv(synth("h264"), out, frame_packet, mode="sync")
    units = read_klv(out).units
    assert len(units) == 45
    for u in units[:10]:
        (pkt,) = list(klvdata.StreamParser(u.data))
        md = pkt.MetadataList()
        ours = decode_packet(u.data)
        assert float(md[13][3]) == pytest.approx(ours[13], abs=1e-7)
        assert float(md[14][3]) == pytest.approx(ours[14], abs=1e-7)
        assert md[3][3] == ours[3]


def test_fragmented_cells_for_a_huge_packet(tmp_path: Path) -> None:
    # a 70 kB KLV does not fit one PES: first/last AU cells (sync) or two PES (async)
    value = bytes(range(256)) * 273 + bytes(112)  # 70 000 bytes
    big = (
        bytes.fromhex("060e2b34020b01010e01030101000000")
        + b"\x83"
        + len(value).to_bytes(3, "big")
        + value
    )
    assert klv_packet_length(big) == len(big) == 70_020
    for mode in ("sync", "async"):
        out = tmp_path / f"{mode}.ts"
        rep = insert_klv(synth("h264", frames=30), out, cycle_packets([big]), mode=mode)
        r = read_klv(out)
        assert r.errors.total == 0
        assert len(r.units) == 30 and all(u.data == big for u in r.units)
        assert rep.klv_bytes == 30 * len(big)
        if mode == "sync":
            frags = [u for u in r.demuxer.pes_units if u.pid == rep.klv_pid]
            assert (
                len(frags) == 60 and frags[0].data[2] >> 6 == 0b10 and frags[1].data[2] >> 6 == 0b01
            )


def test_multi_program_input_keeps_the_other_programs(tmp_path: Path) -> None:
    from ts_helpers import packets

    from gateway.klv.ts import ElementaryStream, Program, packet_pids, packetize, pat_section

    data = synth("h264").read_bytes()
    pat = pat_section(1, 0, {1: 0x1000, 7: 0x1100})
    other = Program(7, 0x1100, 0x300, 3, [], [ElementaryStream(0x0F, 0x300)])
    pmt2 = other.section()
    parts = []
    cc0 = cc2 = 0
    for p, pid in zip(packets(data), packet_pids(data).tolist(), strict=True):
        if pid == 0:
            pk, cc0 = packetize(0, b"\x00" + pat, cc0, stuff_psi=True)
            pk2, cc2 = packetize(0x1100, b"\x00" + pmt2, cc2, stuff_psi=True)
            parts += [pk, pk2]
        else:
            parts.append(p)
    src = tmp_path / "mp.ts"
    src.write_bytes(b"".join(parts))
    out = tmp_path / "o.ts"
    rep = insert_klv(src, out, frame_packet)
    assert rep.program_number == 1 and rep.klv_packets == 45
    dem = TsDemuxer().feed_file(str(out))
    assert dem.pat == {1: 0x1000, 7: 0x1100}
    assert dem.programs[7] == other
    assert [s.kind for s in dem.programs[1].streams] == ["video", "klv"]
    # the other program's PMT packets go through untouched (after the first, read while looking
    # for the video program)
    assert pid_packets(out.read_bytes(), 0x1100) == pid_packets(src.read_bytes(), 0x1100)[1:]
    with pytest.raises(ValidationError):
        insert_klv(src, tmp_path / "x.ts", frame_packet, program_number=7)


def _shift_clock(data: bytes, offset: int) -> bytes:
    """The same stream with every PTS, DTS and PCR moved by ``offset`` ticks (mod 2^33)."""
    from gateway.klv.ts import decode_timestamp, encode_timestamp, payload_offset, read_pcr

    out = bytearray(data)
    for i in range(0, len(out) - 187, 188):
        pkt = out[i : i + 188]
        pcr = read_pcr(bytes(pkt))
        if pcr is not None:
            base = (pcr // 300 + offset) % (1 << 33)
            ext = pcr % 300
            out[i + 6 : i + 12] = bytes(
                (
                    base >> 25 & 0xFF,
                    base >> 17 & 0xFF,
                    base >> 9 & 0xFF,
                    base >> 1 & 0xFF,
                    (base & 1) << 7 | 0x7E | ext >> 8,
                    ext & 0xFF,
                )
            )
        if pkt[1] & 0x40:
            po = payload_offset(bytes(pkt))
            pl = pkt[po:]
            if pl[:3] == b"\x00\x00\x01" and 0xE0 <= pl[3] <= 0xEF:
                flags = pl[7] >> 6
                if flags & 2:
                    pts = decode_timestamp(bytes(pl), 9)
                    out[i + po + 9 : i + po + 14] = encode_timestamp(
                        pts + offset, 0b0011 if flags == 3 else 0b0010
                    )
                if flags == 3:
                    dts = decode_timestamp(bytes(pl), 14)
                    out[i + po + 14 : i + po + 19] = encode_timestamp(dts + offset, 0b0001)
    return bytes(out)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_pts_wrap_mid_stream(tmp_path: Path, mode: str) -> None:
    data = synth("h264", frames=90, bframes=2).read_bytes()
    shifted = _shift_clock(data, (1 << 33) - 40 * 3000)  # wraps around frame 40
    src = tmp_path / "wrap.ts"
    src.write_bytes(shifted)
    out = tmp_path / "o.ts"
    first: list[int] = []

    def source(i: int, pts: int) -> bytes:
        first.append(pts) if not first else None
        return encode_packet(
            {3: f"F{i}", 13: 50.0}, timestamp=TS0 + round(pts_diff(pts, first[0]) * 1e6 / PTS_CLOCK)
        )

    rep = insert_klv(src, out, source, mode=mode, rate=10)
    assert rep.error_count == 0
    assert 29 <= rep.klv_packets <= 31  # decimation keeps its pace across the wrap
    assert 2.5 < rep.duration_s < 3.1  # measured across the wrap
    r = read_klv(out)
    dem = r.demuxer
    assert min(f.pts for f in r.frames) < 3000 * 60 < max(f.pts for f in r.frames)  # it did wrap
    frame_pts = {f.pts for f in r.frames}
    if mode == "sync":
        assert all(u.pts in frame_pts for u in r.units)
    # PSI kept its 0.1 s pace across the wrap: 3 s of video (paced by packets at the PCR-measured
    # rate, it errs on the short side of 0.1 s when the bit rate varies)
    assert 25 <= len(dem.psi_offsets[0]) <= 45
    chk = check_stream(out)
    assert [f for f in chk.errors if not f.rule.startswith("ST 0902")] == []


def test_streaming_feed_equals_file_insertion(tmp_path: Path) -> None:
    from gateway.klv.st1402 import KlvInserter, head_metadata_std, head_packet_rate

    src = synth("h264")
    data = src.read_bytes()
    out = tmp_path / "file.ts"
    insert_klv(src, out, frame_packet, mode="sync")
    # insert_klv paces PSI from the head's packet rate until it has measured two PCRs itself:
    # a live inserter given the same rate hint writes the same bytes
    hint = head_packet_rate(data)
    assert hint is not None and hint > 0
    # (and the metadata_STD_descriptor from the head's fastest PCR interval)
    ins = KlvInserter(
        frame_packet, mode="sync", rate_hint=hint, metadata_std=head_metadata_std(data)
    )
    got = b"".join(ins.feed(data[i : i + 1316]) for i in range(0, len(data), 1316))
    got += ins.feed(b"", final=True)
    rep = ins.finish()
    assert got == out.read_bytes()
    assert rep.klv_packets == 45 and rep.input_bytes == len(data) and rep.output_bytes == len(got)
    # odd splits too (datagrams that cut packets)
    # (and the metadata_STD_descriptor from the head's fastest PCR interval)
    ins = KlvInserter(
        frame_packet, mode="sync", rate_hint=hint, metadata_std=head_metadata_std(data)
    )
    got2 = b"".join(ins.feed(data[i : i + 1000]) for i in range(0, len(data), 1000)) + ins.feed(
        b"", final=True
    )
    assert got2 == got
    # packet-aligned datagrams: the same bytes; what is held back between calls is at most the
    # packets from the last PCR on (the PSI pacing looks one PCR interval ahead)
    from gateway.klv.ts import TsDemuxer

    pcr_offsets = [o for o, _p, _v in TsDemuxer(payload_pids=set()).feed_bytes(data).pcrs]
    assert len(pcr_offsets) > 3
    ins = KlvInserter(
        frame_packet, mode="sync", rate_hint=hint, metadata_std=head_metadata_std(data)
    )
    sofar = b"".join(
        ins.feed(data[i : i + 1316], trust_boundaries=True) for i in range(0, len(data), 1316)
    )
    assert len(sofar) >= max(pcr_offsets)  # all the input before the last PCR is out
    assert sofar + ins.feed(b"", final=True) == got
    # without the lookahead (live mode) nothing is held back: every datagram goes out at once
    ins = KlvInserter(frame_packet, mode="sync", rate_hint=hint, psi_lookahead=False)
    first = ins.feed(data[:1316], trust_boundaries=True)
    assert len(first) >= 1316


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_cbr_mode_reuses_null_packets(tmp_path: Path, mode: str) -> None:
    import numpy as np

    from gateway.klv.synth import synth_video
    from gateway.klv.ts import NULL_PID, packet_pids

    src = tmp_path / "cbr.ts"
    synth_video(src, frames=60, muxrate=1_500_000)
    data = src.read_bytes()
    pids = packet_pids(data)
    assert (pids == NULL_PID).sum() > 500  # padded to the mux rate
    out = tmp_path / "o.ts"
    rep = insert_klv(src, out, frame_packet, mode=mode, cbr=True)
    got = out.read_bytes()
    opids = packet_pids(got)
    vpid = rep.video_pid
    # every video packet in the very same place (so PCR timing is exact), same content
    assert np.array_equal(np.flatnonzero(opids == vpid), np.flatnonzero(pids == vpid))
    assert pid_packets(got, vpid) == pid_packets(data, vpid)
    assert rep.null_replaced >= 60 and rep.cbr_overflow_packets <= 2
    assert len(got) - len(data) == 188 * rep.cbr_overflow_packets
    r = read_klv(out)
    assert r.errors.total == 0 and len(r.units) == 60
    assert sorted(int(decode_packet(u.data)[3][1:]) for u in r.units) == list(range(60))
    av_out = pyav_read(out)
    assert (
        av_out["types"] == ["video", "data"]
        and av_out["data_packets"] == 60
        and av_out["decoded_frames"] == 60
    )
    chk = check_stream(out)
    assert [f for f in chk.errors if not f.rule.startswith("ST 0902")] == []


def test_refuses_to_overwrite_its_input(tmp_path: Path) -> None:
    p = tmp_path / "v.ts"
    p.write_bytes(synth("h264").read_bytes())
    with pytest.raises(ValidationError):
        insert_klv(p, p, frame_packet)
    assert p.read_bytes() == synth("h264").read_bytes()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_concatenated_streams_timestamp_discontinuity(tmp_path: Path, mode: str) -> None:
    # two encodes back to back: the second's PTS start again near 0, its PMT says H.265
    a, b = synth("h264", frames=45).read_bytes(), synth("hevc", frames=45).read_bytes()
    src = tmp_path / "cat.ts"
    src.write_bytes(a + b)
    out = tmp_path / "o.ts"
    rep = insert_klv(src, out, frame_packet, mode=mode, rate=10)
    assert rep.discontinuities == 1 and rep.frames == 90
    assert 29 <= rep.klv_packets <= 31  # the rate kept going after the jump
    dem = TsDemuxer().feed_file(str(out))
    (prog,) = dem.programs.values()
    assert prog.video is not None and prog.video.stream_type == 0x24  # the later PMT won
    assert prog.version == 1  # same input version, new content: our version moved on
    # PSI kept coming in the second part too
    half = len(a)
    assert sum(1 for o in dem.psi_offsets[0] if o > half) >= 12
    assert pid_packets(out.read_bytes(), 0x100) == pid_packets(src.read_bytes(), 0x100)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_rate_above_the_frame_rate_is_one_per_frame_and_said(tmp_path: Path, mode: str) -> None:
    src = synth("h264", frames=30)
    rep = insert_klv(src, tmp_path / "o.ts", frame_packet, mode=mode, rate=60)
    assert rep.klv_packets == 30 and len(read_klv(tmp_path / "o.ts").units) == 30
    assert any("above the video's 30 frames/s" in w for w in rep.warnings)
    rep = insert_klv(src, tmp_path / "p.ts", frame_packet, mode=mode, rate=30)
    assert rep.klv_packets == 30 and not any("above" in w for w in rep.warnings)
