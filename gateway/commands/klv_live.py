"""``gateway klv live``: insert EG0601 KLV into a live UDP transport stream from live DLI
telemetry (gateway/klv/live.py; docs/klv_telemetry.md)."""

from __future__ import annotations

import argparse
import sys

from ._util import add_json_flag, db_url, print_json


def register_subcommand(sub: argparse._SubParsersAction) -> None:
    lv = sub.add_parser(
        "live",
        help="live: KLV from live DLI telemetry into a live UDP stream (latency reported)",
        description=__doc__,
    )
    lv.add_argument("--video", required=True, metavar="URL", help="udp://HOST:PORT to listen on")
    lv.add_argument(
        "--telemetry",
        required=True,
        metavar="URL",
        help="udp://HOST:PORT to receive DLI datagrams on (#4000, #3009, #3002, #3, #21101)",
    )
    lv.add_argument(
        "--vsm",
        required=True,
        metavar="URL",
        help="udp://HOST:PORT the VSM sends its telemetry from; datagrams from anywhere else "
        "are dropped and reported",
    )
    lv.add_argument(
        "--vsm-id",
        type=lambda s: int(s, 0),
        default=0x1B000001,
        help="the VSM's DLI ID: messages with another Source ID are dropped (default 0x1B000001)",
    )
    lv.add_argument(
        "--cucs-id",
        type=lambda s: int(s, 0),
        default=0x1B200001,
        help="our DLI ID: messages addressed to neither it nor broadcast are dropped "
        "(default 0x1B200001)",
    )
    lv.add_argument("--to", required=True, metavar="URL", help="udp://HOST:PORT[?ttl=N] to send to")
    mode = lv.add_mutually_exclusive_group()
    mode.add_argument(
        "--sync",
        dest="mode",
        action="store_const",
        const="sync",
        help="carry the KLV as synchronous metadata, time-stamped with the video (default)",
    )
    mode.add_argument(
        "--async",
        dest="mode",
        action="store_const",
        const="async",
        help="carry the KLV as asynchronous metadata",
    )
    lv.set_defaults(mode="sync")
    lv.add_argument("--rate", type=float, default=None, metavar="HZ", help="KLV packets per second")
    lv.add_argument(
        "--duration", type=float, default=None, metavar="S", help="stop after S seconds"
    )
    lv.add_argument(
        "--idle",
        type=float,
        default=5.0,
        metavar="S",
        help="stop S seconds after the last video datagram (default 5; 0: never)",
    )
    lv.add_argument("--terrain", type=float, default=0.0, metavar="M", help="terrain height (m)")
    lv.add_argument("--classification", default=None, metavar="MARKING", help="tag 48 marking")
    lv.add_argument(
        "--events-every",
        type=float,
        default=0.0,
        metavar="S",
        help="also write vehicle.position / sensor.spi events to the event feed of the "
        "database, at most every S s (default 0: none; docs/events.md)",
    )
    lv.add_argument(
        "--events-vehicle",
        default="gateway.uav.1",
        metavar="NAME",
        help="the vehicle those events name (default gateway.uav.1, the TAK output's uid)",
    )
    add_json_flag(lv)
    lv.set_defaults(func=run_live_command)


def run_live_command(args: argparse.Namespace) -> int:
    from gateway.klv.dli_mapping import MappingOptions, parse_classification
    from gateway.klv.live import LiveInserter

    opts = MappingOptions(
        terrain_m=args.terrain, classification=parse_classification(args.classification)
    )
    live = LiveInserter(
        args.video,
        args.telemetry,
        args.to,
        mode=args.mode,
        rate=args.rate,
        options=opts,
        vsm=args.vsm,
        vsm_id=args.vsm_id,
        cucs_id=args.cucs_id,
    )
    pump = None
    if args.events_every > 0:
        from gateway.app.events import TelemetryEvents
        from gateway.app.tak import TelemetryEventPump
        from gateway.store import open_database

        tevents = TelemetryEvents(
            open_database(db_url(args)),
            vehicle=args.events_vehicle,
            min_interval_s=args.events_every,
            classification=opts.classification,
        )
        pump = TelemetryEventPump(live.listener.series, tevents, opts).start()
    print(
        f"klv live: video on udp port {live.video_port}, DLI on udp port {live.telemetry_port}, "
        f"output to {args.to}",
        file=sys.stderr,
    )
    try:
        rep = live.run(duration=args.duration, idle=args.idle or None)
    except KeyboardInterrupt:  # pragma: no cover - interactive
        return 130
    finally:
        if pump is not None:
            pump.stop()
    if args.json:
        feed = {} if pump is None else {"written": pump.tevents.sent, "errors": pump.errors}
        print_json(rep.to_dict() | ({"feed_events": feed} if feed else {}))
    else:
        lat = rep.latency_ms
        age = rep.telemetry_age_ms
        print(
            f"{rep.video} -> {rep.output}: {rep.datagrams_in} datagrams in, {rep.datagrams_out} out, "
            f"{rep.frames} frames, {rep.klv_packets} KLV packets ({rep.mode}), "
            f"{rep.frames_without_telemetry} frames before telemetry; {rep.wall_s:.1f} s ({rep.stopped_by})"
        )
        if lat.get("count"):
            print(
                f"added latency per datagram: mean {lat['mean']} ms, p95 {lat['p95']} ms, "
                f"max {lat['max']} ms"
            )
        if age.get("count"):
            print(f"telemetry age at insertion: p50 {age['p50']} ms, max {age['max']} ms")
        tm = rep.telemetry_stats
        print(
            f"DLI: {tm.get('datagrams', 0)} datagrams, {tm.get('messages', 0)} messages "
            f"({tm.get('bad_datagrams', 0)} bad datagrams, {tm.get('bad_messages', 0)} bad messages)"
        )
        for d in rep.link.get("dropped", []):
            print(f"dropped: {d}")
        if pump is not None:
            print(f"feed: {pump.tevents.sent} vehicle.position / sensor.spi events written")
            for e in pump.errors:
                print(f"feed error: {e}")
    if rep.datagrams_in == 0:
        print("error: no video received", file=sys.stderr)
        return 1
    return 0
