"""PSI repetition of the KLV inserter whatever the frame rate: PAT/PMT are paced by packet count
at the PCR-measured rate between frames, not only at frame starts.

The intervals are measured as ``gateway klv check`` does: each PAT/PMT packet's time is
interpolated linearly between the PCRs of the output by byte offset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import corpus_file

from gateway.klv.conformance import check_stream
from gateway.klv.st0601 import encode_packet
from gateway.klv.st1402 import insert_klv, read_klv
from gateway.klv.synth import synth_video
from gateway.klv.ts import PCR_CLOCK, TS_PACKET_SIZE, TsDemuxer

#: The pacing is causal: the packet gap comes from the slowest of the last few PCR intervals
#: (output places per second) and is applied to the next ones. A PCR interval slower than all
#: of those (a P-frame after I-frames when PCRs are 0.5-1 s apart, as in these inputs) stretches
#: one repetition by its rate ratio; measured worst case 1.10x on the 2 frames/s stream below,
#: 1.00x on KWIVER's. 20 % covers that with room, and is still far under the input's 0.5 s.
TOLERANCE = 0.2


def frame_packet(index: int, pts: int) -> bytes:
    return encode_packet({3: f"F{index}", 13: 50.0}, timestamp=1_700_000_000_000_000 + index)


def psi_max_intervals(path: Path) -> dict[str, float]:
    """Worst PAT and PMT interval (s) of the video program, by PCR interpolation."""
    r = read_klv(path)
    dem = r.demuxer
    (prog,) = [p for p in r.programs if p.video is not None]
    pcrs = [(o, v) for o, p, v in dem.pcrs if p == prog.pcr_pid]
    assert len(pcrs) >= 2
    po = np.array([o for o, _ in pcrs], dtype=np.float64)
    pt = np.array([v for _, v in pcrs], dtype=np.float64) / PCR_CLOCK
    assert (np.diff(pt) > 0).all()
    out = {}
    for label, pid in (("PAT", 0), ("PMT", prog.pmt_pid)):
        offs = np.array(dem.psi_offsets[pid], dtype=np.float64)
        inside = offs[(offs >= po[0]) & (offs <= po[-1])]
        at = np.concatenate(([pt[0]], np.interp(inside, po, pt), [pt[-1]]))
        out[label] = float(np.diff(at).max())
    return out


def assert_video_untouched(src: Path, out: Path, video_pid: int) -> None:
    def video(data: bytes) -> list[bytes]:
        pk = [data[i : i + TS_PACKET_SIZE] for i in range(0, len(data), TS_PACKET_SIZE)]
        return [p for p in pk if ((p[1] & 0x1F) << 8 | p[2]) == video_pid]

    assert video(src.read_bytes()) == video(out.read_bytes())


def psi_findings(path: Path) -> list[str]:
    rep = check_stream(path)
    return [f.message for f in rep.errors if f.rule.startswith("ST 1402: PAT and PMT")]


@pytest.fixture(scope="module")
def two_fps(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """6 s of 2 frames/s H.264 (about 0.35 Mbit/s): PCR only with the frames, every 0.5 s."""
    path = tmp_path_factory.mktemp("psi") / "2fps.ts"
    synth_video(path, frames=12, fps=2, gop=4, width=320, height=240, noise=8, bitrate=500_000)
    return path


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("psi_interval", [0.1, 0.2])
def test_psi_interval_holds_at_two_frames_per_second(
    two_fps: Path, tmp_path: Path, mode: str, psi_interval: float
) -> None:
    # the input itself repeats PAT/PMT only about every 0.5 s
    before = psi_max_intervals(two_fps)
    assert before["PAT"] > 0.4
    out = tmp_path / "o.ts"
    rep = insert_klv(two_fps, out, frame_packet, mode=mode, psi_interval=psi_interval)
    assert rep.frames == 12 and rep.klv_packets == 12
    got = psi_max_intervals(out)
    assert got["PAT"] <= psi_interval * (1 + TOLERANCE), got
    assert got["PMT"] <= psi_interval * (1 + TOLERANCE), got
    # and not wastefully often: at most ~2.5x the asked rate over the 5.5 s between PCRs
    n_pat = len(TsDemuxer().feed_file(str(out)).psi_offsets[0])
    assert n_pat <= 2.5 * 6 / psi_interval
    assert rep.video_pid is not None
    assert_video_untouched(two_fps, out, rep.video_pid)
    dem = TsDemuxer().feed_file(str(out))
    assert dem.errors.total == 0  # continuity counters and CRCs valid on every PID
    chk = check_stream(out)
    assert psi_findings(out) == []
    # what is left is the input's own PCR spacing (0.5 s: not the inserter's to change) and the
    # test packet's missing ST 0601 tags
    assert {f.rule for f in chk.errors} <= {
        "ISO/IEC 13818-1 2.7.2: PCR every <= 100 ms",
        *(f.rule for f in chk.errors if "0601" in f.rule or "0902" in f.rule),
    }


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_psi_interval_holds_on_kwiver_one_frame_per_second(tmp_path: Path, mode: str) -> None:
    src = corpus_file("klv", "kwiver_aphill_klv_10s.ts")  # skips when the corpora are absent
    out = tmp_path / "o.ts"
    rep = insert_klv(src, out, frame_packet, mode=mode, psi_interval=0.1)
    assert rep.frames == 10
    got = psi_max_intervals(out)
    assert got["PAT"] <= 0.1 * (1 + TOLERANCE), got
    assert got["PMT"] <= 0.1 * (1 + TOLERANCE), got
    assert rep.video_pid is not None
    assert_video_untouched(Path(src), out, rep.video_pid)
    assert TsDemuxer().feed_file(str(out)).errors.total == 0
    assert psi_findings(out) == []
    chk = check_stream(out)
    # the input's PCR every 1 s is the one transport fault left, inherited, not added (and the
    # test packet lacks the ST 0902 minimum set)
    rules = [f.rule for f in chk.errors if not f.rule.startswith("ST 0902")]
    assert rules == ["ISO/IEC 13818-1 2.7.2: PCR every <= 100 ms"]


def test_cbr_mode_still_adds_nothing_at_low_frame_rate(two_fps: Path, tmp_path: Path) -> None:
    """CBR keeps its promise (the output packet count of a stream without null packets only
    grows by what found no slot); its PSI stays at frame starts and the input's PSI slots."""
    out = tmp_path / "o.ts"
    rep = insert_klv(two_fps, out, frame_packet, mode="sync", cbr=True)
    dem = TsDemuxer().feed_file(str(out))
    assert dem.errors.total == 0
    # every added packet is one that found no slot in time (counted), none from PSI pacing
    assert rep.output_packets == rep.input_packets + rep.cbr_overflow_packets
    assert out.stat().st_size == rep.output_packets * TS_PACKET_SIZE
    assert rep.video_pid is not None
    assert_video_untouched(two_fps, out, rep.video_pid)
