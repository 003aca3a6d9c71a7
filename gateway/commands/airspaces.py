"""``gateway airspaces list``: the ACO airspaces in the database, optionally active at a time."""

from __future__ import annotations

import argparse
import sys
from datetime import datetime

from gateway.commands._util import add_json_flag, db_url
from gateway.errors import ValidationError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "airspaces",
        help="list the ACO airspaces (ACMs) in the database",
        description="Airspaces of the ACOs in force (superseded and cancelled versions are "
        "left out unless --all).",
    )
    sub = p.add_subparsers(dest="airspaces_command", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="one line (or JSON object) per airspace")
    ls.add_argument(
        "--active-at",
        metavar="ISO-8601",
        help="only airspaces active at this instant (e.g. 2016-07-28T10:00Z; no zone = UTC)",
    )
    ls.add_argument("--message", type=int, metavar="ID", help="only airspaces of this message")
    ls.add_argument("--usage", metavar="USE", help="only airspaces admitting this usage (UAV)")
    ls.add_argument("--all", action="store_true", help="include superseded/cancelled versions")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)


def parse_instant(text: str) -> datetime:
    """An ISO-8601 instant; ``Z`` or an offset, or none (taken as UTC)."""
    from gateway.model import utc

    t = text.strip()
    if t.endswith(("Z", "z")):
        t = t[:-1] + "+00:00"
    try:
        return utc(datetime.fromisoformat(t))
    except ValueError:
        raise ValidationError(
            f"not an ISO-8601 date-time: {text!r}",
            field="--active-at",
            rule="ISO-8601",
            expected="YYYY-MM-DDTHH:MM[:SS][Z|+HH:MM]",
            got=text,
        ) from None


def limit_text(v: dict | None) -> str | None:  # type: ignore[type-arg]
    """A vertical limit for people: FL150, 3000ft MSL, SFC, UNL."""
    if v is None:
        return None
    ref, unit, val = v["reference"], v["unit"], v["value"]
    if ref in ("SFC", "UNL") and (val in (None, 0, 0.0) or ref == "UNL"):
        return ref
    if unit == "FL" or ref == "FL":
        return f"FL{val:03.0f}" if val is not None else "FL"
    num = "" if val is None else f"{val:g}"
    return f"{num}{unit} {ref}"


def run_list(args: argparse.Namespace) -> int:

    from gateway.commands._table import print_table
    from gateway.store import open_database
    from gateway.store.queries import list_airspace_records  # not the repository: no writes
    from gateway.store.views import airspace_json, dump_json_array

    active = parse_instant(args.active_at) if args.active_at else None
    engine = open_database(db_url(args))
    with engine.connect() as conn:  # Core: no ORM session (start-up time)
        recs = list_airspace_records(
            conn,
            active_at=active,
            message_id=args.message,
            usage=args.usage,
            include_superseded=args.all,
        )
    engine.dispose()
    items = [airspace_json(r) for r in recs]
    if args.json:
        dump_json_array(items, sys.stdout)
        return 0
    rows = []
    for a in items:
        p = a["periods"][0] if a["periods"] else {}
        rows.append(
            {
                "msg": a["message_id"],
                "name": a["name"],
                "acm": a["acm_type"],
                "shape": a["shape"],
                "usages": a["usages"],
                "lower": limit_text(a["lower"]),
                "upper": limit_text(a["upper"]),
                "from": p.get("start"),
                "to": p.get("end"),
                "periods": len(a["periods"]),
            }
        )
    print_table(
        rows, ["msg", "name", "acm", "shape", "usages", "lower", "upper", "from", "to", "periods"]
    )
    return 0
