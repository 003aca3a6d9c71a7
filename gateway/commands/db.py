"""``gateway db``: migrate the mission database and look at what it holds."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "db",
        help="mission database: upgrade (migrate), current revision, backup, restore, messages, rejections",
        description="Migrate the mission database (Alembic, db/) and list what it holds. "
        "The database is --db URL, $GATEWAY_DB_URL, or the SQLite file under $GATEWAY_HOME. "
        "Backup and restore: `db backup FILE`, `db restore FILE` (docs/store.md).",
    )
    sub = p.add_subparsers(dest="db_command", metavar="ACTION", required=True)

    up = sub.add_parser("upgrade", help="migrate the database to the newest revision")
    up.add_argument("--revision", default="head", help="target revision (default: head)")
    add_json_flag(up)
    up.set_defaults(func=run_upgrade)

    cur = sub.add_parser("current", help="show the database's revision and the newest one")
    add_json_flag(cur)
    cur.set_defaults(func=run_current)

    bk = sub.add_parser(
        "backup",
        help="copy the database to FILE (SQLite: online backup API, safe while the service "
        "runs; PostgreSQL: pg_dump)",
        description="SQLite: a consistent snapshot by SQLite's online backup API, safe while "
        "the service runs and writes; the copy is checked (integrity_check) before it takes "
        "FILE's name. PostgreSQL: pg_dump --format=custom (only the URL's search_path schema "
        "when it sets one), run when pg_dump is on PATH; otherwise the error gives the "
        "documented pg_dump / pg_restore commands.",
    )
    bk.add_argument("file", metavar="FILE", help="the backup file to write")
    bk.add_argument("--force", action="store_true", help="replace FILE if it exists")
    add_json_flag(bk)
    bk.set_defaults(func=run_backup)

    rs = sub.add_parser(
        "restore",
        help="put a `gateway db backup` FILE in place of the database (stop the service first)",
        description="The backup is checked (SQLite integrity, a schema revision this gateway "
        "knows: a backup from a newer release is refused) and replaces the database; run "
        "`gateway db upgrade` after restoring an older one. PostgreSQL: pg_restore --clean "
        "--if-exists --no-owner --single-transaction.",
    )
    rs.add_argument("file", metavar="FILE", help="the backup file to restore")
    rs.add_argument(
        "--force", action="store_true", help="replace a database that holds tables already"
    )
    add_json_flag(rs)
    rs.set_defaults(func=run_restore)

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
    """Exit 1 when the database is at a revision this gateway does not know (newer)."""
    from gateway.store.database import (
        create_db_engine,
        current_revision,
        head_revision,
        known_revisions,
    )

    engine = create_db_engine(db_url(args))
    try:
        rev = current_revision(engine)
    finally:
        engine.dispose()
    head = head_revision()
    known = rev is None or rev in known_revisions()
    if args.json:
        print_json(
            {
                "url": _safe(engine),
                "current": rev,
                "head": head,
                "up_to_date": rev == head,
                "known": known,
            }
        )
    else:
        if rev == head:
            state = "up to date"
        elif known:
            state = "run `gateway db upgrade`"
        else:
            state = "unknown to this gateway: written by a newer release; install that release"
        print(f"database {_safe(engine)}: revision {rev or '(none)'}, newest {head} ({state})")
    return 0 if known else 1


def run_backup(args: argparse.Namespace) -> int:
    from gateway.store.backup import backup

    res = backup(db_url(args), args.file, force=args.force)
    if args.json:
        print_json(res.to_dict())
    else:
        print(
            f"backed up {res.source} (revision {res.revision}) to {res.target}: "
            f"{res.size_bytes} bytes ({res.method})"
        )
    return 0


def run_restore(args: argparse.Namespace) -> int:
    from gateway.store.backup import restore
    from gateway.store.database import head_revision

    res = restore(db_url(args), args.file, force=args.force)
    if args.json:
        print_json({**res.to_dict(), "head": head_revision()})
    else:
        then = "" if res.revision == head_revision() else "; now run `gateway db upgrade`"
        print(f"restored {res.target} from {res.source} (revision {res.revision}){then}")
    return 0


def run_messages(args: argparse.Namespace) -> int:
    from gateway.commands._table import print_table
    from gateway.store import open_database
    from gateway.store.message_tables import message_listing  # Core: no ORM, no model

    engine = open_database(db_url(args))
    try:
        with engine.connect() as conn:
            listed = message_listing(conn, identifier=args.identifier, status=args.status)
    finally:
        engine.dispose()
    rows = []
    for m in listed:
        r = m.row
        rows.append(
            {
                "message_id": r.id,
                "identifier": r.identifier,
                "originator": r.originator,
                "serial": r.serial,
                "qualifier": r.qualifier,
                "qualifier_serial": r.qualifier_serial,
                "status": r.status,
                "kind": r.kind,
                "missions": m.mission_count,
                "airspaces": m.airspace_count,
                "supersedes_id": r.supersedes_id,
                "superseded_by_id": r.superseded_by_id,
                "corrects_id": r.corrects_id,
                "references": [x.referenced_message_id for x in m.references],
                "source": r.source,
                "line": r.start_line,
                "received_at": r.received_at,
                "sha256": r.sha256,
                "warnings": list(r.warnings or []),
            }
        )
    if args.json:
        print_json(rows)
    else:
        cols = ["message_id", "identifier", "originator", "serial", "qualifier", "status"]
        print_table(rows, [*cols, "missions", "airspaces", "source"])
    return 0


def run_rejections(args: argparse.Namespace) -> int:
    from gateway.errors import format_error
    from gateway.store import open_database
    from gateway.store.message_tables import rejection_listing  # Core: no ORM

    engine = open_database(db_url(args))
    try:
        with engine.connect() as conn:
            rows: list[dict[str, Any]] = [
                {
                    "rejection_id": r.id,
                    "received_at": r.received_at,
                    "source": r.source,
                    "line": r.start_line,
                    "identifier": r.identifier,
                    "size_bytes": r.size_bytes,
                    "truncated": r.truncated,
                    "sha256": r.sha256,
                    "errors": r.errors,
                }
                for r in rejection_listing(conn)
            ]
    finally:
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
