"""MPEG-2 TS layer: field tables, CRC, timestamps, packetizing, resync, PSI, the demuxer."""

from __future__ import annotations

import io
import random

import numpy as np
import pytest
from conftest import corpus_file
from ts_helpers import (
    PCR_FIELD,
    PES_OPTIONAL_HEADER,
    TIMESTAMP_FIELD,
    TS_HEADER,
    packets,
    pid_packets,
    synth,
)

from gateway.errors import LimitError, ParseError
from gateway.klv.ts import (
    PMT_ES_ENTRY,
    ContinuityChecker,
    Descriptor,
    ElementaryStream,
    ErrorLog,
    Program,
    TsDemuxer,
    check_section,
    crc32_mpeg2,
    decode_timestamp,
    encode_timestamp,
    iter_blocks,
    pack_fields,
    packet_fields,
    packetize,
    parse_pat,
    parse_pes_header,
    parse_pmt,
    pat_section,
    pes_packet,
    present_pids,
    pts_diff,
    read_pcr,
    sniff_video_codec,
    split_packets,
    ts_header,
    unpack_fields,
)


def test_crc32_mpeg2_check_value() -> None:
    # the CRC catalogue's check value of CRC-32/MPEG-2 for "123456789"
    assert crc32_mpeg2(b"123456789") == 0x0376E6E7
    sec = pat_section(1, 0, {1: 0x1000})
    assert crc32_mpeg2(sec) == 0  # a section with its CRC sums to zero
    check_section(sec)
    bad = sec[:-1] + bytes([sec[-1] ^ 1])
    with pytest.raises(ParseError) as exc:
        check_section(bad)
    assert exc.value.field == "CRC_32"


def test_pat_bytes_match_ffmpeg() -> None:
    # the PAT PyAV/FFmpeg writes: tsid 1, version 0, program 1 -> PMT PID 0x1000
    ffmpeg = bytes.fromhex("0000b00d0001c100000001f0002ab104b2")
    assert pat_section(1, 0, {1: 0x1000}) == ffmpeg[1:]
    assert parse_pat(ffmpeg[1:]) == (1, 0, {1: 0x1000})


def test_field_tables_agree_with_the_fast_paths() -> None:
    hdr = ts_header(0x1ABC, 9, pusi=True, afc=3)
    f = unpack_fields(TS_HEADER, hdr)
    assert f == {
        "sync_byte": 0x47,
        "transport_error_indicator": 0,
        "payload_unit_start_indicator": 1,
        "transport_priority": 0,
        "pid": 0x1ABC,
        "transport_scrambling_control": 0,
        "adaptation_field_control": 3,
        "continuity_counter": 9,
    }
    assert pack_fields(TS_HEADER, f) == hdr
    arr = np.frombuffer(hdr + bytes(184), dtype=np.uint8).reshape(1, 188)
    pf = packet_fields(arr)
    assert int(pf.pid[0]) == 0x1ABC and bool(pf.pusi[0]) and int(pf.cc[0]) == 9
    for ts in (0, 1, 3000, 2**32 + 12345, 2**33 - 1):
        b = encode_timestamp(ts)
        tf = unpack_fields(TIMESTAMP_FIELD, b)
        assert tf["prefix"] == 0b0010 and tf["marker_1"] == tf["marker_2"] == tf["marker_3"] == 1
        assert (tf["ts_32_30"] << 30 | tf["ts_29_15"] << 15 | tf["ts_14_0"]) == ts
        assert decode_timestamp(b) == ts
        assert pack_fields(TIMESTAMP_FIELD, tf) == b
    opt = unpack_fields(PES_OPTIONAL_HEADER, pes_packet(0xFC, b"x", pts=5)[6:9])
    assert (
        opt["marker_bits"] == 0b10
        and opt["pts_dts_flags"] == 0b10
        and opt["data_alignment_indicator"] == 1
    )
    assert opt["pes_header_data_length"] == 5


def test_pcr_field_table() -> None:
    base, ext = 123_456_789, 299
    pcr = pack_fields(
        PCR_FIELD, {"program_clock_reference_base": base, "program_clock_reference_extension": ext}
    )
    pkt = bytes((0x47, 0x01, 0x00, 0x30, 183, 0x10)) + pcr + b"\xff" * 176
    assert len(pkt) == 188
    assert read_pcr(pkt) == base * 300 + ext


def test_timestamp_marker_and_wrap() -> None:
    b = bytearray(encode_timestamp(1234))
    b[2] &= 0xFE
    with pytest.raises(ParseError):
        decode_timestamp(bytes(b))
    assert pts_diff(5, 2**33 - 5) == 10
    assert pts_diff(2**33 - 5, 5) == -10


