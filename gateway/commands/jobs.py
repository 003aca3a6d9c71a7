"""``gateway jobs list|show|cancel``: the service's background jobs (uploads, video)."""

from __future__ import annotations

import argparse

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("jobs", help="background jobs of the service", description=__doc__)
    sub = p.add_subparsers(dest="jobs_command", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="jobs, newest first")
    ls.add_argument(
        "--state",
        choices=["queued", "running", "succeeded", "failed", "cancelled"],
        help="only the jobs in this state",
    )
    ls.add_argument("--kind", help="only the jobs of this kind")
    ls.add_argument(
        "--limit", type=int, default=200, help="at most N jobs, newest first (default 200)"
    )
    add_json_flag(ls)
    ls.set_defaults(func=run_list)
    sh = sub.add_parser("show", help="one job in full")
    sh.add_argument("job_id", type=int, help="the job id (see `gateway jobs list`)")
    add_json_flag(sh)
    sh.set_defaults(func=run_show)
    c = sub.add_parser("cancel", help="ask a job to stop (seen by the instance running it)")
    c.add_argument("job_id", type=int, help="the job id (see `gateway jobs list`)")
    c.add_argument(
        "--by", default=None, help="who cancels it (default $GATEWAY_USER or the login name)"
    )
    add_json_flag(c)
    c.set_defaults(func=run_cancel)


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.service_lists import list_jobs  # not gateway.app.jobs: no ORM (start-up)
    from gateway.commands._table import print_table
    from gateway.store import open_database

    items = list_jobs(
        open_database(db_url(args)), state=args.state, kind=args.kind, limit=args.limit
    )
    if args.json:
        print_json(items)
    else:
        rows = [{**j, "progress": f"{100 * j['progress']:.0f}%"} for j in items]
        print_table(rows, ["id", "kind", "state", "progress", "message", "owner", "created_at"])
    return 0


def run_show(args: argparse.Namespace) -> int:
    from gateway.app.jobs import get_job
    from gateway.store import open_database

    d = get_job(open_database(db_url(args)), args.job_id)
    if args.json:
        print_json(d)
    else:
        for k, v in d.items():
            if v not in (None, "", {}, []):
                print(f"{k:<18}{v}")
    return 0


def run_cancel(args: argparse.Namespace) -> int:
    from gateway.app.jobs import request_cancel
    from gateway.app.plans import current_user
    from gateway.store import open_database

    d = request_cancel(open_database(db_url(args)), args.job_id, by=current_user(args.by))
    if args.json:
        print_json(d)
    else:
        print(
            f"job {d['id']}: {d['state']}{' (cancel requested)' if d['cancel_requested'] else ''}"
        )
    return 0
