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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(repeat):
            for name, (fn, count) in cases.items():
                t0 = time.perf_counter()
                for _ in range(count):
                    fn()
                best[name] = min(best[name], (time.perf_counter() - t0) / count)
    for name, per in best.items():
        res[name] = 1.0 / per
    cols = _batch_columns(rows)
    best_e = best_d = float("inf")
    batch = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        batch = encode_columns(cols)
        best_e = min(best_e, time.perf_counter() - t0)
        t0 = time.perf_counter()
        dec_cols = decode_columns(batch)
        best_d = min(best_d, time.perf_counter() - t0)
        assert dec_cols.checksum_ok.all()
    assert batch is not None
    assert batch[rows // 2] == encode_packet(
        {t: (v[rows // 2].item() if isinstance(v, np.ndarray) else v) for t, v in cols.items()}
    )
    res["batch_encode"] = rows / best_e
    res["batch_decode"] = rows / best_d
    if "tstrans_decode" in res:
        res["decode_vs_tstrans"] = res["ours_decode_all_values"] / res["tstrans_decode"]
        res["encode_vs_tstrans"] = res["ours_encode"] / res["tstrans_encode"]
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
    print(f"packet: {res['items']} items, {res['packet_bytes']} bytes; best of {a.repeat}")
    print(f"{'':24}{'encode pkt/s':>14}{'decode pkt/s':>14}")
    print(
        f"{'gateway (this project)':24}{res['ours_encode']:>14,.0f}{res['ours_decode_all_values']:>14,.0f}"
    )
    print(f"{'  lazy decode':24}{'':>14}{res['ours_decode_lazy']:>14,.0f}")
    if "tstrans_encode" in res:
        print(f"{'tstrans 0.8':24}{res['tstrans_encode']:>14,.0f}{res['tstrans_decode']:>14,.0f}")
    if "stanag4609_encode" in res:
        print(
            f"{'stanag4609 0.4':24}{res['stanag4609_encode']:>14,.0f}{res['stanag4609_decode']:>14,.0f}"
        )
    print(
        f"{'batch (numpy)':24}{res['batch_encode']:>14,.0f}{res['batch_decode']:>14,.0f}  ({a.rows:,} rows)"
    )
    if "decode_vs_tstrans" in res:
        print(
            f"decode {res['decode_vs_tstrans']:.1f}x tstrans (target >= 4x), "
            f"encode {res['encode_vs_tstrans']:.2f}x tstrans (target >= 1x), "
            f"batch encode {res['batch_encode'] / 1e6:.2f} M pkt/s (target >= 1 M)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
