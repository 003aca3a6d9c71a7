"""DLI telemetry -> ST 0601 packets: per-frame packet building (state interpolation, Table
B2-5.1 mapping, frame geometry, encoding), MCAP reading, the telemetry CSV with computed
geometry, and insertion with MCAP telemetry.

Run: ``.venv/bin/python -m bench.bench_klv_telemetry [--frames N]``. Figures are per wall
second and per CPU second (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def _rate(n: int, fn) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    w, c = time.perf_counter() - w0, time.process_time() - c0
    return n / w, n / max(c, 1e-9)


def main(argv: list[str] | None = None) -> int:
    from gateway.klv.csv_source import write_telemetry_csv
    from gateway.klv.dli_mapping import DliPacketSource, csv_geometry_source
    from gateway.klv.st1402 import insert_klv
    from gateway.klv.synth import synth_flight, synth_video
    from gateway.klv.telemetry import (
        read_mcap_telemetry,
        synthetic_datagrams,
        synthetic_flight,
        write_dli_mcap,
    )

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=9000, help="frames of packets to build")
    args = ap.parse_args(argv)
    seconds = args.frames / 30.0
    flight = synthetic_flight(seconds + 1, rate_hz=10.0)
    dgs = synthetic_datagrams(flight)
    with tempfile.TemporaryDirectory() as d:
        mcap = os.path.join(d, "f.mcap")
        write_dli_mcap(mcap, [(int(t * 1e9), "tx", g) for t, g in dgs])
        holder: dict = {}
        r_w, r_c = _rate(len(dgs), lambda: holder.update(s=read_mcap_telemetry(mcap)))
        series = holder["s"]
        src = DliPacketSource(series)
        src(0, 0)  # warm-up (imports)
        p_w, p_c = _rate(args.frames, lambda: [src(i, i * 3000) for i in range(1, args.frames + 1)])
        # the telemetry CSV without geometry columns (``klv insert --telemetry FILE.csv``):
        # interpolation + frame centre / corners / slant range computed + encode, per frame
        csv = os.path.join(d, "t.csv")
        geo_cols = {"slant_range", "target_width", "frame_lat", "frame_lon", "frame_elev"}
        rows = [
            {k: v for k, v in r.items() if k not in geo_cols}
            for r in synth_flight(args.frames + 30, every=3)
        ]
        write_telemetry_csv(csv, rows)
        csrc = csv_geometry_source(csv)
        csrc(0, 0)  # warm-up
        c_w, c_c = _rate(
            args.frames, lambda: [csrc(i, i * 3000) for i in range(1, args.frames + 1)]
        )
        video = os.path.join(d, "v.ts")
        nframes = min(args.frames, 900)
        synth_video(video, frames=nframes, width=160, height=120, fps=30)
        out = os.path.join(d, "o.ts")
        i_w, i_c = _rate(
            nframes,
            lambda: insert_klv(video, out, DliPacketSource(series), mode="sync"),
        )
    print(
        f"MCAP read + decode: {r_w:,.0f} datagrams/s wall, {r_c:,.0f} /CPU s ({len(dgs)} datagrams)"
    )
    print(
        f"packet building (state + Table B2-5.1 + geometry + encode): {p_w:,.0f} packets/s wall, "
        f"{p_c:,.0f} /CPU s = {p_c / 30:,.0f}x real time at 30 fps"
    )
    print(
        f"CSV without geometry -> packets (interpolation + computed geometry + encode): "
        f"{c_w:,.0f} packets/s wall, {c_c:,.0f} /CPU s = {c_c / 30:,.0f}x real time at 30 fps"
    )
    print(
        f"klv insert with MCAP telemetry ({nframes} frames 160x120): {i_w:,.0f} frames/s wall, "
        f"{i_c:,.0f} /CPU s = {i_c / 30:,.0f}x real time"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
