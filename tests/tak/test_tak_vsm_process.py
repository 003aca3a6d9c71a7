"""The demo mission played through ``gateway vsm-sim`` and ``gateway tak`` as the separate
processes an operator runs (issue 14 §3): the plan is uploaded with ``gateway upload``, the
simulator flies it and sends its DLI telemetry to the TAK output, and every vehicle event read
back (takproto) is at a position the simulator sent in #4000 (read from the simulator's own
recording), in the order it sent them, along the whole flight; the approved plan's route goes
out as a route."""

from __future__ import annotations

import math
import socket
import subprocess
import time
from pathlib import Path

import pytest

from gateway.dli_upload.codec import decode_datagram
from gateway.dli_upload.recorder import read_recording
from tests.dli._proc import ROOT, env, gateway_cmd, vsm_process
from tests.security._i10b import free_udp_port

takproto = pytest.importorskip("takproto")

pytestmark = pytest.mark.network


def test_cot_track_of_the_demo_mission_flown_by_the_simulator_process(
    tmp_path: Path, approved_demo_crd: Path
) -> None:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.5)
    tak_port = free_udp_port()
    simrec = tmp_path / "sim.mcap"
    tak = subprocess.Popen(
        gateway_cmd(
            "tak",
            "--telemetry",
            f"udp://127.0.0.1:{tak_port}",
            "--to",
            f"udp://127.0.0.1:{rx.getsockname()[1]}",
            "--callsign",
            "HAWK11",
            "--plan",
            "1",
            "--rate",
            "5",
            "--duration",
            "60",
            "--json",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env(),
        cwd=ROOT,
    )
    events: list = []
    try:
        assert tak.stderr is not None
        line = tak.stderr.readline()
        assert f"DLI on udp port {tak_port}" in line, line + tak.stderr.read()
        with vsm_process(
            "--fly",
            "--speed",
            "150",
            "--rate",
            "20",
            "--telemetry-to",
            f"udp://127.0.0.1:{tak_port}",
            "--record",
            str(simrec),
            timeout=60.0,
        ) as (url, sim):
            up = subprocess.run(
                gateway_cmd("upload", str(approved_demo_crd), "--vsm", url, "--rto", "0.1"),
                capture_output=True,
                text=True,
                timeout=60,
                env=env(),
                cwd=ROOT,
            )
            assert up.returncode == 0, up.stdout + up.stderr
            end = time.monotonic() + 12.0
            while time.monotonic() < end:
                try:
                    data = rx.recv(65536)
                except TimeoutError:
                    continue
                events.append(takproto.parse_proto(takproto.xml2proto(data.decode())).cotEvent)
            sim.terminate()
            sim.wait(timeout=10)
    finally:
        tak.terminate()
        _out, err = tak.communicate(timeout=15)
        rx.close()
    vehicle = [e for e in events if e.type == "a-f-A-M-F-Q"]
    routes = [e for e in events if e.type == "b-m-r"]
    assert routes, "the approved plan's route was not sent"
    assert len(vehicle) >= 20, (len(vehicle), err)
    sent = [
        (math.degrees(m.fields["latitude"]), math.degrees(m.fields["longitude"]))
        for _, d, dg in read_recording(simrec)
        if d == "tx"
        for m in decode_datagram(dg, strict=False)
        if m.type == 4000 and m.fields.get("latitude") is not None
    ]
    assert len(sent) >= 40
    index = []
    for e in vehicle:
        assert e.detail.contact.callsign == "HAWK11"
        hits = [
            i
            for i, (la, lo) in enumerate(sent)
            if abs(la - e.lat) < 1e-6 and abs(lo - e.lon) < 1e-6
        ]
        assert hits, f"CoT at {e.lat:.7f},{e.lon:.7f} is no position the simulator sent"
        later = [h for h in hits if not index or h >= index[-1]]
        # in the order the simulator flew them
        assert later, f"CoT at {e.lat:.7f},{e.lon:.7f} goes back along the track"
        index.append(later[0])
    # the track moves with the vehicle: many distinct positions, spread along the flight
    assert len({(round(e.lat, 7), round(e.lon, 7)) for e in vehicle}) >= 10
    assert index[-1] - index[0] >= len(sent) // 3
