"""MPEG-TS KLV insertion throughput, side by side in one run with tstrans, a PyAV (libavformat)
remux and a raw copy (issue 11 §5).

Makes a synthetic 1080p H.264 stream (OpenCV frames + noise, libx264 through PyAV), then times
these paths on the same file, in ``--rounds`` rounds; in each round the paths take turns
(``--repeat`` turns, the order rotated from round to round) and each path's best CPU time of
the round is kept:

* raw copy: read the file, write it (the I/O floor);
* PyAV remux: ``av.open`` in, ``av.open`` out as mpegts, every packet muxed (no KLV added);
* tstrans: its ``Demuxer`` to its ``Muxer`` (Rust), the video re-muxed on the wire and one
  synchronous KLV packet pushed per frame (the same prepared ST 0601 packet as ours);
* gateway ``insert_klv`` sync (one prepared ST 0601 packet per frame) and async, and the same
  with the telemetry CSV source (an ST 0601 encode per frame).

Targets (issue 11): insertion with prepared packets (sync and async) >= 1.5x the faster of
tstrans and the PyAV remux, >= 1x with the CSV-to-ST 0601 path; the fraction of the raw copy is
printed. A path takes 13-40 ms of CPU here, so one ratio is mostly noise: each ratio is taken
per round (against the faster rival of the same round) and given as the median and range over
the rounds; a target is met when its median is.

Run: ``.venv/bin/python -m bench.bench_ts_insert [--seconds 10] [--rounds 7] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def make_input(path: Path, seconds: int, width: int, height: int, bitrate: int) -> float:
    from gateway.klv.synth import synth_video

    info = synth_video(
        path,
        frames=seconds * 30,
        width=width,
        height=height,
        fps=30,
        codec="h264",
        gop=30,
        bitrate=bitrate,
        noise=24,
    )
    return info.duration_s


def interleaved(
    paths: dict[str, Callable[[], object]], rounds: int, repeat: int
) -> dict[str, list[tuple[float, float]]]:
    """Per path, per round: (best wall time, best CPU time) of the round. In a round the paths
    run in turn ``repeat`` times, starting one path further on each round, so that a slow
    stretch of the machine falls on every path alike."""
    names = list(paths)
    res: dict[str, list[tuple[float, float]]] = {n: [] for n in names}
    for r in range(rounds):
        order = names[r % len(names) :] + names[: r % len(names)]
        walls: dict[str, list[float]] = {n: [] for n in names}
        cpus: dict[str, list[float]] = {n: [] for n in names}
        for _ in range(repeat):
            for n in order:
                t0, c0 = time.perf_counter(), time.process_time()
                paths[n]()
                walls[n].append(time.perf_counter() - t0)
                cpus[n].append(time.process_time() - c0)
        for n in names:
            res[n].append((min(walls[n]), min(cpus[n])))
    return res


def spread(xs: list[float], *, pct: bool = False) -> str:
    """Median (min-max) of ``xs``, as ratios or (``pct``) as percentages."""
    f = ".1%" if pct else ".2f"
    return f"{statistics.median(xs):{f}} ({min(xs):{f}}-{max(xs):{f}})"


def raw_copy(src: Path, dst: Path) -> None:
    with open(src, "rb") as f, open(dst, "wb") as g:
        g.write(f.read())


def pyav_remux(src: Path, dst: Path) -> None:
    import av

    with av.open(str(src)) as inp, av.open(str(dst), "w", format="mpegts") as out:
        streams = {}
        for s in inp.streams:
            if s.type in ("video", "data"):
                streams[s.index] = (
                    out.add_stream_from_template(s)
                    if s.type == "video"
                    else out.add_data_stream(s.codec_context.name if s.codec_context else "klv")
                )
        for pkt in inp.demux(*[inp.streams[i] for i in streams]):
            if pkt.dts is None:
                continue
            pkt.stream = streams[pkt.stream.index]
            out.mux(pkt)


def tstrans_insert(src: Path, dst: Path, klv: bytes) -> int:
    """tstrans Demuxer -> Muxer: the first program's video re-muxed as demuxed (wire bytes, PTS,
    DTS), one synchronous KLV packet (stream_type 0x15) pushed per frame. Returns frames."""
    import tstrans.mpegts as tm
    from tstrans.mpegts import DemuxEvent

    dem = tm.Demuxer()
    mux: Any = None
    vh: Any = None
    kh: Any = None
    buf = bytearray(188 * 4096)
    frames = 0
    with open(src, "rb") as f, open(dst, "wb") as g:

        def drain() -> None:
            while k := mux.pull(buf):
                g.write(memoryview(buf)[:k])

        def handle(ev: Any) -> None:
            nonlocal mux, vh, kh, frames
            if isinstance(ev, DemuxEvent.ProgramMap) and mux is None:
                prog = ev.programs[0]
                video = next(s for s in prog.streams if str(s.kind).endswith("VIDEO"))
                b = tm.MuxerProgramConfigBuilder(prog.program_number, prog.pmt_pid)
                b.add_video(video.pid, video.codec)
                b.add_klv(0x1F0, tm.KlvStreamType.SYNCHRONOUS_METADATA, carries_pts=True)
                mux = tm.Muxer(tm.MuxerConfig.builder().add_program(b.build()).build())
                vh, kh = mux.video_stream_handle(0), mux.klv_stream_handle(0)
            elif isinstance(ev, DemuxEvent.Video) and mux is not None:
                mux.push_klv_to(kh, klv, pts=ev.pts)
                mux.push_video_wire_to(
                    vh, ev.raw, pts=ev.pts, dts=ev.dts, key_frame=ev.random_access_indicator
                )
                frames += 1
                drain()

        while chunk := f.read(188 * 8192):
            dem.feed(chunk)
            for ev in iter(dem.next_event, None):
                handle(ev)
        dem.flush()
        for ev in iter(dem.next_event, None):
            handle(ev)
        if mux is not None:
            drain()
    return frames


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="bench_ts_insert",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--seconds", type=int, default=10, help="length of the synthetic stream (default 10 s)"
    )
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--bitrate", type=int, default=8_000_000)
    ap.add_argument(
        "--rounds", type=int, default=7, help="rounds; the ratios are per round (default 7)"
    )
    ap.add_argument(
        "--repeat", type=int, default=5, help="turns of each path per round, best kept (default 5)"
    )
    ap.add_argument(
        "--input", type=Path, default=None, help="use this TS instead of a synthetic one"
    )
    args = ap.parse_args(argv)

    from gateway.klv.csv_source import csv_packet_source, read_telemetry_csv, write_telemetry_csv
    from gateway.klv.st0601 import encode_packet
    from gateway.klv.st1402 import cycle_packets, insert_klv
    from gateway.klv.synth import synth_flight
    from gateway.klv.ts import PCR_CLOCK, TsDemuxer

    tmp = Path(tempfile.mkdtemp(prefix="bench-ts-"))
    try:
        src = args.input or tmp / "in.ts"
        if args.input is None:
            t0 = time.perf_counter()
            make_input(src, args.seconds, args.width, args.height, args.bitrate)
            print(
                f"made {src.name}: {args.width}x{args.height}, {args.seconds} s in {time.perf_counter() - t0:.1f} s",
                flush=True,
            )
        size = os.path.getsize(src)
        dem = TsDemuxer(payload_pids=set()).feed_file(str(src))
        pcrs = [v for _o, _p, v in dem.pcrs]
        duration = (pcrs[-1] - pcrs[0]) / PCR_CLOCK if len(pcrs) > 1 else len(dem.frames) / 30
        mbit = size * 8 / 1e6 / duration
        print(
            f"input: {size / 1e6:.1f} MB, {duration:.1f} s, {mbit:.2f} Mbit/s, {len(dem.frames)} frames"
        )
        pkt = encode_packet(
            {
                5: 159.97,
                6: -0.43,
                7: 3.4,
                13: 60.17,
                14: 128.42,
                15: 14190.7,
                16: 144.5,
                17: 152.6,
                18: 160.7,
                19: -168.8,
                20: 176.8,
                21: 68590.9,
                22: 722.8,
                23: -10.54,
                24: 29.16,
                25: 3216.0,
            },
            timestamp=1_797_163_200_000_000,
        )
        csv = tmp / "t.csv"
        write_telemetry_csv(csv, synth_flight(len(dem.frames) + 30))
        table = read_telemetry_csv(csv)
        out = tmp / "out.ts"
        copy_n, pyav_n, ts_n = "raw copy (read + write)", "PyAV remux (libavformat)", "tstrans"
        sync_n, async_n = "insert_klv sync, 1 pkt/frame", "insert_klv async, 1 pkt/frame"
        csv_n = "insert_klv sync, CSV -> ST 0601"
        paths: dict[str, Callable[[], object]] = {
            copy_n: lambda: raw_copy(src, out),
            pyav_n: lambda: pyav_remux(src, out),
        }
        try:
            import tstrans  # noqa: F401

            ts_n = "tstrans Demuxer->Muxer, 1 KLV/frame"
            paths[ts_n] = lambda: tstrans_insert(src, out, pkt)
        except ImportError:
            print("tstrans not installed: its row is left out")
        paths[sync_n] = lambda: insert_klv(src, out, cycle_packets([pkt]), mode="sync")
        paths[async_n] = lambda: insert_klv(src, out, cycle_packets([pkt]), mode="async")
        paths[csv_n] = lambda: insert_klv(src, out, csv_packet_source(table), mode="sync")
        res = interleaved(paths, args.rounds, args.repeat)
        # ratios on CPU time: every path is one thread, and on a shared machine wall time
        # mostly measures the neighbours (both are printed); each round's ratio is against
        # the faster rival of that round
        cpu = {n: [c for _w, c in v] for n, v in res.items()}
        rivals = [n for n in paths if n in (pyav_n, ts_n)]
        fastest = [min(cpu[n][r] for n in rivals) for r in range(args.rounds)]
        x_rival = {n: [f / c for f, c in zip(fastest, cpu[n], strict=True)] for n in paths}
        of_copy = {n: [a / c for a, c in zip(cpu[copy_n], cpu[n], strict=True)] for n in paths}
        print(
            f"\n{args.rounds} rounds x best of {args.repeat}; CPU and wall: best / median of the "
            "rounds' bests; ratios (CPU, per round): median (range)"
        )
        print(
            f"{'path':36s} {'CPU ms':>11s} {'wall ms':>11s} {'MB/s CPU':>9s} "
            f"{'x faster rival':>18s} {'of raw copy':>18s}"
        )
        for n in paths:
            c, w = cpu[n], [w for w, _c in res[n]]
            print(
                f"{n:36s} {min(c) * 1e3:5.1f}/{statistics.median(c) * 1e3:5.1f} "
                f"{min(w) * 1e3:5.1f}/{statistics.median(w) * 1e3:5.1f} "
                f"{size / 1e6 / statistics.median(c):9.1f} {spread(x_rival[n]):>18s} "
                f"{spread(of_copy[n], pct=True):>18s}"
            )
        med = {n: statistics.median(x_rival[n]) for n in (sync_n, async_n, csv_n)}
        ok = med[sync_n] >= 1.5 and med[async_n] >= 1.5 and med[csv_n] >= 1.0
        print(
            f"\ntargets (CPU, medians of the rounds): prepared packets >= 1.5x the faster of "
            f"PyAV/tstrans (sync {spread(x_rival[sync_n])}x, async {spread(x_rival[async_n])}x), "
            f"CSV path >= 1x ({spread(x_rival[csv_n])}x); sync insertion at "
            f"{statistics.median(of_copy[sync_n]):.1%} of a raw copy: {'MET' if ok else 'NOT MET'}"
        )
        return 0 if ok else 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
