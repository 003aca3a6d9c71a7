"""``gateway vehicles add|list|show|remove``: the registry of vehicle links.

A vehicle link is a name for a VSM address (``udp://HOST:PORT``) and the DLI IDs an upload
uses towards it. Uploads go to a link by name (``gateway upload PLAN --vehicle NAME``, ``POST
/uploads`` ``vehicle``, the console's Uploads view), so nobody types an address at upload
time. Links are never edited; ``remove`` disables one (it stays on record under its name and
no upload goes to it), ``remove --delete`` deletes it. Every change is audited.
"""

from __future__ import annotations

import argparse

from gateway.commands._util import add_json_flag, db_url, print_json

_BY_HELP = "who does it, for the audit trail (default $GATEWAY_USER or the login name)"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "vehicles",
        help="registered vehicle links (VSM addresses) uploads go to by name",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="vehicles_command", metavar="ACTION", required=True)
    a = sub.add_parser("add", help="register a vehicle link (audited)")
    a.add_argument(
        "name", help="link name, unique for good (letters, digits, . _ @ -; 1-128 characters)"
    )
    a.add_argument(
        "--vsm", required=True, metavar="udp://HOST:PORT", help="the VSM's address (port 1-65535)"
    )
    a.add_argument(
        "--vsm-id",
        default=None,
        metavar="ID",
        help="the VSM's DLI ID, decimal or 0x hex (default: the upload client's 0x1B000001)",
    )
    a.add_argument(
        "--cucs-id",
        default=None,
        metavar="ID",
        help="our DLI ID towards this VSM, decimal or 0x hex (default 0x1B200001)",
    )
    a.add_argument(
        "--description", default=None, metavar="TEXT", help="what the link is, for people"
    )
    a.add_argument("--by", default=None, help=_BY_HELP)
    add_json_flag(a)
    a.set_defaults(func=run_add)
    ls = sub.add_parser("list", help="registered vehicle links")
    which = ls.add_mutually_exclusive_group()
    which.add_argument(
        "--enabled",
        dest="enabled",
        action="store_const",
        const=True,
        default=None,
        help="only the enabled links (those an upload may use)",
    )
    which.add_argument(
        "--disabled",
        dest="enabled",
        action="store_const",
        const=False,
        help="only the disabled links",
    )
    add_json_flag(ls)
    ls.set_defaults(func=run_list)
    sh = sub.add_parser("show", help="one vehicle link")
    sh.add_argument("name", help="the link's name")
    add_json_flag(sh)
    sh.set_defaults(func=run_show)
    r = sub.add_parser(
        "remove", help="disable a vehicle link (kept on record), or delete it (audited)"
    )
    r.add_argument("name", help="the link's name")
    r.add_argument(
        "--delete",
        action="store_true",
        help="delete the link instead of disabling it (its name may then be registered again)",
    )
    r.add_argument("--by", default=None, help=_BY_HELP)
    add_json_flag(r)
    r.set_defaults(func=run_remove)


def _engine(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from gateway.store import open_database

    return open_database(db_url(args))


def _by(args: argparse.Namespace) -> str:
    from gateway.app.plans import current_user

    return current_user(args.by)


def _line(d: dict) -> str:  # type: ignore[type-arg]
    state = "enabled" if d["enabled"] else f"disabled by {d['disabled_by']}"
    ids = f"vsm-id {d['vsm_id_hex'] or 'default'} cucs-id {d['cucs_id_hex'] or 'default'}"
    return f"{d['name']}: {d['vsm']} ({ids}; {state})"


def run_add(args: argparse.Namespace) -> int:
    from gateway.app.vehicles import add_link

    d = add_link(
        _engine(args),
        args.name,
        args.vsm,
        vsm_id=args.vsm_id,
        cucs_id=args.cucs_id,
        description=args.description,
        by=_by(args),
    )
    print_json(d) if args.json else print(_line(d))
    return 0


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.service_lists import list_links  # not gateway.app.vehicles: no ORM
    from gateway.commands._table import print_table

    items = list_links(_engine(args), enabled=args.enabled)
    if args.json:
        print_json(items)
        return 0
    rows = [
        d
        | {
            "vsm_id": d["vsm_id_hex"] or "default",
            "cucs_id": d["cucs_id_hex"] or "default",
            "state": "enabled" if d["enabled"] else "disabled",
            "description": d["description"] or "",
        }
        for d in items
    ]
    print_table(rows, ["name", "vsm", "vsm_id", "cucs_id", "state", "created_by", "description"])
    return 0


def run_show(args: argparse.Namespace) -> int:
    from gateway.app.vehicles import get_link

    d = get_link(_engine(args), args.name)
    if args.json:
        print_json(d)
        return 0
    print(_line(d))
    print(f"  registered {d['created_at']:%Y-%m-%d %H:%M:%SZ} by {d['created_by']}")
    if d["description"]:
        print(f"  {d['description']}")
    return 0


def run_remove(args: argparse.Namespace) -> int:
    from gateway.app.vehicles import delete_link, disable_link

    fn = delete_link if args.delete else disable_link
    d = fn(_engine(args), args.name, by=_by(args))
    if args.json:
        print_json(d)
    else:
        print(f"{d['name']}: {'deleted' if args.delete else 'disabled'}")
    return 0
