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

from gateway.commands._util import add_json_flag, db_url, print_json
from gateway.errors import ValidationError
from gateway.values import to_jsonable

#: ``plan import --max-bytes`` / ``--max-depth`` defaults: those of gateway.crd.DEFAULT_LIMITS.
CRD_MAX_BYTES = 64 * 1024 * 1024
CRD_MAX_DEPTH = 64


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
    p.add_argument(
        "--terrain",
        metavar="DIR",
        default=None,
        help="terrain folder (DTED / GeoTIFF; default the terrain_dir setting, "
        "GATEWAY_TERRAIN_DIR): checks the terrain clearance and converts AGL with the real "
        "ground; without it AGL is over --terrain-m",
    )
    p.add_argument(
        "--clearance-m",
        type=float,
        default=150.0,
        metavar="M",
        help="minimum height above the terrain along every leg (default 150 m)",
    )
    p.add_argument(
        "--max-leg-km",
        type=float,
        default=500.0,
        metavar="KM",
        help="refuse the plan when a leg is longer than this: a wrong coordinate "
        "(default 500; 0 = no limit)",
    )
    _near(p)


def _near(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--near-km",
        type=float,
        default=100.0,
        metavar="KM",
        help="consider only the airspaces within this distance of the plan; the others are "
        "counted in one line (default 100; 0 = all airspaces)",
    )


