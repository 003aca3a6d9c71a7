"""``gateway publish FILE.ts --to udp://HOST:PORT``: send a transport stream to C4I consumers
over UDP (unicast or multicast), 7 TS packets per datagram, paced in real time by its PCR."""

from __future__ import annotations

import argparse
import os

from gateway.errors import ValidationError

from ._util import add_json_flag, print_json, progress


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "publish", help="send an MPEG-TS file over UDP, paced by its PCR", description=__doc__
    )
    p.add_argument("file", help="MPEG-TS file")
    p.add_argument(
        "--to",
        required=True,
        metavar="URL",
        help="udp://HOST:PORT[?ttl=N&pkt_size=1316] (multicast groups too)",
    )
    p.add_argument("--ttl", type=int, default=None, help="IP TTL (multicast default 1)")
    p.add_argument(
        "--loop",
        nargs="?",
        type=int,
        const=0,
        default=None,
        metavar="N",
        help="repeat the file (N times; no N: until interrupted)",
    )
    p.add_argument(
        "--speed", type=float, default=1.0, help="pace at SPEED times real time (default 1)"
    )
    p.add_argument("--no-pace", action="store_true", help="send as fast as possible")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gateway.klv.publish import parse_udp_url, publish

    if not os.path.isfile(args.file):
        raise ValidationError(
            "no such file",
            source=args.file,
            field="FILE",
            expected="an MPEG-TS file",
            got=args.file,
        )
    target = parse_udp_url(args.to, ttl=args.ttl)
    loop = args.loop is not None
    max_loops = args.loop if loop and args.loop > 0 else None
    size = os.path.getsize(args.file)
    total = size * max_loops if max_loops else (None if loop else size)
    with progress(total, "publish", unit="B") as bar:
        rep = publish(
            args.file,
            target,
            loop=loop,
            max_loops=max_loops,
            pace=not args.no_pace,
            speed=args.speed,
            progress=bar.update,
        )
    if args.json:
        print_json(_as_dict(rep))
    else:
        print(
            f"{rep.target}: {rep.datagrams} datagrams, {rep.packets} TS packets, {rep.bytes} bytes in {rep.wall_s:.2f} s "
            f"({rep.mbit_per_s:.2f} Mbit/s; stream {rep.stream_s:.2f} s, worst lateness {rep.max_late_s * 1000:.1f} ms)"
        )
        for w in rep.warnings:
            print(f"warning: {w}")
    return 0


def _as_dict(rep: object) -> dict[str, object]:
    from dataclasses import asdict

    d = asdict(rep)  # type: ignore[call-overload]
    d["mbit_per_s"] = round(rep.mbit_per_s, 3)  # type: ignore[attr-defined]
    return d
