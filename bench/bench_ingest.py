"""Tasking ingest: a generated 10,000-mission ATO (and a 2,000-airspace ACO) into SQLite and
PostgreSQL, end to end through ``gateway.app.intake.ingest_text`` (split, parse, decode,
store in one transaction), with the stages timed on their own as well.

Run: ``.venv/bin/python -m bench.bench_ingest [--missions N] [--airspaces N] [--pg-url URL]
[--rounds R] [--json]``. PostgreSQL is measured when ``--pg-url`` or ``GATEWAY_TEST_PG_URL``
names a server (a scratch schema is created and dropped). Targets (issue 2 section 7): the
10,000-mission ATO stored in <= 10 s into SQLite and <= 15 s into PostgreSQL.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sqlalchemy import create_engine, text
from sqlalchemy.orm import Session

from bench.gen_adatp3 import generate_aco, generate_ato
from gateway.app.intake import adatp3_decoder, ingest_text
from gateway.store import open_database, save_message

TARGETS = {"sqlite": 10.0, "postgresql": 15.0}


def _pg_schema(base: str) -> tuple[str, Any]:
    schema = f"bench_{uuid.uuid4().hex[:10]}"
    eng = create_engine(base)
    with eng.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    sep = "&" if "?" in base else "?"

    def drop() -> None:
        with eng.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        eng.dispose()

    return f"{base}{sep}options=-csearch_path%3D{schema}", drop


def _measure(url: str, label: str, text_: str, kind: str) -> dict[str, Any]:
    """End-to-end ingest of ``text_`` into a fresh database, then the store stage alone (the
    same decoded message saved again under another hash) on the same database."""
    engine = open_database(url, migrate=True)
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        [res] = ingest_text(engine, text_, source=f"bench-{kind}", max_bytes=1 << 30)
        total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
        if res.status != "stored":
            raise SystemExit(f"bench: {kind} not stored: {res.status} {res.errors[:1]}")
        t0, c0 = time.perf_counter(), time.process_time()
        decoded, _ = adatp3_decoder(text_, None, False, 1 << 30)
        decode_s, decode_cpu = time.perf_counter() - t0, time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        with Session(engine) as s, s.begin():
            save_message(s, decoded, raw_text=text_ + "\n ", source="bench-store-only")
        store_s, store_cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        engine.dispose()
    return {
        "database": label,
        "message": kind,
        "bytes": len(text_),
        "missions": res.missions,
        "airspaces": res.airspaces,
        "ingest_s": round(total, 3),
        "ingest_cpu_s": round(total_cpu, 3),
        "parse_decode_s": round(decode_s, 3),
        "parse_decode_cpu_s": round(decode_cpu, 3),
        "store_s": round(store_s, 3),
        "store_cpu_s": round(store_cpu, 3),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.bench_ingest", description=__doc__)
    ap.add_argument("--missions", type=int, default=10_000)
    ap.add_argument("--airspaces", type=int, default=2_000)
    ap.add_argument("--pg-url", default=os.environ.get("GATEWAY_TEST_PG_URL"))
    ap.add_argument("--rounds", type=int, default=1, help="best of R rounds")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(list(argv) if argv is not None else None)

    ato = generate_ato(args.missions)
    aco = generate_aco(args.airspaces) if args.airspaces else None
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        targets: list[tuple[str, Any]] = []
        for i in range(args.rounds):
            targets.append(("sqlite", (f"sqlite:///{Path(tmp) / f'bench{i}.db'}", None)))
        if args.pg_url:
            for _ in range(args.rounds):
                targets.append(("postgresql", _pg_schema(args.pg_url)))
        best: dict[tuple[str, str], dict[str, Any]] = {}
        for label, (url, drop) in targets:
            try:
                for kind, txt in (("ato", ato), ("aco", aco)):
                    if txt is None:
                        continue
                    m = _measure(url, label, txt, kind)
                    key = (label, kind)
                    if key not in best or m["ingest_s"] < best[key]["ingest_s"]:
                        best[key] = m
            finally:
                if drop is not None:
                    drop()
        rows = list(best.values())
    status = 0
    for r in rows:
        target = TARGETS.get(r["database"]) if r["message"] == "ato" else None
        r["target_s"] = target
        r["ok"] = None if target is None else r["ingest_s"] <= target
        if r["ok"] is False:
            status = 1
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for r in rows:
            what = (
                f"{r['missions']} missions"
                if r["message"] == "ato"
                else f"{r['airspaces']} airspaces"
            )
            tgt = (
                f" (target <= {r['target_s']:.0f} s: {'ok' if r['ok'] else 'MISSED'})"
                if r["target_s"]
                else ""
            )
            print(
                f"{r['database']:<10} {r['message'].upper()} {what}, {r['bytes'] / 1e6:.1f} MB: "
                f"ingest {r['ingest_s']:.2f} s{tgt} (client CPU {r['ingest_cpu_s']:.2f} s); "
                f"parse+decode {r['parse_decode_s']:.2f} s (CPU {r['parse_decode_cpu_s']:.2f}), "
                f"store {r['store_s']:.2f} s (CPU {r['store_cpu_s']:.2f}); "
                f"load average {r['load_avg_1min']}"
            )
    return status


if __name__ == "__main__":
    sys.exit(main())
