"""DLI mission upload over loopback UDP: upload + verification time of a 1,000-waypoint mission.

Run: ``.venv/bin/python -m bench.bench_dli_upload [--waypoints N] [--rounds R] [--json]``.
The VSM simulator runs as its own process (``python -m gateway.cli vsm-sim``); the CUCS
(:class:`gateway.dli_upload.protocol.UploadClient` driven by
:func:`gateway.dli_upload.transport.run_client`) runs here. Timed: from the first #1 to the
verified result (authorisation, capabilities, clear, every #13002-#13006/#13001 acknowledged,
Load Mission, #14000, download and comparison). Two links: clean, and 20 % loss of datagrams
in each direction (the simulator's ``--loss 0.2``, plus 5 % duplication and 5 % reordering).
Targets (issue 4): <= 1 s clean, <= 5 s at 20 % loss, verified by download.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

from gateway.dli_upload.mission import synthetic_plan
from gateway.dli_upload.protocol import ClientConfig, UploadClient
from gateway.dli_upload.transport import parse_udp_url, run_client

TARGETS = {"clean": 1.0, "loss20": 5.0}


def _start_vsm(extra: list[str]) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "gateway.cli", "vsm-sim", "--listen", "udp://127.0.0.1:0", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    if not line.startswith("listening "):
        proc.kill()
        raise RuntimeError(f"vsm-sim did not start: {line!r}")
    return proc, line.split(" ", 1)[1]


def run_case(n: int, extra: list[str], rounds: int, cfg: dict[str, Any]) -> dict[str, Any]:
    plan = synthetic_plan(n)
    times: list[float] = []
    stats: list[dict[str, Any]] = []
    ok = True
    for r in range(rounds):
        proc, url = _start_vsm([*extra, "--seed", str(r + 1)] if extra else extra)
        try:
            client = UploadClient(plan, ClientConfig(**cfg))
            t0 = time.perf_counter()
            res = run_client(client, parse_udp_url(url), timeout=60.0)
            dt = time.perf_counter() - t0
        finally:
            proc.terminate()
            proc.wait(timeout=10)
        ok = ok and res.ok and res.status == "verified"
        times.append(dt)
        s = res.stats
        stats.append(
            {
                "status": res.status,
                "seconds": round(dt, 4),
                "messages_sent": s.messages_sent,
                "datagrams_sent": s.datagrams_sent,
                "retransmissions": s.retransmissions,
                "download_rounds": s.download_rounds,
            }
        )
    return {
        "waypoints": n,
        "upload_messages": len(client.upload),
        "best_s": round(min(times), 4),
        "median_s": round(statistics.median(times), 4),
        "worst_s": round(max(times), 4),
        "all_verified": ok,
        "rounds": stats,
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_dli_upload", description=__doc__)
    ap.add_argument("--waypoints", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--rto", type=float, default=0.03, help="first retransmission timeout, s")
    ap.add_argument("--max-rto", type=float, default=0.2)
    ap.add_argument("--window", type=int, default=512)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(list(argv or []))
    cfg = {
        "rto": a.rto,
        "min_rto": a.rto,
        "max_rto": a.max_rto,
        "window": a.window,
        "max_retries": 30,
    }
    cases = {
        "clean": run_case(a.waypoints, [], a.rounds, cfg),
        "loss20": run_case(
            a.waypoints, ["--loss", "0.2", "--dup", "0.05", "--reorder", "0.05"], a.rounds, cfg
        ),
    }
    status = 0
    for name, c in cases.items():
        c["target_s"] = TARGETS[name]
        c["meets_target"] = c["all_verified"] and c["worst_s"] <= TARGETS[name]
        status = status or (0 if c["meets_target"] else 1)
    if a.json:
        json.dump({"config": cfg, "cases": cases}, sys.stdout, indent=2)
        print()
    else:
        for name, c in cases.items():
            print(
                f"{name:7s} {c['waypoints']} waypoints ({c['upload_messages']} messages): best {c['best_s']:.3f} s, "
                f"median {c['median_s']:.3f} s, worst {c['worst_s']:.3f} s; verified: {c['all_verified']}; "
                f"target <= {c['target_s']:g} s: {'met' if c['meets_target'] else 'MISSED'}"
            )
            for r in c["rounds"]:
                print(f"         {r}")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
