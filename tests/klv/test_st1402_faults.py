"""Damaged input streams do not stop insertion: faults are counted, video packets preserved."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from ts_helpers import packets, pid_packets, pyav_read, synth, video_pid

from gateway.klv.st0601 import encode_packet
from gateway.klv.st1402 import insert_klv, read_klv
from gateway.klv.ts import TS_PACKET_SIZE, TsDemuxer, packet_pids, split_packets

SRC = {"frames": 90}


def klv(i: int, pts: int) -> bytes:
    return encode_packet({3: f"F{i}", 13: 50.0}, timestamp=1_797_163_200_000_000 + i * 33_333)


def _insert(tmp_path: Path, data: bytes, mode: str = "sync") -> tuple[object, bytes, Path]:
    src = tmp_path / "in.ts"
    src.write_bytes(data)
    out = tmp_path / "out.ts"
    rep = insert_klv(src, out, klv, mode=mode)
    return rep, out.read_bytes(), out


def _recoverable_video(data: bytes, vpid: int) -> list[bytes]:
    block, _ = split_packets(data)
    return pid_packets(block.data, vpid)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_bit_flips(tmp_path: Path, mode: str) -> None:
    orig = synth("h264", **SRC).read_bytes()
    vpid = video_pid(orig)
    data = bytearray(orig)
    rng = random.Random(3)
    for _ in range(300):
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
    # and some faults that must be seen: a TEI, a damaged PMT CRC, a CC jump
    pk = packets(orig)
    pids = packet_pids(orig)
    pmt_i = next(i for i, p in enumerate(pids.tolist()) if p == 0x1000)
    data[pmt_i * 188 + 20] ^= 0xFF
    v = [i for i, p in enumerate(pids.tolist()) if p == vpid]
    data[v[10] * 188 + 1] |= 0x80  # transport_error_indicator
    data[v[20] * 188 + 3] ^= 0x05  # continuity counter
    rep, out, path = _insert(tmp_path, bytes(data), mode)
    assert rep.errors["counts"]["crc"] >= 1
    assert rep.errors["counts"]["transport_error"] >= 1
    assert rep.errors["counts"]["continuity"] >= 1
    assert pid_packets(out, vpid) == _recoverable_video(bytes(data), vpid)
    assert rep.klv_packets > 80
    assert len(pk) > 0
    assert pyav_read(path, decode=False)["types"] == ["video", "data"]


def test_lost_packets(tmp_path: Path) -> None:
    orig = synth("h264", **SRC).read_bytes()
    vpid = video_pid(orig)
    rng = random.Random(5)
    kept = [p for p in packets(orig) if rng.random() > 0.05]
    data = b"".join(kept)
    rep, out, _ = _insert(tmp_path, data)
    assert rep.errors["counts"]["continuity"] >= 5
    assert pid_packets(out, vpid) == pid_packets(data, vpid)
    assert rep.klv_packets >= 80


@pytest.mark.parametrize("cut", [0.5, 0.999])
def test_truncated(tmp_path: Path, cut: float) -> None:
    orig = synth("h264", **SRC).read_bytes()
    vpid = video_pid(orig)
    n = int(len(orig) * cut)
    n += 1 if n % TS_PACKET_SIZE == 0 else 0
    data = orig[:n]
    rep, out, path = _insert(tmp_path, data)
    assert rep.errors["counts"]["truncated_bytes"] == n % TS_PACKET_SIZE
    assert pid_packets(out, vpid) == pid_packets(data[: n - n % 188], vpid)
    assert pyav_read(path, decode=False)["video_packets"] > 0


def test_garbage_between_packets(tmp_path: Path) -> None:
    orig = synth("h264", **SRC).read_bytes()
    vpid = video_pid(orig)
    pk = packets(orig)
    rng = random.Random(9)
    spots = sorted(rng.sample(range(1, len(pk)), 12))
    parts = []
    last = 0
    for s in spots:
        parts += pk[last:s]
        parts.append(bytes(b for b in rng.randbytes(600) if b != 0x47)[: rng.randrange(1, 400)])
        last = s
    parts += pk[last:]
    rep, out, path = _insert(tmp_path, b"".join(parts))
    assert rep.errors["counts"]["sync_loss"] == 12
    assert pid_packets(out, vpid) == pid_packets(orig, vpid)  # nothing of the video lost
    assert rep.klv_packets == 90
    assert pyav_read(path)["decoded_frames"] == 90


@pytest.mark.parametrize("strip", [{0}, {0x1000}, {0, 0x1000}])
def test_missing_psi_is_synthesized(tmp_path: Path, strip: set[int]) -> None:
    orig = synth("h264", **SRC).read_bytes()
    vpid = video_pid(orig)
    data = b"".join(
        p
        for p, pid in zip(packets(orig), packet_pids(orig).tolist(), strict=True)
        if pid not in strip
    )
    rep, out, path = _insert(tmp_path, data)
    assert rep.synthesized_psi
    assert rep.video_pid == vpid and rep.video_codec == "H.264 video"
    assert pid_packets(out, vpid) == pid_packets(data, vpid)
    dem = TsDemuxer().feed_bytes(out)
    (prog,) = dem.programs.values()
    assert prog.video is not None and prog.video.pid == vpid and prog.pcr_pid == vpid
    av = pyav_read(path)
    assert (
        av["types"] == ["video", "data"] and av["decoded_frames"] == 90 and av["data_packets"] == 90
    )
    assert len(read_klv(path).units) == 90


def test_garbage_only_is_a_clear_error(tmp_path: Path) -> None:
    from gateway.errors import ValidationError

    src = tmp_path / "g.ts"
    src.write_bytes(random.Random(1).randbytes(10_000))
    with pytest.raises(ValidationError) as exc:
        insert_klv(src, tmp_path / "o.ts", klv)
    assert "no video" in str(exc.value)


def test_output_does_not_depend_on_chunking(tmp_path: Path) -> None:
    orig = synth("h264", **SRC).read_bytes()
    rng = random.Random(11)
    pk = packets(orig)
    damaged = b"".join(
        p + (rng.randbytes(rng.randrange(1, 200)) if i % 37 == 5 else b"")
        for i, p in enumerate(pk)
        if i % 53 != 7
    )
    src = tmp_path / "d.ts"
    src.write_bytes(damaged)
    for cbr in (False, True):
        outs = []
        for chunk in (3, 64, 8192):
            out = tmp_path / f"o{chunk}.ts"
            rep = insert_klv(src, out, klv, chunk_packets=chunk, probe_bytes=188 * 10, cbr=cbr)
            outs.append((out.read_bytes(), rep.errors["counts"]))
        assert outs[0] == outs[1] == outs[2]
