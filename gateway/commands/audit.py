"""``gateway audit list|verify``: the audit trail (a hash chain of every state change).

``verify`` exits 1 when a record was edited, deleted or inserted, or the chain's tail cut.
"""

from __future__ import annotations

import argparse

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("audit", help="list / verify the audit trail", description=__doc__)
    sub = p.add_subparsers(dest="audit_command", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="audit records, filtered")
    ls.add_argument("--actor")
    ls.add_argument("--action", help="exact, or a prefix ending in * (plan.*)")
    ls.add_argument("--target", help="plan:3, message:17, user:alice ...")
    ls.add_argument("--outcome", choices=["ok", "refused", "failed"])
    ls.add_argument("--since", help="ISO time")
    ls.add_argument("--until", help="ISO time")
    ls.add_argument("--limit", type=int, default=None)
    add_json_flag(ls)
    ls.set_defaults(func=run_list)
    v = sub.add_parser("verify", help="check the hash chain; exit 1 on any tampering")
    add_json_flag(v)
    v.set_defaults(func=run_verify)


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.audit import list_records
    from gateway.commands._table import print_table
    from gateway.service.common import parse_time
    from gateway.store import open_database

    items = list_records(
        open_database(db_url(args)),
        actor=args.actor,
        action=args.action,
        target=args.target,
        outcome=args.outcome,
        since=parse_time(args.since, "--since"),
        until=parse_time(args.until, "--until"),
        limit=args.limit,
    )
    if args.json:
        print_json(items)
    else:
        rows = [
            {**r, "hash": r["hash"][:12], "details": str(r["details"] or "")[:60]} for r in items
        ]
        print_table(rows, ["seq", "at", "actor", "action", "target", "outcome", "hash", "details"])
    return 0


def run_verify(args: argparse.Namespace) -> int:
    from gateway.app.audit import verify
    from gateway.store import open_database

    rep = verify(open_database(db_url(args)))
    if args.json:
        print_json(rep.to_dict())
    elif rep.ok:
        print(f"OK: {rep.records} record(s), chain intact")
    else:
        print(f"TAMPERED: {len(rep.problems)} problem(s) in {rep.records} record(s)")
        for p in rep.problems:
            print(f"  seq {p['seq']}: {p['problem']}: {p['message']}")
    return 0 if rep.ok else 1
