"""``gateway events tail|list|relay|clearance|schema|asyncapi``: the event feed.

Every state change (message stored, plan approved, upload verified ...) writes a CloudEvent
into the outbox in its own transaction; a relay (in ``gateway serve``, or ``gateway events
relay``) publishes them to NATS JetStream. ``tail`` follows the feed: from JetStream when a
NATS server is given (``--nats URL`` or ``$GATEWAY_NATS_URL``), else from the database.
See docs/events.md.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import sys
import time
from typing import Any

from gateway.commands._util import add_json_flag, db_url, print_json


def _nats_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--nats",
        metavar="URL",
        default=None,
        help="NATS server (default $GATEWAY_NATS_URL), e.g. nats://127.0.0.1:4222",
    )
    p.add_argument(
        "--stream",
        default=None,
        help="JetStream stream of the feed (default $GATEWAY_NATS_STREAM, else GATEWAY)",
    )
    p.add_argument(
        "--prefix",
        default=None,
        help="first token of the subjects (default $GATEWAY_NATS_PREFIX, else gateway)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "events",
        help="the event feed (outbox, NATS JetStream relay, tail)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="events_command", metavar="ACTION", required=True)

    t = sub.add_parser("tail", help="follow the feed (JetStream with --nats, else the database)")
    _nats_arg(t)
    t.add_argument(
        "--type",
        action="append",
        default=[],
        metavar="TYPE",
        help="only this event type (repeatable), e.g. plan.approved",
    )
    t.add_argument("--all", action="store_true", help="from the start of the feed, not new only")
    t.add_argument("--count", type=int, default=None, metavar="N", help="stop after N events")
    t.add_argument(
        "--timeout", type=float, default=None, metavar="S", help="stop after S s without events"
    )
    t.add_argument(
        "--from-db", action="store_true", help="read the database outbox even with --nats"
    )
    add_json_flag(t)
    t.set_defaults(func=run_tail)

    ls = sub.add_parser("list", help="events in the outbox (published or not)")
    ls.add_argument("--pending", action="store_true", help="only those not yet published")
    ls.add_argument("--type", action="append", default=[], metavar="TYPE", help="repeatable")
    ls.add_argument("--after", type=int, default=0, metavar="SEQ", help="after this sequence")
    ls.add_argument("--limit", type=int, default=100, help="at most this many (default 100)")
    add_json_flag(ls)
    ls.set_defaults(func=run_list)

    r = sub.add_parser("relay", help="run the outbox relay in the foreground")
    _nats_arg(r)
    r.add_argument("--once", action="store_true", help="publish what is pending, then exit")
    add_json_flag(r)
    r.set_defaults(func=run_relay)

    c = sub.add_parser("clearance", help="set what a service user may read of the feed")
    c.add_argument("name", help="user name")
    c.add_argument("--level", required=True, help="UNCLASSIFIED, RESTRICTED ... TOP_SECRET")
    c.add_argument("--rel", default="", metavar="CODES", help="nations, e.g. GBR,USA")
    c.add_argument("--by", default=None, help="who sets it (default: the login name)")
    add_json_flag(c)
    c.set_defaults(func=run_clearance)

    s = sub.add_parser("schema", help="the JSON Schema of an event type's data (or all)")
    s.add_argument("type", nargs="?", default=None, help="event type, e.g. plan.approved")
    s.set_defaults(func=run_schema)

    a = sub.add_parser("asyncapi", help="the AsyncAPI document of the feed (JSON)")
    a.set_defaults(func=run_asyncapi)


def _nats_url(args: argparse.Namespace) -> str | None:
    return args.nats or os.environ.get("GATEWAY_NATS_URL") or None


def _stream(args: argparse.Namespace) -> str:
    return args.stream or os.environ.get("GATEWAY_NATS_STREAM") or "GATEWAY"


def _prefix(args: argparse.Namespace) -> str:
    return args.prefix or os.environ.get("GATEWAY_NATS_PREFIX") or "gateway"


def _check_types(types: list[str]) -> list[str]:
    from gateway.app.event_types import TYPES, short_type
    from gateway.errors import ValidationError

    out = [short_type(t) for t in types]
    for t in out:
        if t not in TYPES:
            raise ValidationError(
                f"unknown event type {t!r}",
                field="--type",
                expected="|".join(TYPES),
                got=t,
            )
    return out


def _line(ev: dict[str, Any], seq: int | None) -> str:
    from gateway.app import events

    return (
        f"{seq if seq is not None else '-':>6} {ev.get('time', '')} "
        f"{ev.get('classification', ''):<12} {events.short_type(ev.get('type', '')):<22} "
        f"{ev.get('subject', '')}"
    )


def _emit_out(ev: dict[str, Any], seq: int | None, as_json: bool) -> None:
    if as_json:
        print(json.dumps(ev, separators=(",", ":"), ensure_ascii=False), flush=True)
    else:
        print(_line(ev, seq), flush=True)


def run_tail(args: argparse.Namespace) -> int:
    types = _check_types(args.type)
    url = _nats_url(args)
    if url and not args.from_db:
        try:
            return asyncio.run(_tail_nats(args, url, types))
        except KeyboardInterrupt:
            return 0
    try:
        return _tail_db(args, types)
    except KeyboardInterrupt:
        return 0


def _tail_db(args: argparse.Namespace, types: list[str]) -> int:
    from gateway.app import events
    from gateway.store import open_database

    engine = open_database(db_url(args))
    after = 0 if args.all else events.last_seq(engine)
    seen = 0
    last = time.monotonic()
    while True:
        rows = events.read_feed(engine, after=after, limit=500, types=types or None)
        for r in rows:
            after = r.seq
            _emit_out(r.event, r.seq, args.json)
            seen += 1
            last = time.monotonic()
            if args.count is not None and seen >= args.count:
                return 0
        if args.timeout is not None and time.monotonic() - last >= args.timeout:
            return 0
        if len(rows) < 500:
            time.sleep(0.2)


async def _tail_nats(args: argparse.Namespace, url: str, types: list[str]) -> int:
    import nats
    from nats.errors import TimeoutError as NatsTimeout
    from nats.js.api import DeliverPolicy

    from gateway.app import events
    from gateway.errors import GatewayError

    try:
        nc = await nats.connect(url, connect_timeout=3, max_reconnect_attempts=-1)
    except (nats.errors.Error, OSError, TimeoutError) as exc:
        raise GatewayError(
            f"cannot reach NATS at {url}: {exc or type(exc).__name__}",
            field="--nats",
            rule="a reachable NATS server",
        ) from None
    try:
        js = nc.jetstream()
        prefix = _prefix(args)
        try:
            sub = await js.subscribe(
                f"{prefix}.>",
                stream=_stream(args),
                ordered_consumer=True,
                deliver_policy=DeliverPolicy.ALL if args.all else DeliverPolicy.NEW,
            )
        except (nats.errors.Error, OSError, TimeoutError) as exc:
            raise GatewayError(
                f"cannot follow stream {_stream(args)}: {exc or type(exc).__name__}",
                field="--stream",
                rule="the relay has created the stream (it does on its first connection)",
            ) from None
        seen = 0
        last = time.monotonic()
        while True:
            wait = 1.0
            if args.timeout is not None:
                wait = max(0.05, min(wait, args.timeout - (time.monotonic() - last)))
            try:
                msg = await sub.next_msg(timeout=wait)
            except NatsTimeout:
                if args.timeout is not None and time.monotonic() - last >= args.timeout:
                    return 0
                continue
            last = time.monotonic()
            try:
                ev = json.loads(msg.data)
            except ValueError:
                print(f"events: not JSON on {msg.subject}", file=sys.stderr)
                continue
            if types and events.short_type(ev.get("type", "")) not in types:
                continue
            seq = msg.metadata.sequence.stream if msg.metadata else None
            _emit_out(ev, seq, args.json)
            seen += 1
            if args.count is not None and seen >= args.count:
                return 0
    finally:
        await nc.close()


def run_list(args: argparse.Namespace) -> int:
    from gateway.app.service_lists import read_feed  # not gateway.app.events: no ORM
    from gateway.commands._table import print_table
    from gateway.store import open_database

    rows = read_feed(
        open_database(db_url(args)),
        after=args.after,
        limit=args.limit,
        types=_check_types(args.type) or None,
        pending_only=args.pending,
    )
    if args.json:
        print_json([{"seq": r.seq, "published": r.published, "event": r.event} for r in rows])
        return 0
    print_table(
        [
            {
                "seq": r.seq,
                "time": r.event.get("time"),
                "classification": r.event.get("classification"),
                "type": r.type,
                "subject": r.event.get("subject", ""),
                "published": "yes" if r.published else "no",
            }
            for r in rows
        ],
        ["seq", "time", "classification", "type", "subject", "published"],
    )
    return 0


def run_relay(args: argparse.Namespace) -> int:
    from gateway.app.relay import Relay, pending_count
    from gateway.errors import GatewayError
    from gateway.store import open_database

    url = _nats_url(args)
    if not url:
        raise GatewayError(
            "no NATS server: give --nats URL or set GATEWAY_NATS_URL",
            field="--nats",
            rule="the relay publishes to NATS JetStream",
        )
    engine = open_database(db_url(args))
    relay = Relay(engine, url, stream=_stream(args), prefix=_prefix(args))
    if args.once:
        try:
            n = asyncio.run(relay.run_until_idle())
        except (ConnectionError, TimeoutError) as exc:
            raise GatewayError(
                f"relay: {exc}", field="--nats", rule="a reachable NATS server"
            ) from None
        out = {
            "published": n,
            "duplicates": relay.stats.duplicates,
            "pending": pending_count(engine),
        }
        if args.json:
            print_json(out)
        else:
            print(
                f"published {n} events ({out['duplicates']} already in JetStream), {out['pending']} pending"
            )
        return 0
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(relay.run())
    return 0


def run_clearance(args: argparse.Namespace) -> int:
    from gateway.app import events
    from gateway.app.plans import current_user
    from gateway.store import open_database

    d = events.set_user_clearance(
        open_database(db_url(args)),
        args.name,
        args.level,
        [x for x in args.rel.split(",") if x.strip()],
        by=current_user(args.by),
    )
    if args.json:
        print_json(d)
    else:
        print(
            f"{d['user']}: reads events up to {d['level']} REL {','.join(d['releasable_to']) or '-'}"
        )
    return 0


def run_schema(args: argparse.Namespace) -> int:
    from gateway.app import event_docs

    if args.type is None:
        print_json(event_docs.all_schemas())
        return 0
    print_json(event_docs.data_schema(_check_types([args.type])[0]))
    return 0


def run_asyncapi(args: argparse.Namespace) -> int:
    from gateway.app import event_docs

    print_json(event_docs.asyncapi())
    return 0
