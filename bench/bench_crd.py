"""CRD import/export benchmark: a plan of N waypoints (default 5,000) exported to canonical CRD
XML and imported back (target: <= 2 s each, issue 3 part 9).

Run: ``.venv/bin/python -m bench.bench_crd [--waypoints N] [--repeat R] [--validate] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime, timedelta

from gateway.crd import dump_string, load_string
from gateway.model.geo import GeoPoint
from gateway.model.plan import (
    AirframeAction,
    AirframeFunction,
    AirframeState,
    Intent,
    Loiter,
    LoiterType,
    MissionPlan,
    PayloadAction,
    Route,
    RouteType,
    SensorPointingMode,
    Waypoint,
)

TARGET_S = 2.0


def make_plan(n: int) -> MissionPlan:
    t0 = datetime(2026, 6, 1, 6, 0, tzinfo=UTC)
    wps = []
    for i in range(n):
        wp = Waypoint(
            number=i + 1,
            position=GeoPoint(
                lat=50.0 + (i % 1000) * 1e-3, lon=4.0 + (i // 1000) * 1e-2 + i * 1e-6
            ),
            altitude_m=1500.0 + (i % 50),
            speed_mps=35.0,
            arrival_time=t0 + timedelta(seconds=30 * i),
            name=f"WP{i + 1}",
        )
        if i % 10 == 0:
            wp.loiter = Loiter(type=LoiterType.CIRCULAR, radius_m=800.0, duration_s=300.0)
        if i % 7 == 0:
            wp.payload_actions.append(
                PayloadAction(
                    pointing_mode=SensorPointingMode.LAT_LONG_SLAVED,
                    starepoint=GeoPoint(lat=wp.position.lat + 0.01, lon=wp.position.lon),
                    fov_h_deg=12.5,
                    payload="EO_IR_1",
                )
            )
        if i % 25 == 0:
            wp.airframe_actions.append(
                AirframeAction(function=AirframeFunction.STROBE_LIGHTS, state=AirframeState.TURN_ON)
            )
            wp.intents.append(
                Intent(
                    kind="IFF_INTENT", properties={"MODE3_CODE": "1200", "OPERATION_MODE": "NORMAL"}
                )
            )
        wps.append(wp)
    return MissionPlan(
        plan_id="BENCH",
        name=f"{n}-waypoint benchmark plan",
        routes=[Route(route_id="FLIGHT", type=RouteType.FLIGHT, waypoints=wps)],
    )


def _best(fn, repeat: int) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    best = float("inf")
    result = None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.bench_crd", description=__doc__)
    ap.add_argument("--waypoints", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--validate", action="store_true", help="also time schema validation")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    plan = make_plan(args.waypoints)
    export_s, xml = _best(lambda: dump_string(plan), args.repeat)
    assert isinstance(xml, str)
    import_s, back = _best(lambda: load_string(xml), args.repeat)
    ok = back == plan and dump_string(back) == xml  # type: ignore[arg-type]
    out: dict[str, object] = {
        "waypoints": args.waypoints,
        "bytes": len(xml.encode()),
        "export_s": round(export_s, 4),
        "import_s": round(import_s, 4),
        "round_trip_identical": ok,
        "target_s": TARGET_S,
    }
    if args.validate:
        from gateway.crd.validate import core_schema, validate_string

        core_schema()
        val_s, errors = _best(lambda: validate_string(xml), 1)
        out["validate_s"] = round(val_s, 4)
        out["valid"] = errors == []
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"CRD {args.waypoints} waypoints, {out['bytes']} bytes: export {export_s:.3f} s, "
            f"import {import_s:.3f} s (best of {args.repeat}; target <= {TARGET_S} s each); "
            f"round trip identical: {ok}"
            + (f"; schema validation {out['validate_s']} s" if args.validate else "")
        )
    passed = ok and export_s <= TARGET_S and import_s <= TARGET_S
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
