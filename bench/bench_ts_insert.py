"""MPEG-TS KLV insertion throughput against a PyAV (libavformat) remux and a raw copy.

Makes a synthetic 8 Mbit/s H.264 stream (OpenCV frames + noise, libx264 through PyAV), then
times, on the same file, best of ``--repeat`` runs:

* raw copy: read the file, write it (the I/O floor);
* PyAV remux: ``av.open`` in, ``av.open`` out as mpegts, every packet muxed (no KLV added);
* gateway ``insert_klv`` sync (one ST 0601 packet per frame) and async, and the same with the
  telemetry CSV source (an ST 0601 encode per frame).

Targets (issue 5): insertion >= 1x the PyAV remux throughput, and >= 100x real time for an
8 Mbit/s stream.

Run: ``.venv/bin/python -m bench.bench_ts_insert [--seconds 10] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path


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


def best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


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


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="bench_ts_insert",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--seconds", type=int, default=10, help="length of the synthetic stream (default 10 s)"
    )
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--bitrate", type=int, default=8_000_000)
    ap.add_argument("--repeat", type=int, default=3)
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
        rows: list[tuple[str, float]] = []
        rows.append(("raw copy (read + write)", best(lambda: raw_copy(src, out), args.repeat)))
        rows.append(("PyAV remux (libavformat)", best(lambda: pyav_remux(src, out), args.repeat)))
        rows.append(
            (
                "insert_klv sync, 1 pkt/frame",
                best(lambda: insert_klv(src, out, cycle_packets([pkt]), mode="sync"), args.repeat),
            )
        )
        rows.append(
            (
                "insert_klv async, 1 pkt/frame",
                best(lambda: insert_klv(src, out, cycle_packets([pkt]), mode="async"), args.repeat),
            )
        )
        rows.append(
            (
                "insert_klv sync, CSV -> ST 0601",
                best(
                    lambda: insert_klv(src, out, csv_packet_source(table), mode="sync"), args.repeat
                ),
            )
        )
        remux = rows[1][1]
        print(f"\n{'path':36s} {'s':>8s} {'MB/s':>9s} {'x real time':>12s} {'x PyAV remux':>13s}")
        for name, t in rows:
            print(
                f"{name:36s} {t:8.3f} {size / 1e6 / t:9.1f} {duration / t:12.0f} {remux / t:13.2f}"
            )
        ins = rows[2][1]
        ok = remux / ins >= 1.0 and duration / ins >= 100
        print(
            f"\ntargets: insertion >= 1x PyAV remux ({remux / ins:.2f}x), >= 100x real time at {mbit:.1f} Mbit/s ({duration / ins:.0f}x): {'MET' if ok else 'NOT MET'}"
        )
        return 0 if ok else 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