def _km(v: float) -> float | None:
    return v * 1000.0 if v and v > 0 else None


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
    imp.add_argument(
        "file", metavar="FILE", help="the plan file: .xml/.crd, .plan or .waypoints/.txt"
    )
    imp.add_argument("--plan", type=int, metavar="ID", help="as a new version of this plan")
    imp.add_argument(
        "--accept-loss",
        action="store_true",
        help=".plan/.waypoints input: store the plan even though some items of the file have "
        "no place in it (they are listed, and kept with the version)",
    )
    imp.add_argument(
        "--force",
        action="store_true",
        help="import a file imported before, or add a file of another mission as a version "
        "of --plan ID",
    )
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
    # the defaults are gateway.crd.DEFAULT_LIMITS, named here without importing the CRD
    # package (start-up time of every `gateway plan` verb; a test keeps them equal)
    imp.add_argument(
        "--max-bytes",
        type=int,
        default=None,
        metavar="N",
        help=f"refuse a file over N bytes (default {CRD_MAX_BYTES})",
    )
    imp.add_argument(
        "--max-depth",
        type=int,
        default=None,
        metavar="N",
        help=f"refuse XML nested deeper than N (default {CRD_MAX_DEPTH})",
    )
    _user(imp)
    add_json_flag(imp)
    imp.set_defaults(func=run_import)

    fm = sub.add_parser("from-mission", help="draft a plan for an ATO mission of the database")
    fm.add_argument("mission_number", metavar="MSN", help="the ATO mission number (MSNACFT)")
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
        if name == "submit":
            _version(sp)
        else:
            sp.add_argument(
                "--version",
                type=int,
                metavar="N",
                required=True,
                help="the version reviewed (required: a decision names what it decides)",
            )
            sp.add_argument(
                "--sha256",
                metavar="HEX",
                default=None,
                help="SHA-256 of the content reviewed (default: the version's, shown before "
                "deciding); refused when it is not that version's",
            )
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
    sh.add_argument(
        "--terrain",
        metavar="DIR",
        default=None,
        help="terrain folder: ground height and clearance per waypoint (default GATEWAY_TERRAIN_DIR)",
    )
    sh.add_argument(
        "--clearance-m", type=float, default=150.0, metavar="M", help="clearance asked (150 m)"
    )
    add_json_flag(sh)
    sh.set_defaults(func=run_show)

    pr = sub.add_parser(
        "profile",
        help="a version's vertical profile: distance against altitude, ground, airspace bands",
        description="The vertical profile of a plan version (docs/terrain.md): samples along "
        "the flown path with the ground under them (with --terrain), the waypoints, the "
        "airspace bands crossed and the conflicts of a fresh check (not stored). -o draws it "
        "as a PNG.",
    )
    _plan_id(pr)
    _version(pr)
    pr.add_argument(
        "-o", "--output", metavar="OUT.png", help="draw the profile as a PNG into this file"
    )
    pr.add_argument(
        "--terrain",
        metavar="DIR",
        default=None,
        help="terrain folder (DTED / GeoTIFF): ground heights and AGL over the real ground "
        "(default GATEWAY_TERRAIN_DIR; without it the ground is null)",
    )
    pr.add_argument(
        "--clearance-m", type=float, default=150.0, metavar="M", help="clearance asked (150 m)"
    )
    pr.add_argument(
        "--uav-usage",
        default="UAV",
        metavar="WORD",
        help="ACM USE word that admits this vehicle, for the conflicts (default UAV)",
    )
    _near(pr)
    add_json_flag(pr)
    pr.set_defaults(func=run_profile)

    ls = sub.add_parser("list", help="one line (or JSON object) per plan")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)

    ex = sub.add_parser(
        "export",
        help="write CRD (approved versions only), KML, GeoJSON or a PNG map",
    )
    _plan_id(ex)
    _version(ex)
    ex.add_argument(
        "--format",
        "-f",
        required=True,
        choices=["crd", "kml", "geojson", "png"],
        help="crd (the approved version's text), kml, geojson or png",
    )
    ex.add_argument("-o", "--output", required=True, metavar="OUT", help="the file to write")
    ex.add_argument(
        "--uav-usage",
        default="UAV",
        metavar="WORD",
        help="ACM USE word that admits this vehicle, for the conflicts drawn (default UAV)",
    )
    _near(ex)
    ex.add_argument(
        "--terrain",
        metavar="DIR",
        default=None,
        help="terrain folder: KML/GeoJSON give ground height and clearance per waypoint and "
        "the terrain conflicts (default GATEWAY_TERRAIN_DIR)",
    )
    ex.add_argument(
        "--clearance-m", type=float, default=150.0, metavar="M", help="clearance asked (150 m)"
    )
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
        max_bytes=DEFAULT_LIMITS.max_bytes if args.max_bytes is None else args.max_bytes,
        max_depth=DEFAULT_LIMITS.max_depth if args.max_depth is None else args.max_depth,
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
            accept_loss=args.accept_loss,
            force=args.force,
        )
    except plans.LossError as exc:
        if not args.json:
            for x in exc.losses:
                cmd = f"MAV_CMD {x['command']} " if x["command"] is not None else ""
                print(
                    f"  not imported: item {x['index']}: {cmd}{x['name']}: {x['reason']}",
                    file=sys.stderr,
                )
        raise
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
        rule = "object NAME: [LAT, LON]"
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise ValidationError(f"bad places JSON: {exc}", source=path, rule=rule) from None
        if not isinstance(data, dict):
            raise ValidationError("bad places JSON: not an object", source=path, rule=rule)
        for name, pos in data.items():
            if not (
                isinstance(pos, list)
                and len(pos) == 2
                and all(isinstance(v, int | float | str) and not isinstance(v, bool) for v in pos)
            ):
                raise ValidationError(
                    f"bad places JSON: {name!r} is not [LAT, LON]", source=path, rule=rule
                )
            try:
                out[str(name).upper()] = GeoPoint(lat=float(pos[0]), lon=float(pos[1]))
            except ValueError as exc:  # not a number, or out of range
                raise ValidationError(
                    f"bad places JSON: {name!r}: {exc}", source=path, rule=rule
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


def _terrain(args: argparse.Namespace) -> Any:
    """``--terrain DIR`` or ``GATEWAY_TERRAIN_DIR`` as a terrain source (None: no terrain)."""
    import os

    d = getattr(args, "terrain", None) or os.environ.get("GATEWAY_TERRAIN_DIR")
    if not d:
        return None
    from gateway.terrain import open_terrain

    return open_terrain(d)


def _terrain_summary(terrain: Any, args: argparse.Namespace) -> dict[str, Any]:
    if terrain is None:
        return {
            "terrain_dir": None,
            "note": f"none (no terrain clearance check; AGL over an assumed ground of "
            f"{args.terrain_m:g} m MSL)",
        }
    d = terrain.describe()
    d["clearance_m"] = args.clearance_m
    d["note"] = (
        f"{d['terrain_dir']} ({d['tiles']} tiles), clearance {args.clearance_m:g} m, "
        f"geoid {d['geoid']}"
    )
    return d


def run_check(args: argparse.Namespace) -> int:
    from gateway.app import plans
    from gateway.planning.geometry import VerticalFrame

    terrain = _terrain(args)
    if terrain is not None:
        from gateway.planning.terrain_check import TerrainFrame

        frame: VerticalFrame = TerrainFrame(
            terrain=terrain, terrain_m=args.terrain_m, margin_m=args.margin_m
        )
    else:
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
            user=plans.current_user(None),
            max_leg_m=_km(args.max_leg_km),
            near_m=_km(args.near_km),
            terrain=terrain,
            clearance_m=args.clearance_m,
        )
    finally:
        engine.dispose()
    if args.json:
        out = plans.report_json(rep)
        out["plan_id"], out["version"] = ref.plan_id, ref.version
        out["terrain"] = _terrain_summary(terrain, args)
        print_json(out)
    else:
        from gateway.commands._table import print_table

        print(
            f"plan {ref.plan_id} version {ref.version}: {rep.legs} legs against "
            f"{rep.airspaces} airspaces: {len(rep.conflicts)} conflict(s), "
            f"{len(rep.blocking)} blocking"
            + (f" (and {rep.geofences} geofence(s) of the plan)" if rep.geofences else "")
        )
        far = plans.left_out_line(rep.left_out, _km(args.near_km))
        if far:
            print(f"  {far}")
        print(f"  terrain: {_terrain_summary(terrain, args)['note']}")
        for c in rep.conflicts:
            if c.airspace_type == "TERRAIN" and c.notes:
                print(f"  {c.leg}: {c.notes[0]}")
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
        else:
            sha = args.sha256
            if sha is None:
                from gateway.store import plans as store
                from gateway.store.base import StoreSession

                with StoreSession(engine) as s:
                    sha = store.get_version(s, args.plan_id, args.version).content_sha256
            print(
                f"{args.action} plan {args.plan_id} version {args.version} sha256 {sha}",
                file=sys.stderr,
            )
            if args.action == "approve":
                ref = plans.approve(
                    engine,
                    args.plan_id,
                    user=args.user,
                    version=args.version,
                    sha256=sha,
                    reason=args.reason,
                    allow_self_approval=args.allow_self_approval,
                )
            else:
                ref = plans.reject(
                    engine,
                    args.plan_id,
                    user=args.user,
                    version=args.version,
                    sha256=sha,
                    reason=args.reason,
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
    from gateway.app import plan_show  # not gateway.app.plans: no ORM (start-up)

    engine = _engine(args)
    try:
        if args.crd:
            sys.stdout.write(plan_show.version_content(engine, args.plan_id, args.version))
            return 0
        d = plan_show.show_plan(
            engine,
            args.plan_id,
            version=args.version,
            terrain=_terrain(args),
            clearance_m=args.clearance_m,
        )
    finally:
        engine.dispose()
    if args.json:
        print_json(d)
        return 0
    print(f"plan {d['plan_id']} {d['plan_key']} {d['name'] or ''}".rstrip())
    for g in d.get("ground", []):
        gm = (
            "outside the tiles"
            if g["ground_msl_m"] is None
            else f"ground {g['ground_msl_m']:.0f} m"
        )
        cl = "" if g["clearance_m"] is None else f", clearance {g['clearance_m']:.0f} m"
        bad = "" if g["clear"] in (True, None) else f" < {d['clearance_m']:g} m"
        print(f"  wp {g['waypoint']}: {g['altitude_msl_m']:.0f} m MSL, {gm}{cl}{bad}")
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
    from gateway.model import RouteType

    plan = d["plan"]
    print(f"  version {d['shown_version']}:")
    if plan.get("home"):
        h = plan["home"]
        alt = plan.get("home_altitude_m")
        print(
            f"    home {h['lat']:.5f} {h['lon']:.5f}"
            + (f" {alt:.0f} m MSL" if alt is not None else "")
            + (f"; vehicle {plan['vehicle_type']}" if plan.get("vehicle_type") else "")
        )
    for r in plan["routes"]:
        kind = RouteType(r["type"]).name.lower()
        print(f"    route {r['route_id']} ({kind}): {len(r['waypoints'])} waypoints")
        for w in r["waypoints"]:
            pos = w["position"]
            print(
                f"      {w['number']:>3} {w['name'] or '':<12} {pos['lat']:9.5f} {pos['lon']:10.5f}"
                f" {_alt_text(w)} {_speed_text(w)} {w['arrival_time'] or '-'}"
                + "".join(f"; {x}" for x in _wp_details(w))
            )
    for n, g in enumerate(plan.get("geofences") or [], start=1):
        kind = "inclusion" if g["inclusion"] else "exclusion"
        shape = (
            f"circle {g['radius_m']:g} m about {g['center']['lat']:.5f} {g['center']['lon']:.5f}"
            if g.get("center")
            else f"polygon of {len(g['vertices'])} vertices"
        )
        print(f"    geofence {n} ({kind}): {shape}")
    shown = next((v for v in d["versions"] if v["version"] == d["shown_version"]), None)
    losses = (shown or {}).get("import_losses") or []
    if losses:
        print(f"    not imported from the file ({len(losses)}):")
        for x in losses:
            cmd = f"MAV_CMD {x['command']} " if x.get("command") is not None else ""
            print(f"      item {x['index']}: {cmd}{x['name']}: {x['reason']}")
    return 0


_ALT_REF = {0: "PRESSURE", 1: "MSL", 2: "AGL", 3: "WGS84"}
_SPEED_REF = {0: "IAS", 1: "TAS", 2: "GS", 3: "arrival time"}
_DIRECTION = {1: "clockwise", 2: "counter-clockwise", 3: "into the wind"}


def _alt_text(w: dict[str, Any]) -> str:
    datum = w.get("altitude_datum")
    ref = {"HOME": "above home", "TERRAIN": "above terrain"}.get(datum or "")
    return f"{w['altitude_m']:7.0f} m {ref or datum or _ALT_REF.get(w['altitude_type'], '?')}"


def _speed_text(w: dict[str, Any]) -> str:
    if w.get("speed_mps") is None:
        return "speed -"
    return f"{w['speed_mps']:g} m/s {_SPEED_REF.get(w['speed_type'], '?')}"


def _wp_details(w: dict[str, Any]) -> list[str]:
    from gateway.model import LoiterType

    out: list[str] = []
    lo = w.get("loiter")
    if lo:
        parts = [f"loiter {LoiterType(lo['type']).name.lower()}"]
        if lo.get("radius_m"):
            parts.append(f"radius {lo['radius_m']:g} m")
        if lo.get("length_m"):
            parts.append(f"length {lo['length_m']:g} m")
        if lo.get("loops"):
            parts.append(f"{lo['loops']} turns")
        if lo.get("duration_s"):
            parts.append(f"{lo['duration_s']:g} s")
        elif not lo.get("loops"):
            parts.append("unlimited")
        if lo.get("direction") in _DIRECTION:
            parts.append(_DIRECTION[lo["direction"]])
        out.append(" ".join(parts))
    if w.get("next_waypoint"):
        rep = w.get("jump_repeat")
        times = "" if rep is None else (" for ever" if rep == -1 else f" {rep} time(s)")
        out.append(f"then to {w['next_waypoint']}{times}")
    for pa in w.get("payload_actions") or []:
        what = pa.get("operation_mode") or (
            "point at {:.5f} {:.5f}".format(pa["starepoint"]["lat"], pa["starepoint"]["lon"])
            if pa.get("starepoint")
            else "payload action"
        )
        out.append(what)
    out.extend(v["data"] for v in w.get("vehicle_specific") or [] if v.get("tag") == "MAVLINK")
    return out


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.plan_list import list_plans  # not gateway.app.plans: no ORM (start-up)
    from gateway.commands._table import print_table

    engine = _engine(args)
    try:
        items = list_plans(engine)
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

    reports: list[Any] = []
    engine = _engine(args)
    try:
        path = plans.export(
            engine,
            args.plan_id,
            args.format,
            args.output,
            version=args.version,
            uav_usage=args.uav_usage,
            near_m=_km(args.near_km),
            report=reports,
            terrain=_terrain(args),
            clearance_m=args.clearance_m,
        )
    finally:
        engine.dispose()
    left_out = reports[0].left_out if reports else 0
    if args.json:
        print_json(
            {
                "plan_id": args.plan_id,
                "format": args.format,
                "path": str(path),
                "left_out": left_out,
            }
        )
    else:
        print(f"wrote {path} ({args.format}, {path.stat().st_size} bytes)")
        far = plans.left_out_line(left_out, _km(args.near_km))
        if far:
            print(f"  {far}")
    return 0


def run_profile(args: argparse.Namespace) -> int:
    from pathlib import Path

    from gateway.app import plans
    from gateway.app.profile import plan_profile, profile_png

    out = Path(args.output) if args.output else None
    if out is not None:
        plans._writable(out)  # one clear error before any work
    engine = _engine(args)
    try:
        d, marking = plan_profile(
            engine,
            args.plan_id,
            args.version,
            terrain=_terrain(args),
            clearance_m=args.clearance_m,
            uav_usage=args.uav_usage,
            near_m=_km(args.near_km),
        )
    finally:
        engine.dispose()
    if out is not None:
        tmp = out.with_name(out.name + ".part")
        try:
            tmp.write_bytes(profile_png(d, marking))
            tmp.replace(out)
        finally:
            tmp.unlink(missing_ok=True)
        d["path"] = str(out)
    if args.json:
        print_json(d)
        return 0
    s = d["samples"]
    length = s[-1]["d_m"] / 1000.0 if s else 0.0
    print(
        f"plan {d['plan_id']} version {d['version']} [{d['classification']['banner']}]: "
        f"{length:.1f} km, {len(d['waypoints'])} waypoints, {len(s)} samples, "
        f"{len(d['airspaces'])} airspace band(s), {len(d['conflicts'])} conflict(s)"
    )
    if d["terrain"]:
        low = [x for x in s if x["ground_m_msl"] is not None]
        if low:
            worst = min(low, key=lambda x: x["alt_m_msl"] - x["ground_m_msl"])
            print(
                f"  lowest clearance {worst['alt_m_msl'] - worst['ground_m_msl']:.0f} m at "
                f"{worst['d_m'] / 1000:.1f} km ({worst['lat']:.5f} {worst['lon']:.5f}): "
                f"{worst['alt_m_msl']:.0f} m MSL over ground {worst['ground_m_msl']:.0f} m "
                f"(asked {d['clearance_m']:g} m)"
            )
        terrain_notes = [
            f"{c['leg_label']}: {c['notes'][0]}"
            for c in d["conflicts"]
            if c["airspace_type"] == "TERRAIN" and c["notes"]
        ]
        for n in terrain_notes:
            print(f"  terrain conflict {n}")
        if not terrain_notes:
            print("  no terrain conflict (take-off and landing ends are not asked the clearance)")
    else:
        print("  terrain: none (ground heights are null; give --terrain DIR)")
    for w in d["waypoints"]:
        print(
            f"  wp {w['number']:>3} ({w['route']}) at {w['d_m'] / 1000:7.1f} km: "
            f"{w['alt_m_msl']:.0f} m MSL ({w['alt_ref']})"
        )
    for b in d["airspaces"]:
        hi = "UNL" if b["upper_m_msl"] is None else f"{b['upper_m_msl']:.0f}"
        lo = "-" if b["lower_m_msl"] is None else f"{b['lower_m_msl']:.0f}"
        print(
            f"  {b['name']} ({b['acm_type']}) {b['d_from_m'] / 1000:.1f}-"
            f"{b['d_to_m'] / 1000:.1f} km, {lo}-{hi} m MSL"
            + (f": {b['conflict']}" if b["conflict"] else "")
        )
    for n in d["notes"]:
        print(f"  note: {n}")
    if out is not None:
        print(f"wrote {out}")
    return 0
