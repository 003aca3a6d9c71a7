"""Cost of each query of the service load test (bench/bench_service_load.py ``_run``) on a
filled SQLite database, through the FastAPI application in process (TestClient).

Run: ``.venv/bin/python -m bench.bench_service_queries [--messages 5000] [--repeat 30]
[--db-file PATH] [--json]``. The database gets the load test's seed data (users, the example
ATO and ACO, four approved plans) and then ``--messages`` generated messages
(``bench.bench_service_load._one(i)``: 3 ATOs of 3 missions for every ACO of 4 airspaces)
through ``gateway.app.intake.ingest_text``. ``--db-file`` keeps that database and reuses it
on the next run (filled only when missing). Each of the queries is then sent
``--repeat`` times (5 for the extra ``mission=U000001`` query, which matches one mission of
every generated ATO) after one warm-up request; reported: the median and the best of the wall
time and of the process CPU time per request, and the response size.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

QUERIES = (
    ("missions?mission", "/missions?mission={mission}"),
    # every generated ATO has missions U000000-U000002: thousands of versions in force
    ("missions?mission=U000001", "/missions?mission=U000001"),
    ("missions?geojson&bbox", "/missions?format=geojson&bbox=-117,36,-115,37&type=ISR"),
    ("plans", "/plans"),
    ("plans/{id}", "/plans/{plan}"),
    ("airspaces?active_at", "/airspaces?active_at=2026-12-13T12:00:00Z"),
    # (not in the load test) a small box: a few dozen of the ~5,000 airspaces
    ("airspaces?bbox", "/airspaces?bbox=-117,36,-115,37"),
)


def fill(url: str, n: int) -> dict[str, str]:
    from bench.bench_service_load import _one, _seed_data
    from gateway.app.intake import ingest_text
    from gateway.store import open_database

    tokens = _seed_data(url)
    eng = open_database(url)
    from sqlalchemy.orm import Session

    from gateway.store import list_mission_records

    with Session(eng) as s:  # the load test queries the example ATO's missions
        demo = [r.mission.mission_number for r in list_mission_records(s, raw_sets=False)]
    tokens["missions"] = ",".join(demo)
    for i in range(n):
        ingest_text(eng, _one(i), source=f"bench-{i}")
    eng.dispose()
    return tokens


def measure(url: str, tokens: dict[str, str], repeat: int) -> dict[str, Any]:
    from fastapi.testclient import TestClient

    from gateway.service.app import create_app
    from gateway.service.settings import Settings

    home = Path(url.removeprefix("sqlite:///")).parent
    app = create_app(Settings(db_url=url, home=home))
    h = {"Authorization": f"Bearer {tokens['viewer']}"}
    out: dict[str, Any] = {}
    with TestClient(app) as c:
        missions = tokens["missions"].split(",")
        plans = [p["plan_id"] for p in c.get("/plans", headers=h).json()]
        out["missions_in_force"] = len(c.get("/missions", headers=h).json())
        for name, pattern in QUERIES:
            walls, cpus, size = [], [], 0
            n = min(repeat, 5) if "=U" in name else repeat
            for k in range(n + 1):
                url_k = pattern.format(
                    mission=missions[k % len(missions)], plan=plans[k % len(plans)]
                )
                w0, c0 = time.perf_counter(), time.process_time()
                r = c.get(url_k, headers=h)
                w1, c1 = time.perf_counter(), time.process_time()
                assert r.status_code == 200, (url_k, r.status_code, r.text[:300])
                if k:  # the first one warms up (and fills any cache)
                    walls.append((w1 - w0) * 1000)
                    cpus.append((c1 - c0) * 1000)
                    size = len(r.content)
            out[name] = {
                "wall_median_ms": round(statistics.median(walls), 2),
                "wall_best_ms": round(min(walls), 2),
                "cpu_median_ms": round(statistics.median(cpus), 2),
                "cpu_best_ms": round(min(cpus), 2),
                "bytes": size,
            }
    app.state.engine.dispose()
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_service_queries", description=__doc__)
    p.add_argument("--messages", type=int, default=5000)
    p.add_argument("--repeat", type=int, default=30)
    p.add_argument("--db-file", default=None, help="keep / reuse the filled SQLite file here")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="gw-q-") as tmp:
        path = Path(args.db_file) if args.db_file else Path(tmp) / "home" / "gateway.db"
        path.parent.mkdir(parents=True, exist_ok=True)
        url = f"sqlite:///{path}"
        tok = path.with_suffix(".tokens.json")
        t0 = time.perf_counter()
        if path.exists() and tok.exists():
            tokens = json.loads(tok.read_text())
            from gateway.store import open_database

            open_database(url).dispose()  # (migrates a kept file to the current schema)
        else:
            tokens = fill(url, args.messages)
            tok.write_text(json.dumps(tokens))
        fill_s = time.perf_counter() - t0
        rep = measure(url, tokens, args.repeat)
    rep["messages"] = args.messages
    rep["fill_s"] = round(fill_s, 1)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print(
            f"SQLite, {args.messages} messages ({rep['missions_in_force']} missions in force), "
            f"fill {rep['fill_s']} s; per request, median / best of {args.repeat}:"
        )
        for name, _ in QUERIES:
            v = rep[name]
            print(
                f"  {name:<24} wall {v['wall_median_ms']:>8} / {v['wall_best_ms']:>8} ms   "
                f"CPU {v['cpu_median_ms']:>8} / {v['cpu_best_ms']:>8} ms   {v['bytes']} B"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
