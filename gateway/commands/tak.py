"""``gateway tak``: Cursor-on-Target for TAK clients (ATAK, WinTAK, TAK Server) from live DLI
telemetry, an approved plan and the ACO in force.

    gateway vsm-sim --fly --telemetry-to udp://127.0.0.1:5601 &
    gateway tak --telemetry udp://127.0.0.1:5601 --to 'udp://239.2.3.1:6969?ttl=2' \\
        --video udp://239.1.1.1:5000 --plan 1 --airspaces --max-marking UNCLASSIFIED
    gateway tak --telemetry udp://0.0.0.0:5601 --to ssl://takserver:8089 \\
        --cert me.pem --key me.key --ca tak-ca.pem --consumer tak-north

The vehicle (type a-f-A-M-F-Q, callsign, position, course, speed, altitude) with its sensor
cone, the SPI linked to it, the footprint, the plan's route, the active airspaces and a
``__video`` link to the published KLV stream. Nothing above the output's highest marking
(``--max-marking``, or the clearance of ``--consumer``) is sent. See docs/tak.md.
"""

from __future__ import annotations

import argparse
import sys

from gateway.commands._util import add_json_flag, db_url, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tak",
        help="Cursor-on-Target to TAK from live DLI telemetry, a plan and the ACO",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--telemetry",
        required=True,
        metavar="URL",
        help="udp://HOST:PORT to receive DLI datagrams on (as gateway klv live)",
    )
    p.add_argument(
        "--to",
        action="append",
        required=True,
        metavar="URL",
        help="udp://HOST:PORT[?ttl=N] (multicast SA: 239.2.3.1:6969), tcp:// or ssl://HOST:PORT "
        "(a TAK Server streaming input); repeatable",
    )
    p.add_argument("--uid", default="gateway.uav.1", help="the vehicle's CoT uid")
    p.add_argument("--callsign", default=None, help="callsign (default: the DLI call sign)")
    p.add_argument("--video", default=None, metavar="URL", help="the published KLV stream")
    p.add_argument("--plan", type=int, default=None, metavar="ID", help="approved plan's route")
    p.add_argument(
        "--airspaces", action="store_true", help="the airspaces of the ACO in force, as shapes"
    )
    p.add_argument(
        "--classification",
        default=None,
        metavar="MARKING",
        help="marking of the telemetry (default UNCLASSIFIED)",
    )
    mx = p.add_mutually_exclusive_group()
    mx.add_argument(
        "--max-marking",
        default=None,
        metavar="LEVEL",
        help="highest marking this output may carry (default UNCLASSIFIED)",
    )
    mx.add_argument(
        "--consumer", default=None, metavar="NAME", help="the registered consumer it feeds"
    )
    p.add_argument("--rate", type=float, default=1.0, metavar="HZ", help="vehicle events/s")
    p.add_argument(
        "--shapes-every", type=float, default=30.0, metavar="S", help="resend shapes every S s"
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument("--geoid-offset", type=float, default=0.0, metavar="M", help="HAE - MSL, m")
    p.add_argument("--terrain", type=float, default=0.0, metavar="M", help="terrain height, m")
    p.add_argument(
        "--events-every",
        type=float,
        default=0.0,
        metavar="S",
        help="also write vehicle.position / sensor.spi events to the feed, at most every S s "
        "(default 0: none)",
    )
    p.add_argument("--cert", default=None, metavar="PEM", help="client certificate (ssl://)")
    p.add_argument("--key", default=None, metavar="PEM", help="client key (ssl://)")
    p.add_argument("--ca", default=None, metavar="PEM", help="CA of the TAK Server (ssl://)")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gateway.app import tak
    from gateway.errors import ValidationError
    from gateway.klv.dli_mapping import parse_classification
    from gateway.model.classification import Level

    telemetry_c = parse_classification(args.classification)
    max_level = Level.UNCLASSIFIED
    engine = None
    if args.consumer:
        from gateway.app.users import get_consumer
        from gateway.store import open_database

        engine = open_database(db_url(args))
        _, clearance = get_consumer(engine, args.consumer)
        max_level = clearance.level
    elif args.max_marking:
        try:
            max_level = Level.parse(args.max_marking)
        except ValueError:
            raise ValidationError(
                "unknown marking",
                field="--max-marking",
                expected="UNCLASSIFIED .. TOP SECRET",
                got=args.max_marking,
            ) from None
    if engine is None and (args.plan is not None or args.airspaces or args.events_every > 0):
        from gateway.store import open_database

        engine = open_database(db_url(args))
    settings = tak.TakSettings(
        telemetry=args.telemetry,
        to=list(args.to),
        uid=args.uid,
        callsign=args.callsign,
        video_url=args.video,
        plan_id=args.plan,
        airspaces=args.airspaces,
        classification=telemetry_c,
        max_level=max_level,
        rate_hz=args.rate,
        shapes_every_s=args.shapes_every,
        events_every_s=args.events_every,
        geoid_offset_m=args.geoid_offset,
        terrain_m=args.terrain,
        certfile=args.cert,
        keyfile=args.key,
        cafile=args.ca,
    )
    out = tak.build_output(settings, engine)
    print(
        f"tak: DLI on udp port {out.telemetry_port}, CoT to {', '.join(args.to)}, "
        f"up to {max_level.name}",
        file=sys.stderr,
    )
    try:
        rep = out.run(duration=args.duration)
    except KeyboardInterrupt:
        rep = out.report
        rep.stopped_by = "interrupt"
    if args.json:
        print_json(rep.to_dict())
    else:
        print(
            f"sent {rep.sent} CoT events ({rep.vehicle_events} vehicle, {rep.spi_events} SPI, "
            f"{rep.footprint_events} footprint, {rep.shape_events} shapes), "
            f"withheld {rep.withheld} above {max_level.name}"
        )
    return 0 if not rep.errors else 1
