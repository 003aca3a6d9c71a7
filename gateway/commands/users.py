"""``gateway users add|list|revoke|disable|delete|token|role``: users of the service and their API tokens.

``add`` prints the new user's token once: only its SHA-256 is kept. ``revoke`` revokes every
token of the user and disables it, at once on every service instance.
"""

from __future__ import annotations

import argparse

from gateway.commands._util import add_json_flag, db_url, print_json

ROLES = ("viewer", "planner", "approver", "operator", "admin")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "users", help="service users, roles and API tokens", description=__doc__
    )
    sub = p.add_subparsers(dest="users_command", metavar="ACTION", required=True)
    a = sub.add_parser("add", help="add a user and print its API token (once)")
    a.add_argument("name", help="the user's name")
    a.add_argument("--role", required=True, choices=ROLES, help="the user's role")
    a.add_argument("--by", default=None, help="who adds it (audit; default: login name)")
    add_json_flag(a)
    a.set_defaults(func=run_add)
    ls = sub.add_parser("list", help="users, roles, token counts")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)
    r = sub.add_parser("revoke", help="revoke every token of a user and disable it")
    r.add_argument("name", help="the user's name")
    r.add_argument(
        "--by", default=None, help="who does it (default $GATEWAY_USER or the login name)"
    )
    add_json_flag(r)
    r.set_defaults(func=run_revoke)
    for verb, helptext in (
        ("disable", "disable a user: every token revoked, the user kept (audited)"),
        ("delete", "delete a user and every token of it (audited)"),
    ):
        d = sub.add_parser(verb, help=helptext)
        d.add_argument("name", help="the user's name")
        d.add_argument(
            "--by", default=None, help="who does it (default $GATEWAY_USER or the login name)"
        )
        add_json_flag(d)
        d.set_defaults(func=run_delete if verb == "delete" else run_revoke)
    t = sub.add_parser(
        "token",
        help="issue another token for a user (printed once); minted by someone else it is "
        "marked as issued by them, and the two-person rule counts them as acting too",
    )
    t.add_argument("name", help="the user's name")
    t.add_argument(
        "--by", default=None, help="who does it (default $GATEWAY_USER or the login name)"
    )
    add_json_flag(t)
    t.set_defaults(func=run_token)
    ro = sub.add_parser("role", help="change a user's role")
    ro.add_argument("name", help="the user's name")
    ro.add_argument("role", choices=ROLES, help="the new role")
    ro.add_argument(
        "--by", default=None, help="who does it (default $GATEWAY_USER or the login name)"
    )
    ro.set_defaults(func=run_role)


def _engine(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from gateway.store import open_database

    return open_database(db_url(args))


def _by(args: argparse.Namespace) -> str:
    from gateway.app.plans import current_user

    return current_user(args.by)


def run_add(args: argparse.Namespace) -> int:
    from gateway.app.users import add_user

    token = add_user(_engine(args), args.name, args.role, by=_by(args))
    if args.json:
        print_json({"name": args.name, "role": args.role, "token": token})
    else:
        print(token)
    return 0


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.service_lists import list_users  # not gateway.app.users: no ORM (start-up)
    from gateway.commands._table import print_table

    items = list_users(_engine(args))
    if args.json:
        print_json(items)
    else:
        print_table(items, ["name", "role", "active", "tokens", "revoked_tokens", "created_at"])
    return 0


def run_revoke(args: argparse.Namespace) -> int:
    from gateway.app.users import revoke

    n = revoke(_engine(args), args.name, by=_by(args))
    if args.json:
        print_json({"name": args.name, "revoked_tokens": n})
    else:
        print(f"{args.name}: {n} token(s) revoked, user disabled")
    return 0


def run_delete(args: argparse.Namespace) -> int:
    from gateway.app.users import delete_user

    n = delete_user(_engine(args), args.name, by=_by(args))
    if args.json:
        print_json({"name": args.name, "revoked_tokens": n, "deleted": True})
    else:
        print(f"{args.name}: deleted, {n} token(s) revoked")
    return 0


def run_token(args: argparse.Namespace) -> int:
    from gateway.app.users import issue_token

    token = issue_token(_engine(args), args.name, by=_by(args))
    if args.json:
        print_json({"name": args.name, "token": token})
    else:
        print(token)
    return 0


def run_role(args: argparse.Namespace) -> int:
    from gateway.app.users import set_role

    set_role(_engine(args), args.name, args.role, by=_by(args))
    print(f"{args.name}: role {args.role}")
    return 0
