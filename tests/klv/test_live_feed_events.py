"""``gateway klv live --events-every S``: the live DLI telemetry the KLV path reads also goes to
the event feed as ``vehicle.position`` (and ``sensor.spi``) events, at most one per S s, with
the position the vehicle sent (issue 14 §1); the video goes through as without it."""

from __future__ import annotations

import json
import math
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from gateway.dli_upload.codec import DliMessage, encode_datagram
from gateway.klv.publish import publish
from gateway.klv.synth import synth_video
from gateway.klv.telemetry import DLI_EPOCH_POSIX
from tests.dli._proc import ROOT, env, gateway_cmd

pytestmark = pytest.mark.network

LAT, LON = 50.5, 5.25


def _vsm(tx: socket.socket, port: int, stop: threading.Event) -> None:
    k = 0
    while not stop.is_set():
        k += 1
        m = DliMessage(
            4000,
            {
                "time_stamp": time.time() - DLI_EPOCH_POSIX,
                "latitude": math.radians(LAT + k * 1e-5),
                "longitude": math.radians(LON),
                "altitude": 900.0,
            },
        )
        m.source_id, m.dest_id = 0x1B000001, 0x1B200001
        tx.sendto(encode_datagram([m]), ("127.0.0.1", port))
        stop.wait(0.05)


def test_klv_live_writes_rate_limited_position_events(tmp_path: Path) -> None:
    from gateway.app import events
    from gateway.app.event_docs import data_schema
    from gateway.store import open_database

    jsonschema = pytest.importorskip("jsonschema")
    db = f"sqlite:///{tmp_path / 'gw.db'}"
    video = tmp_path / "v.ts"
    synth_video(video, frames=60, width=64, height=48, fps=30)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    proc = subprocess.Popen(
        gateway_cmd(
            "--db",
            db,
            "klv",
            "live",
            "--video",
            "udp://127.0.0.1:0",
            "--telemetry",
            "udp://127.0.0.1:0",
            "--vsm",
            f"udp://127.0.0.1:{tx.getsockname()[1]}",
            "--to",
            f"udp://127.0.0.1:{rx.getsockname()[1]}",
            "--duration",
            "4",
            "--idle",
            "0",
            "--events-every",
            "0.5",
            "--events-vehicle",
            "HAWK11",
            "--json",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env(),
        cwd=ROOT,
    )
    stop = threading.Event()
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert "DLI on udp port" in line, line + proc.stderr.read()
        vport = int(line.split("video on udp port ")[1].split(",")[0])
        tport = int(line.split("DLI on udp port ")[1].split(",")[0])
        vsm = threading.Thread(target=_vsm, args=(tx, tport, stop), daemon=True)
        t0 = time.monotonic()
        vsm.start()
        time.sleep(0.3)
        publish(video, f"udp://127.0.0.1:{vport}")
        out, err = proc.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        stop.set()
        if proc.poll() is None:
            proc.kill()
        tx.close()
        rx.close()
    assert proc.returncode == 0, out + err
    rep = json.loads(out)
    assert rep["klv_packets"] > 0, json.dumps(rep)
    assert rep["feed_events"]["errors"] == []
    eng = open_database(db)
    try:
        rows = events.read_feed(eng, after=0)
    finally:
        eng.dispose()
    pos = [r for r in rows if r.type == "vehicle.position"]
    assert rep["feed_events"]["written"] == len(rows)
    # about one per 0.5 s over the run (not one per datagram: 20 a second were sent)
    assert 4 <= len(pos) <= math.floor(took / 0.5) + 2, (len(pos), took)
    for r in pos:
        jsonschema.validate(r.event["data"], data_schema(r.type))
        assert r.event["subject"] == "vehicle/HAWK11"
        assert r.event["data"]["lon"] == pytest.approx(LON, abs=1e-7)
        assert LAT < r.event["data"]["lat"] < LAT + 0.01
    lats = [r.event["data"]["lat"] for r in pos]
    assert lats == sorted(lats) and len(set(lats)) == len(lats)  # the newest state each time
