"""ST 0601 codec benchmark, side by side in one run: this project, tstrans, stanag4609.

Same 26-item packet for everyone (tags 2, 3, 5-8, 10-25, 56, 64, 65, 1; 163 bytes):

* single-packet encode: ``encode_packet(dict)`` / tstrans ``encode_uas_datalink(record)`` /
  stanag4609 ``encode_uas_local_set(dict)``;
* single-packet decode to every value: ``decode_packet(b).values`` / tstrans
  ``decode_uas_datalink(b)`` (a full typed record) / stanag4609 ``decode_uas_local_set(b)``;
  plus our lazy decode (split + checksum, values converted on access) for information;
* the numpy batch path: ``encode_columns`` / ``decode_columns`` over ``--rows`` packets.

Every figure is the best of ``--repeat`` runs (the machine is shared; best-of is the least noisy).
Run: ``.venv/bin/python -m bench.bench_klv_codec [--n 20000] [--rows 1000000] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from gateway.klv.batch import decode_columns, encode_columns
from gateway.klv.st0601 import decode_packet, encode_packet

TS = 1_224_807_209_913_000
VALUES: dict[int, Any] = {
    2: TS,
    3: "MISSION01",
    5: 159.974,
    6: -0.43,
    7: 3.4,
    8: 147,
    10: "MQ1-B",
    11: "EO",
    12: "Geodetic WGS84",
    13: 60.1768,
    14: 128.4268,
    15: 14190.7,
    16: 144.57,
    17: 152.64,
    18: 160.72,
    19: -168.79,
    20: 176.87,
    21: 68590.98,
    22: 722.8,
    23: -10.5424,
    24: 29.1579,
    25: 3216.0,
    56: 140,
    64: 311.87,
    65: 19,
}


def _batch_columns(rows: int) -> dict[int, Any]:
    rng = np.random.default_rng(1)
    return {
        2: (TS + np.arange(rows, dtype=np.uint64) * np.uint64(33_333)),
        3: "MISSION01",
        5: rng.uniform(0, 360, rows),
        6: rng.uniform(-20, 20, rows),
        7: rng.uniform(-50, 50, rows),
        8: rng.integers(0, 256, rows).astype(np.float64),
        10: "MQ1-B",
        11: "EO",
        12: "Geodetic WGS84",
        13: rng.uniform(-90, 90, rows),
        14: rng.uniform(-180, 180, rows),
        15: rng.uniform(-900, 19000, rows),
        16: rng.uniform(0, 180, rows),
        17: rng.uniform(0, 180, rows),
        18: rng.uniform(0, 360, rows),
        19: rng.uniform(-180, 180, rows),
        20: rng.uniform(0, 360, rows),
        21: rng.uniform(0, 5e6, rows),
        22: rng.uniform(0, 10000, rows),
        23: rng.uniform(-90, 90, rows),
        24: rng.uniform(-180, 180, rows),
        25: rng.uniform(-900, 19000, rows),
        56: rng.integers(0, 256, rows).astype(np.float64),
        64: rng.uniform(0, 360, rows),
    }


def run(n: int, rows: int, repeat: int) -> dict[str, Any]:
    pkt = encode_packet(VALUES)
    res: dict[str, Any] = {
        "packet_bytes": len(pkt),
        "items": len(decode_packet(pkt)),
        "n": n,
        "rows": rows,
    }
    ours_vals = decode_packet(pkt).values
    for _ in range(3):  # warm the generated fast paths exactly as a stream would
        decode_packet(pkt)
    cases: dict[str, tuple[Callable[[], object], int]] = {
        "ours_encode": (lambda: encode_packet(VALUES), n),
        "ours_decode_all_values": (lambda: decode_packet(pkt).values, n),
        "ours_decode_lazy": (lambda: decode_packet(pkt), n),
    }
    try:
        from tstrans import klv as tk

        rec = tk.decode_uas_datalink(pkt)
        assert abs(rec.sensor_lat_deg - ours_vals[13]) < 1e-9
        assert decode_packet(tk.encode_uas_datalink(rec))[13] == ours_vals[13]
        cases["tstrans_encode"] = (lambda: tk.encode_uas_datalink(rec), n)
        cases["tstrans_decode"] = (lambda: tk.decode_uas_datalink(pkt), n)
    except ImportError:
        res["tstrans"] = "not installed"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from stanag4609.st0601 import decode_uas_local_set, encode_uas_local_set

        sv = dict(VALUES)
        assert decode_uas_local_set(pkt) is not None
        assert decode_packet(encode_uas_local_set(sv))[13] == ours_vals[13]
        m = max(200, n // 20)
        cases["stanag4609_encode"] = (lambda: encode_uas_local_set(sv), m)
        cases["stanag4609_decode"] = (lambda: decode_uas_local_set(pkt), m)
    except ImportError:
        res["stanag4609"] = "not installed"
    # interleaved: every repeat runs every case once, so load changes hit all of them alike
    best = dict.fromkeys(cases, float("inf"))
    best_cpu = dict.fromkeys(cases, float("inf"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(repeat):
            for name, (fn, count) in cases.items():
                t0, c0 = time.perf_counter(), time.process_time()
                for _ in range(count):
                    fn()
                best[name] = min(best[name], (time.perf_counter() - t0) / count)
                best_cpu[name] = min(best_cpu[name], (time.process_time() - c0) / count)
    for name, per in best.items():
        res[name] = 1.0 / per
        res[name + "_cpu"] = 1.0 / max(best_cpu[name], 1e-12)
    cols = _batch_columns(rows)
    best_e = best_d = cpu_e = cpu_d = float("inf")
    batch = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        batch = encode_columns(cols)
        best_e = min(best_e, time.perf_counter() - t0)
        cpu_e = min(cpu_e, time.process_time() - c0)
        t0, c0 = time.perf_counter(), time.process_time()
        dec_cols = decode_columns(batch)
        best_d = min(best_d, time.perf_counter() - t0)
        cpu_d = min(cpu_d, time.process_time() - c0)
        assert dec_cols.checksum_ok.all()
        del dec_cols
    assert batch is not None
    assert batch[rows // 2] == encode_packet(
        {t: (v[rows // 2].item() if isinstance(v, np.ndarray) else v) for t, v in cols.items()}
    )
    res["batch_encode"] = rows / best_e
    res["batch_decode"] = rows / best_d
    res["batch_encode_cpu"] = rows / cpu_e
    res["batch_decode_cpu"] = rows / cpu_d
    if "tstrans_decode" in res:
        res["decode_vs_tstrans"] = res["ours_decode_all_values"] / res["tstrans_decode"]
        res["encode_vs_tstrans"] = res["ours_encode"] / res["tstrans_encode"]
        res["decode_vs_tstrans_cpu"] = res["ours_decode_all_values_cpu"] / res["tstrans_decode_cpu"]
        res["encode_vs_tstrans_cpu"] = res["ours_encode_cpu"] / res["tstrans_encode_cpu"]
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.bench_klv_codec", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="packets per single-packet run")
    ap.add_argument("--rows", type=int, default=1_000_000, help="rows for the batch path")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    res = run(a.n, a.rows, a.repeat)
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(
        f"packet: {res['items']} items, {res['packet_bytes']} bytes; best of {a.repeat}; wall (CPU) pkt/s"
    )
    print(f"{'':24}{'encode':>22}{'decode':>22}")

    def row(label: str, enc: str | None, dec: str | None) -> None:
        def cell(k: str | None) -> str:
            if k is None or k not in res:
                return f"{'':>22}"
            return f"{res[k]:>11,.0f} ({res[k + '_cpu']:>8,.0f})"

        print(f"{label:24}{cell(enc)}{cell(dec)}")

    row("gateway (this project)", "ours_encode", "ours_decode_all_values")
    row("  lazy decode", None, "ours_decode_lazy")
    row("tstrans 0.8", "tstrans_encode", "tstrans_decode")
    row("stanag4609 0.4", "stanag4609_encode", "stanag4609_decode")
    row(f"batch, {a.rows:,} rows", "batch_encode", "batch_decode")
    if "decode_vs_tstrans" in res:
        print(
            f"decode {res['decode_vs_tstrans']:.1f}x ({res['decode_vs_tstrans_cpu']:.1f}x CPU) tstrans "
            f"[target >= 4x]; encode {res['encode_vs_tstrans']:.2f}x ({res['encode_vs_tstrans_cpu']:.2f}x CPU) "
            f"tstrans [>= 1x]; batch encode {res['batch_encode'] / 1e6:.2f} M/s "
            f"({res['batch_encode_cpu'] / 1e6:.2f} CPU), decode {res['batch_decode'] / 1e6:.2f} M/s "
            f"({res['batch_decode_cpu'] / 1e6:.2f} CPU) [>= 1 M/s]"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
