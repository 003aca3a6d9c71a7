"""``gateway audit list|verify|anchor``: the audit trail (a hash chain of every state change).

``verify`` exits 1 when a record was edited, deleted or inserted, or the chain's tail cut, or
(with ``--anchor FILE``) when the chain no longer holds a head anchored earlier: ``anchor``
prints the head (sequence number and hash) or appends it, one JSON line, to a file that should
live where the database's writers cannot change it.
"""

from __future__ import annotations

import argparse

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("audit", help="list / verify the audit trail", description=__doc__)
    sub = p.add_subparsers(dest="audit_command", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="audit records, filtered")
    ls.add_argument("--actor", help="only the records of this user")
    ls.add_argument("--action", help="exact, or a prefix ending in * (plan.*)")
    ls.add_argument("--target", help="plan:3, message:17, user:alice ...")
    ls.add_argument(
        "--outcome", choices=["ok", "refused", "failed"], help="only the records with this outcome"
    )
    ls.add_argument("--since", help="ISO time")
    ls.add_argument("--until", help="ISO time")
    ls.add_argument(
        "--limit", type=int, default=None, help="at most N records, newest first (default all)"
    )
    add_json_flag(ls)
    ls.set_defaults(func=run_list)
    v = sub.add_parser("verify", help="check the hash chain; exit 1 on any tampering")
    v.add_argument(
        "--anchor",
        action="append",
        default=[],
        metavar="FILE",
        help="also check the heads anchored in FILE (JSON lines from `audit anchor`)",
    )
    v.add_argument(
        "--approval-key",
        metavar="FILE",
        default=None,
        help="the approval-seal key the approved plan versions are checked with (default: "
        "$GATEWAY_APPROVAL_KEY_FILE, else $GATEWAY_HOME/approval.key)",
    )
    add_json_flag(v)
    v.set_defaults(func=run_verify)
    a = sub.add_parser("anchor", help="print the head (seq, hash), or append it to a file")
    a.add_argument("--out", metavar="FILE", help="append the anchor to FILE as one JSON line")
    add_json_flag(a)
    a.set_defaults(func=run_anchor)


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.service_lists import list_records  # not gateway.app.audit: no ORM
    from gateway.commands._table import print_table
    from gateway.store import open_database
    from gateway.values import parse_time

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
    from gateway.app.audit_chain import verify  # not gateway.app.audit: no ORM (start-up)
    from gateway.store import open_database

    anchors = []
    for path in args.anchor:
        anchors += _read_anchors(path)
    from gateway.app.seal import key_path, load_key
    from gateway.errors import StoreError

    key = None
    if key_path(args.approval_key).is_file():
        key = load_key(args.approval_key, create=False)
    elif args.approval_key:
        raise StoreError(
            f"no approval key at {args.approval_key}", field="--approval-key", rule="key file"
        )
    rep = verify(open_database(db_url(args)), anchors, key=key)
    if args.json:
        print_json(rep.to_dict())
    elif rep.ok:
        print(f"OK: {rep.records} record(s), chain intact, approvals sealed")
    else:
        print(f"TAMPERED: {len(rep.problems)} problem(s) in {rep.records} record(s)")
        for p in rep.problems:
            where = f"seq {p['seq']}" if p["seq"] is not None else "plans"
            print(f"  {where}: {p['problem']}: {p['message']}")
    return 0 if rep.ok else 1


def _read_anchors(path: str) -> list[dict[str, object]]:
    import json
    from pathlib import Path

    from gateway.errors import ValidationError

    out = []
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ValidationError(f"cannot read {path}: {exc.strerror}", field="--anchor") from None
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            if not isinstance(d, dict) or not isinstance(d.get("seq"), int):
                raise ValueError("not an anchor object")
            if not isinstance(d.get("hash"), str) or len(d["hash"]) != 64:
                raise ValueError("no 64-digit hash")
        except ValueError as exc:
            raise ValidationError(
                f"{path}:{n}: not an anchor line ({exc})",
                source=path,
                line=n,
                field="--anchor",
                rule='{"seq": N, "hash": "<64 hex digits>"} per line',
            ) from None
        out.append(d)
    return out


def run_anchor(args: argparse.Namespace) -> int:
    import json

    from gateway.app.audit_chain import anchor  # no ORM
    from gateway.store import open_database
    from gateway.values import to_jsonable

    a = to_jsonable(anchor(open_database(db_url(args))))
    if args.out:
        with open(args.out, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(a, sort_keys=True) + "\n")
    if args.json:
        print_json(a)
    else:
        where = f" (appended to {args.out})" if args.out else ""
        print(f"seq {a['seq']} {a['hash']}{where}")
    return 0
