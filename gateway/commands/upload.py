"""``gateway upload PLAN_ID|FILE.crd --vsm udp://HOST:PORT``: upload a mission plan to a VSM.

The plan is an approved plan of the database (by number) or a CRD file. The upload follows
STANAG 4586 Appendix B1 §4.12 (see docs/dli_upload.md): authorisation (#1/#2), capabilities
(#40000 -> #43001, #41000-#41005), Clear Mission, every #13002 with its #13003-#13006 and the
#13001s acknowledged (#17000), Load Mission (#13000 mode 2) and #14000; then, unless
``--no-verify``, a download (#13000 mode 3/4) compared with what was sent. Exit 0 only when the
download equals the plan (or, with ``--no-verify``, when the VSM reports the mission loaded).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gateway.errors import GatewayError, ValidationError

from ._util import add_json_flag, print_json, progress


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "upload",
        help="upload a mission plan to a VSM over the DLI and verify it by download",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("plan", help="approved plan number in the database, or a CRD file")
    p.add_argument(
        "--vsm",
        required=True,
        metavar="udp://HOST:PORT",
        help="the VSM (unicast or multicast group)",
    )
    p.add_argument(
        "--bind", metavar="udp://HOST:PORT", default=None, help="local address (default any)"
    )
    p.add_argument(
        "--record", metavar="FILE.mcap", default=None, help="record every datagram (MCAP)"
    )
    v = p.add_mutually_exclusive_group()
    v.add_argument(
        "--verify",
        dest="verify",
        action="store_true",
        default=True,
        help="download and compare (default)",
    )
    v.add_argument(
        "--no-verify",
        dest="verify",
        action="store_false",
        help="stop when the VSM reports the mission loaded",
    )
    p.add_argument(
        "--cucs-id", type=lambda s: int(s, 0), default=None, help="our DLI ID (default 0x1B200001)"
    )
    p.add_argument(
        "--vsm-id",
        type=lambda s: int(s, 0),
        default=None,
        help="the VSM's DLI ID (default 0x1B000001)",
    )
    p.add_argument(
        "--rto", type=float, default=0.25, help="first retransmission timeout, s (default 0.25)"
    )
    p.add_argument("--max-rto", type=float, default=2.0, help="largest retransmission timeout, s")
    p.add_argument(
        "--retries", type=int, default=10, help="retransmissions per message (default 10)"
    )
    p.add_argument("--window", type=int, default=256, help="unacknowledged messages in flight")
    p.add_argument("--timeout", type=float, default=120.0, help="give up after this many seconds")
    add_json_flag(p)
    p.set_defaults(func=run)


def load_plan(args: argparse.Namespace, ref: str):  # type: ignore[no-untyped-def]
    """The plan and its CRD text: a database plan (approved version) or a CRD file."""
    from gateway import crd

    if ref.isdigit() and not Path(ref).is_file():
        from sqlalchemy.orm import Session

        from gateway.app.plans import get_approved_plan
        from gateway.store import open_database

        from ._util import db_url

        engine = open_database(db_url(args))
        with Session(engine) as session:
            plan = get_approved_plan(session, int(ref))
        return plan, crd.dump_string(plan)
    path = Path(ref)
    if not path.is_file():
        raise ValidationError(f"no such plan file: {ref}", source=ref, rule="PLAN_ID or FILE.crd")
    plan = crd.load_file(path)
    return plan, path.read_text(encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    from gateway.dli_upload.protocol import ClientConfig, UploadClient, result_json
    from gateway.dli_upload.recorder import Recorder
    from gateway.dli_upload.transport import parse_udp_url, run_client

    vsm = parse_udp_url(args.vsm)
    bind = parse_udp_url(args.bind, allow_port_zero=True) if args.bind else None
    plan, crd_text = load_plan(args, args.plan)
    cfg = ClientConfig(
        rto=args.rto,
        max_rto=max(args.rto, args.max_rto),
        max_retries=args.retries,
        window=max(1, args.window),
        verify=args.verify,
    )
    if args.cucs_id is not None:
        cfg.cucs_id = args.cucs_id
    if args.vsm_id is not None:
        cfg.vsm_id = args.vsm_id
    bar = progress(None, "upload", unit="msg", disable=None if not args.json else True)
    state = {"phase": ""}

    def on_progress(done: int, total: int, phase: str) -> None:
        if bar.total != total:
            bar.total = total
        bar.n = done
        if phase != state["phase"]:
            state["phase"] = phase
            bar.set_description(phase)
        bar.refresh()

    client = UploadClient(plan, cfg, on_progress=on_progress)
    rec = Recorder(args.record, plan_crd=crd_text, role="cucs") if args.record else None
    try:
        result = run_client(client, vsm, bind=bind, recorder=rec, timeout=args.timeout)
    finally:
        bar.close()
        if rec is not None:
            rec.close()
    doc = result_json(result)
    doc["vsm"] = str(vsm)
    doc["plan"] = args.plan
    if args.record:
        doc["recording"] = args.record
    if args.json:
        print_json(doc)
    else:
        s = result.stats
        word = {"verified": "OK", "loaded": "LOADED (not verified)"}.get(
            result.status, result.status.upper()
        )
        print(f"{word}: {result.message}")
        print(
            f"  {result.elapsed:.3f} s, {s.messages_sent} messages in {s.datagrams_sent} datagrams sent, "
            f"{s.retransmissions} retransmitted, {s.acks_received} acks, {s.download_rounds} download round(s), "
            f"{s.reconnects} reconnect(s), {s.malformed_datagrams + s.bad_messages} malformed dropped"
        )
        for d in result.differences[:20]:
            print(f"  missing/different: {d}", file=sys.stderr)
    return 0 if result.ok else 1


__all__ = ["GatewayError", "register", "run"]