def test_packetize_pes_and_psi() -> None:
    for n in (0, 1, 100, 175, 176, 183, 184, 185, 367, 368, 1000):
        payload = pes_packet(0xBD, bytes(range(256)) * (n // 256) + bytes(range(n % 256)))
        out, cc = packetize(0x101, payload, 14)
        assert len(out) % 188 == 0
        pk = packets(out)
        assert cc == (14 + len(pk)) & 15
        # payloads concatenated give the PES back (adaptation-field stuffing removed)
        got = b""
        for i, p in enumerate(pk):
            f = unpack_fields(TS_HEADER, p)
            assert f["payload_unit_start_indicator"] == (i == 0)
            assert f["continuity_counter"] == (14 + i) & 15
            start = 5 + p[4] if f["adaptation_field_control"] == 3 else 4
            got += p[start:]
        assert got == payload
    sec = pat_section(7, 3, {1: 0x100, 2: 0x200})
    out, _ = packetize(0, b"\x00" + sec, 0, stuff_psi=True)
    assert len(out) == 188 and out[5 : 5 + len(sec)] == sec and set(out[5 + len(sec) :]) == {0xFF}


def test_pmt_roundtrip_with_descriptors() -> None:
    prog = Program(
        1,
        0x1000,
        0x100,
        5,
        [Descriptor(0x05, b"KLVA")],
        [
            ElementaryStream(0x1B, 0x100),
            ElementaryStream(
                0x15,
                0x101,
                [
                    Descriptor(0x26, b"\x01\x00\xffKLVA\x00\x0f"),
                    Descriptor(0x27, b"\xc0\x00\x00" * 3),
                ],
            ),
        ],
    )
    sec = prog.section()
    check_section(sec)
    back = parse_pmt(sec, 0x1000)
    assert back == prog
    assert back.streams[1].is_klv and back.streams[1].carriage == "sync"
    assert back.video is not None and back.video.pid == 0x100
    es = unpack_fields(PMT_ES_ENTRY, sec, 12 + 6)
    assert es["stream_type"] == 0x1B and es["elementary_pid"] == 0x100


def test_psi_section_limit() -> None:
    with pytest.raises(LimitError):
        pat_section(1, 0, {i: 0x20 + i for i in range(1, 300)})


def test_pes_header_errors_are_parse_errors() -> None:
    good = pes_packet(0xE0, b"abc", pts=90000)
    h = parse_pes_header(good)
    assert h.pts == 90000 and h.header_size == 14 and h.stream_id == 0xE0
    for bad in (
        b"",
        b"\x00\x00\x02\xe0\x00\x00\x80\x80\x05",
        good[:10],
        good[:6] + b"\x40" + good[7:],
        good[:7] + b"\x40" + good[8:],
    ):
        with pytest.raises(ParseError):
            parse_pes_header(bad)


def test_split_packets_resyncs_over_garbage() -> None:
    data = synth("h264").read_bytes()
    pk = packets(data)
    garbage = bytes(b for b in random.Random(1).randbytes(300) if b != 0x47)[:77]
    mangled = b"".join(pk[:10]) + garbage + b"".join(pk[10:20]) + pk[20][:100] + b"".join(pk[21:])
    errs = ErrorLog()
    block, used = split_packets(mangled, errors=errs)
    assert used == len(mangled)
    got = packets(block.data)
    assert got[:20] == pk[:20]
    assert got[20:] == pk[21:]  # the cut packet is dropped, the rest intact
    assert errs.counts["sync_loss"] == 2
    assert errs.counts["skipped_bytes"] == 77 + 100
    # offsets say where each packet was in the input
    assert int(block.offsets[10]) == 10 * 188 + 77


def test_iter_blocks_across_chunks_keeps_every_packet(tmp_path) -> None:
    data = synth("h264").read_bytes()
    p = tmp_path / "x.ts"
    p.write_bytes(data[:-50])  # truncated
    errs = ErrorLog()
    with open(p, "rb") as f:
        blocks = list(iter_blocks(f, chunk_packets=7, errors=errs))
    joined = b"".join(b.data for b in blocks)
    assert joined == data[: (len(data) - 50) // 188 * 188]
    assert errs.counts == {"truncated_bytes": 188 - 50}


def test_iter_blocks_takes_an_aligned_chunk_whole() -> None:
    """A chunk whose next chunk starts with a sync byte is a block of its own: its last packet
    is confirmed by the read ahead, not held back and copied in front of the next chunk."""
    data = synth("h264").read_bytes()
    n = len(data) // 188
    blocks = list(iter_blocks(io.BytesIO(data), chunk_packets=10, errors=ErrorLog()))
    assert [b.count for b in blocks[:-2]] == [10] * ((n - 1) // 10)
    assert b"".join(b.data for b in blocks) == data
    assert [int(b.offsets[0]) for b in blocks[:3]] == [0, 1880, 3760]


def test_continuity_checker_counts_lost_packets() -> None:
    data = synth("h264").read_bytes()
    pk = packets(data)
    lost = b"".join(p for i, p in enumerate(pk) if i not in (30, 31, 60))
    block, _ = split_packets(lost)
    errs = ErrorLog()
    ContinuityChecker().check(packet_fields(block.array()), block.offsets, errs)
    assert errs.counts.get("continuity", 0) >= 2
    block, _ = split_packets(data)
    errs = ErrorLog()
    ContinuityChecker().check(packet_fields(block.array()), block.offsets, errs)
    assert errs.counts == {}
    # the demuxer counts them, unless told the counters are checked elsewhere
    assert TsDemuxer().feed_bytes(lost).errors.counts.get("continuity", 0) >= 2
    quiet = TsDemuxer(continuity=False).feed_bytes(lost)
    assert "continuity" not in quiet.errors.counts and quiet.frames


@pytest.mark.parametrize(
    ("codec", "stream_type"), [("h264", 0x1B), ("hevc", 0x24), ("mpeg2", 0x02)]
)
def test_demux_synthetic_codecs(codec: str, stream_type: int) -> None:
    path = synth(codec)
    dem = TsDemuxer().feed_file(str(path))
    (prog,) = dem.programs.values()
    assert prog.video is not None and prog.video.stream_type == stream_type
    assert len(dem.frames) == 45
    assert all(f.pts is not None for f in dem.frames)
    assert dem.errors.total == 0
    assert dem.pcrs and all(p == prog.pcr_pid for _o, p, _v in dem.pcrs)
    # the sniffer agrees with the PMT on the first video PES
    pk = pid_packets(path.read_bytes(), prog.video.pid)[0]
    po = 4 if not pk[3] & 0x20 else 5 + pk[4]
    h = parse_pes_header(pk[po:])
    assert sniff_video_codec(pk[po + h.header_size :]) == stream_type


@pytest.mark.parametrize(
    ("name", "video_type", "klv"),
    [
        ("kwiver_h264_klv.ts", 0x1B, {0x101: ("async", 30)}),
        ("kwiver_h265_klv.ts", 0x24, {0x101: ("async", 30)}),
        ("kwiver_mpeg2_klv.ts", 0x02, {0x101: ("async", 30)}),
        (
            "kwiver_h265_tricky_klv.ts",
            0x24,
            {0x101: ("sync", 30), 0x102: ("async", 60), 0x103: ("async", 0)},
        ),
        ("kwiver_aphill_klv_10s.ts", 0x02, {0x101: ("async", 300)}),
        ("kwiver_h264_no_klv.ts", 0x1B, {}),
    ],
)
def test_demux_kwiver_layouts(name: str, video_type: int, klv: dict[int, tuple[str, int]]) -> None:
    path = corpus_file("klv", name)
    dem = TsDemuxer().feed_file(str(path))
    (prog,) = dem.programs.values()
    assert prog.video is not None and prog.video.stream_type == video_type
    got = {s.pid: s.carriage for s in prog.klv_streams}
    assert got == {pid: c for pid, (c, _n) in klv.items()}
    for pid, (_c, n) in klv.items():
        assert sum(1 for u in dem.pes_units if u.pid == pid) == n
    assert dem.errors.total == 0


def test_demux_never_raises_on_a_damaged_stream() -> None:
    data = bytearray(synth("h264").read_bytes())
    rng = random.Random(7)
    for _ in range(400):
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
    dem = TsDemuxer(video_payload=True).feed_bytes(bytes(data))
    assert dem.errors.total > 0  # the damage was seen and counted
    assert len(dem.frames) > 0


def test_streamed_splitting_equals_whole_buffer_splitting() -> None:

    data = synth("h264").read_bytes()
    rng = random.Random(4)
    pk = packets(data)
    parts = []
    for i, p in enumerate(pk):
        parts.append(p if i % 17 else p[: rng.randrange(10, 180)])
        if i % 11 == 0:
            parts.append(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    mangled = b"".join(parts)
    whole_errs = ErrorLog()
    whole, _ = split_packets(mangled, errors=whole_errs)
    for chunk in (1, 2, 3, 7, 50):
        errs = ErrorLog()
        got = b"".join(
            b.data for b in iter_blocks(io.BytesIO(mangled), chunk_packets=chunk, errors=errs)
        )
        assert got == whole.data, chunk
        assert errs.counts["skipped_bytes"] + errs.counts.get("truncated_bytes", 0) == len(
            mangled
        ) - len(got)


def test_present_pids_are_the_distinct_values_in_order() -> None:
    # runs of one PID (a stream), few or many changes (the count per value past 256 changes)
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 300, 5000):
        for kinds in (1, 2, 5, 8192):
            pids = rng.integers(0, kinds, n).astype(np.uint16)
            for a in (pids, np.sort(pids), np.repeat(pids[: n // 50], 50)):
                got = present_pids(a)
                assert got.tolist() == sorted(set(a.tolist()))
                assert got.dtype == np.intp
