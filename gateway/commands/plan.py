"""``gateway plan``: mission plans: import, build from tasking, deconflict, approve, export.

Plans live in the mission database as versions (draft -> submitted -> approved | rejected;
see gateway.app.plans). Users are named by ``--user NAME``, else ``$GATEWAY_USER``, else the
login name; the approver must not be the author unless ``--allow-self-approval`` (or
``$GATEWAY_ALLOW_SELF_APPROVAL=1``).
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime
from typing import Any

from gateway.commands._util import add_json_flag, db_url, print_json, to_jsonable
from gateway.errors import ValidationError


def _user(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--user", metavar="NAME", help="who acts (default: $GATEWAY_USER, else the login name)"
    )


def _version(p: argparse.ArgumentParser) -> None:
    p.add_argument("--version", type=int, metavar="N", help="plan version (default: newest)")


def _plan_id(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan_id", type=int, metavar="ID", help="plan id (see `gateway plan list`)")


def _check_opts(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--uav-usage",
        default="UAV",
        metavar="WORD",
        help="ACM USE: word that admits this vehicle (default UAV)",
    )
    p.add_argument(
        "--terrain-m",
        type=float,
        default=0.0,
        metavar="M",
        help="assumed ground elevation for AGL/SFC limits (default 0 m MSL)",
    )
    p.add_argument(
        "--geoid-m",
        type=float,
        default=0.0,
        metavar="M",
        help="geoid undulation N for WGS-84 heights (default 0)",
    )
    p.add_argument(
        "--margin-m", type=float, default=0.0, metavar="M", help="vertical safety margin"
    )
    p.add_argument("--buffer-m", type=float, default=0.0, metavar="M", help="lateral safety margin")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plan",
        help="mission plans: import, from-mission, check, submit/approve/reject, export",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="plan_command", metavar="ACTION", required=True)

    imp = sub.add_parser(
        "import",
        help="store a CRD (.xml), QGroundControl .plan or Mission Planner .waypoints file",
    )
    imp.add_argument("file", metavar="FILE")
    imp.add_argument("--plan", type=int, metavar="ID", help="as a new version of this plan")
    imp.add_argument(
        "--validate",
        action="store_true",
        help="CRD input: refuse it (nothing stored) unless it is valid against the core and "
        "UAS custom-tag schemas (errors with line and schema path)",
    )
    imp.add_argument(
        "--flatten-transitions",
        action="store_true",
        help="CRD input: turn nested TRANSITION paths into waypoints of their route",
    )
    from gateway.crd import DEFAULT_LIMITS

    imp.add_argument(
        "--max-bytes",
        type=int,
        default=DEFAULT_LIMITS.max_bytes,
        metavar="N",
        help=f"refuse a file over N bytes (default {DEFAULT_LIMITS.max_bytes})",
    )
    imp.add_argument(
        "--max-depth",
        type=int,
        default=DEFAULT_LIMITS.max_depth,
        metavar="N",
        help=f"refuse XML nested deeper than N (default {DEFAULT_LIMITS.max_depth})",
    )
    _user(imp)
    add_json_flag(imp)
    imp.set_defaults(func=run_import)

    fm = sub.add_parser("from-mission", help="draft a plan for an ATO mission of the database")
    fm.add_argument("mission_number", metavar="MSN")
    fm.add_argument("--plan", type=int, metavar="ID", help="as a new version of this plan")
    fm.add_argument("--speed-kt", type=float, help="planning true airspeed (default 78 kt)")
    fm.add_argument("--altitude-ft", type=float, help="mission altitude when the ATO gives none")
    fm.add_argument(
        "--start", metavar="ISO", help="start time when the ATO gives none (ISO 8601, UTC)"
    )
    fm.add_argument(
        "--place",
        action="append",
        default=[],
        metavar="NAME=LAT,LON",
        help="position of a DEPLOC/ARRLOC place (repeatable), e.g. ETAR=49.4369,7.6003",
    )
    fm.add_argument(
        "--places",
        metavar="FILE",
        help="positions of places: CSV lines NAME,LAT,LON (or a JSON object NAME: [LAT, LON])",
    )
    _user(fm)
    add_json_flag(fm)
    fm.set_defaults(func=run_from_mission)

    ck = sub.add_parser(
        "check",
        help="4-D deconfliction against the ACO airspaces (exit 1 on blocking conflicts)",
    )
    _plan_id(ck)
    _version(ck)
    _check_opts(ck)
    add_json_flag(ck)
    ck.set_defaults(func=run_check)

    for name, helptext in (
        ("submit", "submit a draft for approval (freezes its content)"),
        ("approve", "approve a submitted version (not by its author)"),
        ("reject", "reject a submitted version"),
    ):
        sp = sub.add_parser(name, help=helptext)
        _plan_id(sp)
        _version(sp)
        _user(sp)
        if name != "submit":
            sp.add_argument("--reason", metavar="TEXT", help="reason, kept with the version")
        if name == "approve":
            sp.add_argument(
                "--allow-self-approval",
                action="store_true",
                default=None,
                help="let the author approve (default: refused)",
            )
        add_json_flag(sp)
        sp.set_defaults(func=run_transition, action=name)

    rv = sub.add_parser("revise", help="new draft from the newest version (after a rejection)")
    _plan_id(rv)
    _user(rv)
    add_json_flag(rv)
    rv.set_defaults(func=run_revise)

    sh = sub.add_parser("show", help="a plan, its versions and one version's content")
    _plan_id(sh)
    _version(sh)
    sh.add_argument("--crd", action="store_true", help="print the version's CRD text")
    add_json_flag(sh)
    sh.set_defaults(func=run_show)

    ls = sub.add_parser("list", help="one line (or JSON object) per plan")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)

    ex = sub.add_parser(
        "export",
        help="write CRD (approved versions only), KML, GeoJSON or a PNG map",
    )
    _plan_id(ex)
    _version(ex)
    ex.add_argument("--format", "-f", required=True, choices=["crd", "kml", "geojson", "png"])
    ex.add_argument("-o", "--output", required=True, metavar="OUT")
    ex.add_argument("--uav-usage", default="UAV", metavar="WORD")
    add_json_flag(ex)
    ex.set_defaults(func=run_export)


def _engine(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from gateway.store import open_database

    return open_database(db_url(args))


def _print_ref(args: argparse.Namespace, ref: Any, verb: str) -> None:
    if args.json:
        print_json(ref)
        return
    print(
        f"plan {ref.plan_id} version {ref.version}: {ref.status} "
        f"(sha256 {ref.content_sha256[:16]}...) [{verb}]"
    )
    for n in ref.notes:
        print(f"  note: {n}")


def run_import(args: argparse.Namespace) -> int:
    from gateway.app import plans
    from gateway.crd import DEFAULT_LIMITS, Limits

    limits = Limits(
        max_bytes=args.max_bytes,
        max_depth=args.max_depth,
        max_elements=DEFAULT_LIMITS.max_elements,
    )
    engine = _engine(args)
    try:
        ref = plans.import_file(
            engine,
            args.file,
            user=args.user,
            plan_id=args.plan,
            validate=args.validate,
            flatten_transitions=args.flatten_transitions,
            limits=limits,
        )
    finally:
        engine.dispose()
    _print_ref(args, ref, "imported")
    return 0


def _parse_place(text: str) -> tuple[str, Any]:
    from gateway.model import GeoPoint

    try:
        name, pos = text.split("=", 1)
        lat, lon = (float(x) for x in pos.split(","))
        return name.strip().upper(), GeoPoint(lat=lat, lon=lon)
    except ValueError as exc:
        raise ValidationError(
            f"bad --place {text!r}: {exc}",
            field="--place",
            rule="NAME=LAT,LON in decimal degrees",
            got=text,
        ) from None


def _read_places(path: str) -> dict[str, Any]:
    """NAME,LAT,LON lines (``#`` comments) or a JSON object NAME -> [LAT, LON]."""
    import json
    from pathlib import Path

    from gateway.model import GeoPoint

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValidationError(f"cannot read places file: {exc}", source=path) from None
    out: dict[str, Any] = {}
    if text.lstrip().startswith("{"):
        try:
            data = json.loads(text)
            for name, (lat, lon) in data.items():
                out[str(name).upper()] = GeoPoint(lat=float(lat), lon=float(lon))
        except (ValueError, TypeError) as exc:
            raise ValidationError(
                f"bad places JSON: {exc}", source=path, rule="object NAME: [LAT, LON]"
            ) from None
        return out
    for ln, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [x.strip() for x in line.split(",")]
        try:
            if len(parts) != 3:
                raise ValueError(f"{len(parts)} fields")
            out[parts[0].upper()] = GeoPoint(lat=float(parts[1]), lon=float(parts[2]))
        except ValueError as exc:
            raise ValidationError(
                f"bad places line: {exc}",
                source=path,
                line=ln,
                rule="NAME,LAT,LON in decimal degrees",
                got=line,
            ) from None
    return out


def run_from_mission(args: argparse.Namespace) -> int:
    from gateway.app import plans
    from gateway.model import FT, KT
    from gateway.model.time import utc
    from gateway.planning.from_tasking import PlanningDefaults

    places = _read_places(args.places) if args.places else {}
    places.update(_parse_place(p) for p in args.place)
    d = PlanningDefaults(places=places)
    if args.speed_kt is not None:
        d.speed_mps = args.speed_kt * KT
    if args.altitude_ft is not None:
        d.altitude_m = args.altitude_ft * FT
    if args.start:
        try:
            d.start_time = utc(datetime.fromisoformat(args.start.replace("Z", "+00:00")))
        except ValueError:
            raise ValidationError(
                f"bad --start {args.start!r}", field="--start", rule="ISO 8601 time"
            ) from None
    engine = _engine(args)
    try:
        ref = plans.from_mission(
            engine, args.mission_number, user=args.user, defaults=d, plan_id=args.plan
        )
    finally:
        engine.dispose()
    _print_ref(args, ref, f"drafted from ATO mission {args.mission_number}")
    return 0


def _fmt_t(v: Any) -> str:
    return v.strftime("%d%H%MZ%b").upper() if v is not None else "-"


def run_check(args: argparse.Namespace) -> int:
    from gateway.app import plans
    from gateway.planning.geometry import VerticalFrame

    frame = VerticalFrame(
        terrain_m=args.terrain_m, geoid_undulation_m=args.geoid_m, margin_m=args.margin_m
    )
    engine = _engine(args)
    try:
        ref, rep = plans.check(
            engine,
            args.plan_id,
            version=args.version,
            uav_usage=args.uav_usage,
            frame=frame,
            buffer_m=args.buffer_m,
        )
    finally:
        engine.dispose()
    if args.json:
        out = plans.report_json(rep)
        out["plan_id"], out["version"] = ref.plan_id, ref.version
        print_json(out)
    else:
        from gateway.commands._table import print_table

        print(
            f"plan {ref.plan_id} version {ref.version}: {rep.legs} legs against "
            f"{rep.airspaces} airspaces: {len(rep.conflicts)} conflict(s), "
            f"{len(rep.blocking)} blocking"
        )
        rows = [
            {
                "leg": str(c.leg),
                "airspace": c.airspace_name,
                "type": c.airspace_type,
                "severity": str(c.severity),
                "from": _fmt_t(c.time_start),
                "to": _fmt_t(c.time_end),
                "alt_m": f"{c.lower_m:.0f}-{c.upper_m:.0f}",
            }
            for c in rep.conflicts
        ]
        if rows:
            print_table(rows, ["leg", "airspace", "type", "severity", "from", "to", "alt_m"])
        for name, why in rep.skipped:
            print(f"  not checked: {name}: {why}", file=sys.stderr)
    return 1 if rep.blocking else 0


def run_transition(args: argparse.Namespace) -> int:
    from gateway.app import plans

    engine = _engine(args)
    try:
        if args.action == "submit":
            ref = plans.submit(engine, args.plan_id, user=args.user, version=args.version)
        elif args.action == "approve":
            ref = plans.approve(
                engine,
                args.plan_id,
                user=args.user,
                version=args.version,
                reason=args.reason,
                allow_self_approval=args.allow_self_approval,
            )
        else:
            ref = plans.reject(
                engine, args.plan_id, user=args.user, version=args.version, reason=args.reason
            )
    finally:
        engine.dispose()
    _print_ref(args, ref, args.action)
    return 0


def run_revise(args: argparse.Namespace) -> int:
    from gateway.app import plans

    engine = _engine(args)
    try:
        ref = plans.revise(engine, args.plan_id, user=args.user)
    finally:
        engine.dispose()
    _print_ref(args, ref, "revised")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from gateway.app import plans

    engine = _engine(args)
    try:
        if args.crd:
            sys.stdout.write(plans.version_content(engine, args.plan_id, args.version))
            return 0
        d = plans.show_plan(engine, args.plan_id, version=args.version)
    finally:
        engine.dispose()
    if args.json:
        print_json(d)
        return 0
    print(f"plan {d['plan_id']} {d['plan_key']} {d['name'] or ''}".rstrip())
    if d["mission_number"]:
        print(f"  ATO mission {d['mission_number']}")
    for v in d["versions"]:
        who = {
            "submitted": v["submitted_by"],
            "approved": v["approved_by"],
            "rejected": v["rejected_by"],
        }.get(v["status"])
        extra = f" by {who}" if who else ""
        reason = f" ({v['reason']})" if v["reason"] else ""
        chk = v["check"]
        checked = f"; check: {chk['blocking']} blocking / {chk['conflicts']}" if chk else ""
        print(
            f"  v{v['version']} {v['status']}{extra}{reason}; author {v['author']} "
            f"{to_jsonable(v['created_at'])}; {v['source_format']}; "
            f"sha256 {v['content_sha256'][:16]}...{checked}"
        )
    from gateway.model import LoiterType, RouteType

    plan = d["plan"]
    print(f"  version {d['shown_version']}:")
    for r in plan["routes"]:
        kind = RouteType(r["type"]).name.lower()
        print(f"    route {r['route_id']} ({kind}): {len(r['waypoints'])} waypoints")
        for w in r["waypoints"]:
            pos = w["position"]
            lo = f" loiter {LoiterType(w['loiter']['type']).name.lower()}" if w["loiter"] else ""
            print(
                f"      {w['number']:>3} {w['name'] or '':<20} {pos['lat']:9.5f} {pos['lon']:10.5f}"
                f" {w['altitude_m']:7.0f} m {w['arrival_time'] or '-'}{lo}"
            )
    return 0


def run_list(args: argparse.Namespace) -> int:
    from gateway.app import plans
    from gateway.commands._table import print_table

    engine = _engine(args)
    try:
        items = plans.list_plans(engine)
    finally:
        engine.dispose()
    if args.json:
        print_json(items)
        return 0
    rows = [
        {
            "id": p["plan_id"],
            "plan": p["plan_key"],
            "name": p["name"],
            "msn": p["mission_number"],
            "latest": f"v{p['latest_version']} {p['latest_status']}",
            "approved": f"v{p['approved_version']}" if p["approved_version"] else None,
            "created_by": p["created_by"],
        }
        for p in items
    ]
    print_table(rows, ["id", "plan", "name", "msn", "latest", "approved", "created_by"])
    return 0


def run_export(args: argparse.Namespace) -> int:
    from gateway.app import plans

    engine = _engine(args)
    try:
        path = plans.export(
            engine,
            args.plan_id,
            args.format,
            args.output,
            version=args.version,
            uav_usage=args.uav_usage,
        )
    finally:
        engine.dispose()
    if args.json:
        print_json({"plan_id": args.plan_id, "format": args.format, "path": str(path)})
    else:
        print(f"wrote {path} ({args.format}, {path.stat().st_size} bytes)")
    return 0
