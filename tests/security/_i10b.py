"""Helpers of the markings / publishing / files attacks (branch i10b): talk to the live
service as its users do, and make marked transport streams locally."""

from __future__ import annotations

import socket
import time
from pathlib import Path
from typing import Any

from tests.service.conftest import EXAMPLES, PLACES

UNCLAS_LINE = "CLASSIFICATION:NATO UNCLASSIFIED//"


def ato_marked(marking: str) -> bytes:
    """The demo ATO with another AMPN classification line."""
    text = (EXAMPLES / "demo_ato.txt").read_text()
    assert UNCLAS_LINE in text
    return text.replace(UNCLAS_LINE, f"CLASSIFICATION:{marking}//").encode()


def aco_marked(marking: str) -> bytes:
    text = (EXAMPLES / "demo_aco.txt").read_text()
    assert UNCLAS_LINE in text
    return text.replace(UNCLAS_LINE, f"CLASSIFICATION:{marking}//").encode()


def ingest(live: Any, data: bytes) -> dict[str, Any]:
    with live.client() as c:
        r = c.post(
            "/ingest", content=data, headers=live.h("planner") | {"content-type": "text/plain"}
        )
    assert r.status_code == 200 and r.json()["taken"] >= 1, r.text
    return r.json()


def put_file(live: Any, name: str, data: bytes, marking: str | None) -> Any:
    params = {"name": name} | ({"classification": marking} if marking else {})
    with live.client() as c:
        return c.post(
            "/files",
            params=params,
            content=data,
            headers=live.h("operator") | {"content-type": "application/octet-stream"},
        )


def add_consumer(
    live: Any,
    name: str,
    clearance: str,
    rel: list[str] | None = None,
    endpoints: list[str] | None = None,
) -> dict[str, Any]:
    with live.client() as c:
        r = c.post(
            "/consumers",
            json={
                "name": name,
                "clearance": clearance,
                "releasability": rel or [],
                "endpoints": endpoints or [],
            },
            headers=live.h("admin"),
        )
    assert r.status_code == 201, r.text
    return r.json()


def wait_job(live: Any, job_id: int, timeout: float = 90.0) -> dict[str, Any]:
    t0 = time.monotonic()
    with live.client() as c:
        while time.monotonic() - t0 < timeout:
            d = c.get(f"/jobs/{job_id}", headers=live.h("viewer")).json()
            if d["state"] not in ("queued", "running"):
                return d
            time.sleep(0.05)
    raise AssertionError(f"job {job_id} still running")


def audit(live: Any, **params: Any) -> list[dict[str, Any]]:
    with live.client() as c:
        r = c.get("/audit", params=params, headers=live.h("admin"))
    assert r.status_code == 200, r.text
    return r.json()


def receiver() -> tuple[socket.socket, str]:
    """A UDP socket on loopback and its udp:// address."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.5)
    return rx, f"udp://127.0.0.1:{rx.getsockname()[1]}"


def free_udp_port() -> int:
    """A UDP port of loopback that was free a moment ago (for a listener the code binds)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def drain(rx: socket.socket, wait_s: float = 1.0) -> int:
    """How many datagrams arrive within ``wait_s`` of the last one."""
    n = 0
    rx.settimeout(wait_s)
    while True:
        try:
            rx.recv(65536)
        except TimeoutError:
            return n
        n += 1


def plain_video(tmp: Path, name: str = "v.ts", frames: int = 30) -> bytes:
    from gateway.klv.synth import synth_video

    synth_video(tmp / name, frames=frames)
    return (tmp / name).read_bytes()


def telemetry_csv(tmp: Path, frames: int = 30) -> bytes:
    from gateway.klv.csv_source import write_telemetry_csv
    from gateway.klv.synth import synth_flight

    write_telemetry_csv(tmp / "t.csv", synth_flight(frames))
    return (tmp / "t.csv").read_bytes()


def marked_video(tmp: Path, marking: str, frames: int = 30) -> bytes:
    """A transport stream whose KLV carries ``marking`` in every packet's ST 0102 set (made
    locally, as a sensor or another system would)."""
    from gateway.klv.csv_source import csv_packet_source, read_telemetry_csv
    from gateway.klv.st1402 import insert_klv
    from gateway.model.classification import Classification

    plain_video(tmp, "src.ts", frames)
    telemetry_csv(tmp, frames)
    pff = csv_packet_source(
        read_telemetry_csv(tmp / "t.csv"), classification=Classification.parse(marking)
    )
    insert_klv(tmp / "src.ts", tmp / "marked.ts", pff)
    return (tmp / "marked.ts").read_bytes()


def approved_plan(live: Any, ato: bytes) -> int:
    ingest(live, ato)
    ingest(live, (EXAMPLES / "demo_aco.txt").read_bytes())
    with live.client() as c:
        r = c.post(
            "/plans/from-mission",
            json={"mission_number": "UA102", "places": PLACES},
            headers=live.h("planner"),
        )
        assert r.status_code == 201, r.text
        pid = r.json()["plan_id"]
        r = c.post(f"/plans/{pid}/submit", headers=live.h("planner"))
        assert r.status_code == 200, r.text
        body = {"reason": "t", "version": r.json()["version"], "sha256": r.json()["content_sha256"]}
        r = c.post(f"/plans/{pid}/approve", json=body, headers=live.h("approver"))
        assert r.status_code == 200, r.text
    return pid
