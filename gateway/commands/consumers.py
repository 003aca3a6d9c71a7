"""``gateway consumers add|list``: C4I systems that receive products, with their clearance
and releasability (a product goes only to a consumer cleared at or above it)."""

from __future__ import annotations

import argparse

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "consumers", help="consumers of products and their clearance", description=__doc__
    )
    sub = p.add_subparsers(dest="consumers_command", metavar="ACTION", required=True)
    a = sub.add_parser("add", help="register a consumer")
    a.add_argument("name", help="consumer name (letters, digits, . _ @ -)")
    a.add_argument(
        "--clearance", required=True, help="UNCLASSIFIED, RESTRICTED, CONFIDENTIAL, SECRET ..."
    )
    a.add_argument(
        "--rel", default="", metavar="CODES", help="releasability: comma-separated, e.g. GBR,USA"
    )
    a.add_argument(
        "--endpoint",
        action="append",
        default=[],
        metavar="URL",
        help="udp://HOST:PORT its products may be published to (repeat for several); a "
        "publish to any other address is refused",
    )
    a.add_argument(
        "--by", default=None, help="who registers it (default $GATEWAY_USER or the login name)"
    )
    add_json_flag(a)
    a.set_defaults(func=run_add)
    ls = sub.add_parser("list", help="registered consumers")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)


def run_add(args: argparse.Namespace) -> int:
    from gateway.app.plans import current_user
    from gateway.app.users import add_consumer
    from gateway.store import open_database

    d = add_consumer(
        open_database(db_url(args)),
        args.name,
        args.clearance,
        releasability=[x for x in args.rel.split(",") if x.strip()],
        endpoints=args.endpoint,
        by=current_user(args.by),
    )
    if args.json:
        print_json(d)
    else:
        print(
            f"{d['name']}: cleared {d['clearance']} REL {','.join(d['releasability']) or '-'}"
            f" endpoints {' '.join(d['endpoints']) or '-'}"
        )
    return 0


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.service_lists import list_consumers  # no ORM (start-up)
    from gateway.commands._table import print_table
    from gateway.store import open_database

    items = list_consumers(open_database(db_url(args)))
    if args.json:
        print_json(items)
    else:
        for c in items:
            c["releasability"] = ",".join(c["releasability"]) or "-"
            c["endpoints"] = " ".join(c["endpoints"]) or "-"
        print_table(items, ["name", "clearance", "releasability", "endpoints", "created_at"])
    return 0
