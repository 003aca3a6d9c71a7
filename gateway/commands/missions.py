"""``gateway missions``: list and show the missions in the database (current versions)."""

from __future__ import annotations

import argparse
import sys

from gateway.commands._util import add_json_flag, db_url, print_json
from gateway.errors import StoreError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "missions",
        help="list / show the ATO missions in the database",
        description="Missions of the tasking messages in force (superseded and cancelled "
        "versions are left out unless --all).",
    )
    sub = p.add_subparsers(dest="missions_command", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="one line (or JSON object) per mission")
    ls.add_argument("--message", type=int, metavar="ID", help="only missions of this message")
    ls.add_argument("--mission", metavar="MSN", help="only this mission number")
    ls.add_argument("--all", action="store_true", help="include superseded and cancelled versions")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)
    show = sub.add_parser("show", help="one mission in full (its current version)")
    show.add_argument("mission_number", metavar="MSN", help="the ATO mission number (MSNACFT)")
    show.add_argument("--message", type=int, metavar="ID", help="from this message")
    add_json_flag(show)
    show.set_defaults(func=run_show)


def run_list(args: argparse.Namespace) -> int:

    from gateway.commands._table import print_table
    from gateway.store import open_database
    from gateway.store.queries import list_mission_records  # not the repository: no writes
    from gateway.store.views import dump_json_array, mission_json

    engine = open_database(db_url(args))
    with engine.connect() as conn:  # Core: no ORM session (start-up time)
        recs = list_mission_records(
            conn,
            message_id=args.message,
            mission_number=args.mission,
            include_superseded=args.all,
            raw_sets=False,
        )
    engine.dispose()
    items = [mission_json(r, raw_sets=False) for r in recs]
    if args.json:
        dump_json_array(items, sys.stdout)
        return 0
    rows = []
    for m in items:
        ac = m["aircraft"][0] if m["aircraft"] else {}
        tgt = m["targets"][0] if m["targets"] else {}
        loc = m["locations"][0] if m["locations"] else {}
        rows.append(
            {
                "msg": m["message_id"],
                "msn": m["mission_number"],
                "type": "/".join(
                    x for x in (m["primary_mission_type"], m["secondary_mission_type"]) if x
                )
                or None,
                "unit": " ".join(x for x in (m["country"], m["service"], m["unit"]) if x) or None,
                "aircraft": f"{ac.get('count')}x{ac.get('type')}" if ac else None,
                "callsign": ac.get("callsign"),
                "dep": m["departure"]["location"],
                "dep_time": m["departure"]["time"],
                "where": tgt.get("name") or loc.get("name"),
                "tot": tgt.get("tot") or loc.get("start"),
                "status": m["status"],
            }
        )
    cols = ["msg", "msn", "type", "unit", "aircraft", "callsign", "dep", "dep_time", "where"]
    print_table(rows, [*cols, "tot", "status"])
    return 0


def run_show(args: argparse.Namespace) -> int:

    from gateway.store import open_database
    from gateway.store.queries import get_mission_record
    from gateway.store.views import mission_json

    engine = open_database(db_url(args))
    with engine.connect() as conn:  # Core: no ORM session (start-up time)
        rec = get_mission_record(conn, args.mission_number, message_id=args.message)
    engine.dispose()
    if rec is None:
        raise StoreError(
            f"no mission {args.mission_number!r} in force in the database",
            field="mission_number",
            rule="mission present",
            got=args.mission_number,
        )
    m = mission_json(rec)
    if args.json:
        print_json(m)
        return 0
    _print_mission(m)
    return 0


def _print_mission(m: dict) -> None:  # type: ignore[type-arg]
    def line(label: str, value: object) -> None:
        if value not in (None, "", [], {}):
            print(f"{label:<22}{value}")

    line("mission", m["mission_number"])
    line("message", f"#{m['message_id']} ({m['status']})")
    line("AMC mission", m["amc_mission_number"])
    line("package", m["package_id"])
    line(
        "mission type",
        "/".join(x for x in (m["primary_mission_type"], m["secondary_mission_type"]) if x),
    )
    line("tasked", " ".join(x for x in (m["country"], m["service"], m["unit"]) if x))
    for key in ("departure", "recovery"):
        p = m[key]
        line(key, " ".join(str(x) for x in (p["location"], p["time"]) if x))
    for a in m["aircraft"]:
        iff = " ".join(f"{k}:{v}" for k, v in a["iff"].items() if v)
        line("aircraft", f"{a['count']} x {a['type']} {a['callsign'] or ''} {iff}".strip())
    for loc in m["locations"]:
        pts = " ".join(f"{p['lat']:.4f},{p['lon']:.4f}" for p in loc["points"])
        alt = f" {loc['altitude_ft']:.0f} ft" if loc["altitude_ft"] is not None else ""
        line(
            "location",
            f"{loc['kind'] or ''} {loc['name'] or ''} {loc['start'] or ''}-{loc['stop'] or ''}"
            f"{alt} {pts}".strip(),
        )
    for t in m["targets"]:
        d = t["dmpi"]
        dmpi = f" DMPI {d['lat']:.5f},{d['lon']:.5f}" if d else ""
        line("target", f"{t['name'] or ''} {t['id'] or ''} TOT {t['tot'] or '-'}{dmpi}".strip())
    for r in m["route"]:
        line("route", f"{r['name'] or ''} {r['time'] or ''}".strip())
    for text in m["remarks"]:
        line("remarks", text)
    line("sets kept", len(m["raw_sets"]))
