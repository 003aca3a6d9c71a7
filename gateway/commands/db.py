"""``gateway db``: migrate the mission database and look at what it holds."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "db",
        help="mission database: upgrade (migrate), current revision, messages, rejections",
        description="Migrate the mission database (Alembic, db/) and list what it holds. "
        "The database is --db URL, $GATEWAY_DB_URL, or the SQLite file under $GATEWAY_HOME.",
    )
    sub = p.add_subparsers(dest="db_command", metavar="ACTION", required=True)

    up = sub.add_parser("upgrade", help="migrate the database to the newest revision")
    up.add_argument("--revision", default="head", help="target revision (default: head)")
    add_json_flag(up)
    up.set_defaults(func=run_upgrade)

    cur = sub.add_parser("current", help="show the database's revision and the newest one")
    add_json_flag(cur)
    cur.set_defaults(func=run_current)

    msgs = sub.add_parser("messages", help="list the stored messages")
    msgs.add_argument("--identifier", help="only this MSGID identifier (ATO, ACO ...)")
    msgs.add_argument("--status", help="only this status (stored, amended, superseded ...)")
    add_json_flag(msgs)
    msgs.set_defaults(func=run_messages)

    rej = sub.add_parser("rejections", help="list the rejected inputs and their errors")
    add_json_flag(rej)
    rej.set_defaults(func=run_rejections)


def run_upgrade(args: argparse.Namespace) -> int:
    from gateway.store.database import create_db_engine, current_revision, upgrade

    engine = create_db_engine(db_url(args))
    try:
        before = current_revision(engine)
        after = upgrade(engine, args.revision)
    finally:
        engine.dispose()
    if args.json:
        print_json({"url": _safe(engine), "from": before, "to": after})
    else:
        print(f"database {_safe(engine)}: {before or '(empty)'} -> {after}")
    return 0


def run_current(args: argparse.Namespace) -> int:
    from gateway.store.database import create_db_engine, current_revision, head_revision

    engine = create_db_engine(db_url(args))
    try:
        rev = current_revision(engine)
    finally:
        engine.dispose()
    head = head_revision()
    if args.json:
        print_json({"url": _safe(engine), "current": rev, "head": head, "up_to_date": rev == head})
    else:
        state = "up to date" if rev == head else "run `gateway db upgrade`"
        print(f"database {_safe(engine)}: revision {rev or '(none)'}, newest {head} ({state})")
    return 0


def run_messages(args: argparse.Namespace) -> int:
    from sqlalchemy.orm import Session

    from gateway.commands._table import print_table
    from gateway.store import list_messages, open_database
    from gateway.store.views import iso

    engine = open_database(db_url(args))
    with Session(engine) as s:
        recs = list_messages(s, identifier=args.identifier, status=args.status)
    engine.dispose()
    rows = [
        {
            "message_id": r.id,
            "identifier": r.header.identifier,
            "originator": r.header.originator,
            "serial": r.header.serial,
            "qualifier": r.header.qualifier.value if r.header.qualifier else None,
            "qualifier_serial": r.header.qualifier_serial,
            "status": r.status,
            "kind": r.kind,
            "missions": r.mission_count,
            "airspaces": r.airspace_count,
            "supersedes_id": r.supersedes_id,
            "superseded_by_id": r.superseded_by_id,
            "corrects_id": r.corrects_id,
            "references": r.referenced_message_ids,
            "source": r.source,
            "line": r.start_line,
            "received_at": iso(r.received_at),
            "sha256": r.sha256,
            "warnings": r.warnings,
        }
        for r in recs
    ]
    if args.json:
        print_json(rows)
    else:
        cols = ["message_id", "identifier", "originator", "serial", "qualifier", "status"]
        print_table(rows, [*cols, "missions", "airspaces", "source"])
    return 0


def run_rejections(args: argparse.Namespace) -> int:
    from sqlalchemy.orm import Session

    from gateway.app.intake import format_error
    from gateway.store import list_rejections, open_database
    from gateway.store.views import iso

    engine = open_database(db_url(args))
    with Session(engine) as s:
        rows: list[dict[str, Any]] = [
            {
                "rejection_id": r.id,
                "received_at": iso(r.received_at),
                "source": r.source,
                "line": r.start_line,
                "identifier": r.identifier,
                "size_bytes": r.size_bytes,
                "truncated": r.truncated,
                "sha256": r.sha256,
                "errors": r.errors,
            }
            for r in list_rejections(s)
        ]
    engine.dispose()
    if args.json:
        print_json(rows)
    else:
        for r in rows:
            first = format_error(r["errors"][0]) if r["errors"] else ""
            print(f"#{r['rejection_id']} {r['source'] or '-'}:{r['line'] or '-'} {first}")
        if not rows:
            print("no rejections", file=sys.stderr)
    return 0


def _safe(engine) -> str:  # type: ignore[no-untyped-def]
    return engine.url.render_as_string(hide_password=True)
