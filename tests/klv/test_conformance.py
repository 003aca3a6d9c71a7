"""`gateway klv check` finds each ST 1402 / ST 0601 / ST 0902 fault it claims to check.

Every case starts from the same conforming stream (synthetic video, KLV from the synthetic
flight's telemetry: check OK) and breaks one thing; the check must then fail on that rule."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from ts_helpers import synth

from gateway.cli import main
from gateway.klv.conformance import check_stream
from gateway.klv.csv_source import csv_packet_source, read_telemetry_csv, write_telemetry_csv
from gateway.klv.st0601 import Raw, decode_packet, encode_packet
from gateway.klv.st1402 import insert_klv, read_klv
from gateway.klv.synth import synth_flight
from gateway.klv.ts import TS_PACKET_SIZE

FRAMES = 45


@pytest.fixture(scope="module")
def telemetry(tmp_path_factory: pytest.TempPathFactory) -> Path:
    csv = tmp_path_factory.mktemp("conf") / "t.csv"
    write_telemetry_csv(csv, synth_flight(FRAMES))
    return csv


def _source(csv: Path, **kw: object) -> Callable[[int, int], bytes]:
    return csv_packet_source(read_telemetry_csv(csv), **kw)  # type: ignore[arg-type]


def _insert(tmp_path: Path, source: Callable[[int, int], bytes | None], **kw: object) -> Path:
    out = tmp_path / "o.ts"
    insert_klv(synth("h264", frames=FRAMES), out, source, **kw)  # type: ignore[arg-type]
    return out


def _error_rules(path: Path) -> list[str]:
    return [f.rule for f in check_stream(path).errors]


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_baseline_conforms(tmp_path: Path, telemetry: Path, mode: str) -> None:
    out = _insert(tmp_path, _source(telemetry), mode=mode)
    rep = check_stream(out)
    assert rep.ok and rep.errors == [], [f.to_dict() for f in rep.errors]
    assert rep.summary["st0601_packets"] == FRAMES and rep.summary["klv_per_frame"] == 1.0


def test_bad_checksum(tmp_path: Path, telemetry: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = _source(telemetry)

    def bad(i: int, pts: int) -> bytes:
        b = bytearray(good(i, pts))
        if i % 5 == 0:
            b[-1] ^= 0x01
        return bytes(b)

    out = _insert(tmp_path, bad)
    (f,) = [f for f in check_stream(out).errors if "checksum" in f.rule]
    assert f.count == 9 and f.pid is not None and f.offset is not None
    capsys.readouterr()
    assert main(["klv", "check", str(out), "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["ok"] is False and d["errors"] >= 1
    assert any("checksum" in x["rule"] and x["level"] == "error" for x in d["findings"])


def test_st0902_minimum_set_missing(tmp_path: Path) -> None:
    def thin(i: int, pts: int) -> bytes:  # no platform designation, sensor, frame centre...
        return encode_packet({3: "M1", 13: 50.0, 14: 4.0}, timestamp=1_797_163_200_000_000 + i)

    out = _insert(tmp_path, thin)
    (f,) = [f for f in check_stream(out).errors if f.rule.startswith("ST 0902 minimum")]
    missing = f.message.removeprefix("missing tags: ").split(", ")
    assert "3" not in missing and "13" not in missing and "14" not in missing
    assert {"5", "10", "11", "23", "24", "25|78", "48"} <= set(missing)


def test_st0102_items_missing_in_the_security_set(tmp_path: Path, telemetry: Path) -> None:
    # tag 48 with item 1 (classification) only: ST 0902 also wants items 2, 3, 12, 13, 22
    out = _insert(tmp_path, _source(telemetry, extra={48: Raw(b"\x01\x01\x01")}))
    (f,) = [f for f in check_stream(out).errors if "ST 0102 items" in f.rule]
    assert f.message.endswith("without ST 0102 item(s) 2, 3, 12, 13, 22")
    assert f.count == FRAMES


def test_precision_time_going_back(tmp_path: Path, telemetry: Path) -> None:
    good = _source(telemetry)

    def back(i: int, pts: int) -> bytes:
        p = decode_packet(good(i, pts))
        ts = p.timestamp - (2_000_000 if i == 20 else 0)  # one packet 2 s in the past
        return encode_packet(p, timestamp=ts)

    out = _insert(tmp_path, back)
    (f,) = [f for f in check_stream(out).errors if f.rule.startswith("ST 0601 tag 2")]
    assert f.rule == "ST 0601 tag 2: Precision Time Stamps increase" and f.count == 1


def _shift_klv_pts(data: bytearray, klv_pid: int, every: int) -> int:
    """Add one 90 kHz tick to the PTS of every ``every``-th KLV PES; returns how many."""
    n = shifted = 0
    for off in range(0, len(data), TS_PACKET_SIZE):
        b = data[off : off + 4]
        pid = ((b[1] & 0x1F) << 8) | b[2]
        if pid != klv_pid or not b[1] & 0x40:
            continue
        start = off + 4 + (1 + data[off + 4] if b[3] & 0x20 else 0)
        assert data[start : start + 4] == b"\x00\x00\x01\xfc" and data[start + 7] & 0x80
        n += 1
        if n % every:
            continue
        p = data[start + 9 : start + 14]
        pts = (((p[0] >> 1) & 7) << 30 | p[1] << 22 | (p[2] >> 1) << 15 | p[3] << 7 | p[4] >> 1) + 1
        data[start + 9 : start + 14] = bytes(
            [
                (p[0] & 0xF0) | ((pts >> 29) & 0x0E) | 1,
                (pts >> 22) & 0xFF,
                ((pts >> 14) & 0xFE) | 1,
                (pts >> 7) & 0xFF,
                ((pts << 1) & 0xFE) | 1,
            ]
        )
        shifted += 1
    return shifted


def test_sync_pts_not_aligned_with_its_frame(tmp_path: Path, telemetry: Path) -> None:
    out = _insert(tmp_path, _source(telemetry), mode="sync")
    data = bytearray(out.read_bytes())
    pid = read_klv(out).units[0].pid
    shifted = _shift_klv_pts(data, pid, every=3)
    assert shifted == FRAMES // 3
    bad = tmp_path / "shifted.ts"
    bad.write_bytes(bytes(data))
    (f,) = [f for f in check_stream(bad).errors if "PTS = the PTS of its video frame" in f.rule]
    assert f.message.startswith(f"{shifted} PES")


def test_psi_repetition_too_slow(tmp_path: Path, telemetry: Path) -> None:
    out = _insert(tmp_path, _source(telemetry), psi_interval=1.0)
    rules = _error_rules(out)
    assert rules.count("ST 1402: PAT and PMT more than 4 times a second") == 2  # PAT and PMT


def test_missing_sync_metadata_descriptor(tmp_path: Path, telemetry: Path) -> None:
    # a sync stream whose PMT entry lost its metadata_descriptor (tag 0x26 -> a user-private
    # tag, section CRC recomputed so that the PMT is still read)
    from gateway.klv.ts import TsDemuxer, crc32_mpeg2

    out = _insert(tmp_path, _source(telemetry), mode="sync")
    data = bytearray(out.read_bytes())
    (prog,) = TsDemuxer().feed_file(str(out)).programs.values()
    hits = 0
    for off in range(0, len(data), TS_PACKET_SIZE):
        pid = ((data[off + 1] & 0x1F) << 8) | data[off + 2]
        if pid != prog.pmt_pid:
            continue
        assert data[off + 1] & 0x40 and not data[off + 3] & 0x20  # one section, no AF
        sec = off + 5 + data[off + 4]  # after the pointer_field
        length = ((data[sec + 1] & 0x0F) << 8) | data[sec + 2]
        end = sec + 3 + length  # CRC in the last 4 bytes
        i = data.find(b"\x26\x09\x01\x00\xff\x4b\x4c\x56\x41", sec, end)
        assert i > 0
        data[i] = 0x80
        data[end - 4 : end] = crc32_mpeg2(bytes(data[sec : end - 4])).to_bytes(4, "big")
        hits += 1
    assert hits >= 10
    bad = tmp_path / "nodesc.ts"
    bad.write_bytes(bytes(data))
    rules = _error_rules(bad)
    assert "ST 1402 synchronous: metadata_descriptor with format_identifier KLVA" in rules
    assert not any("CRC" in r or "2.4.4" in r for r in rules)  # the PMT still read cleanly
