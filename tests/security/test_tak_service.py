"""A TAK output in the service is a registered consumer like any other (issue 14 §2):
``POST /tak`` runs one as a job whose CoT goes only to one of the consumer's registered
endpoints, with nothing above the consumer's clearance; anything else is refused (403, audited)
and not one datagram leaves. The CoT that arrives is decoded by takproto."""

from __future__ import annotations

import math
import socket
import threading
import time
from typing import Any

import pytest

from gateway.dli_upload.codec import DliMessage, encode_datagram
from gateway.klv.telemetry import DLI_EPOCH_POSIX
from tests.security._i10b import (
    add_consumer,
    approved_plan,
    ato_marked,
    audit,
    drain,
    free_udp_port,
    receiver,
    wait_job,
)

takproto = pytest.importorskip("takproto")

pytestmark = pytest.mark.network

LAT, LON, ALT = 50.8125, 4.3875, 1234.5


def _tak(live: Any, role: str = "operator", **body: Any):  # type: ignore[no-untyped-def]
    with live.client() as c:
        return c.post("/tak", json=body, headers=live.h(role))


def _vsm(port: int, stop: threading.Event) -> None:
    """A vehicle sending its #4000 Inertial States at 20 Hz, stamped with the wall clock."""
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        while not stop.is_set():
            m = DliMessage(
                4000,
                {
                    "time_stamp": time.time() - DLI_EPOCH_POSIX,
                    "latitude": math.radians(LAT),
                    "longitude": math.radians(LON),
                    "altitude": ALT,
                },
            )
            tx.sendto(encode_datagram([m]), ("127.0.0.1", port))
            stop.wait(0.05)
    finally:
        tx.close()


def _vehicle_events(rx: socket.socket, want: int, timeout: float = 15.0) -> list[Any]:
    got: list[Any] = []
    end = time.monotonic() + timeout
    rx.settimeout(0.5)
    while len(got) < want and time.monotonic() < end:
        try:
            data = rx.recv(65536)
        except TimeoutError:
            continue
        e = takproto.parse_proto(takproto.xml2proto(data.decode())).cotEvent
        if e.type == "a-f-A-M-F-Q":
            got.append(e)
    return got


def test_tak_job_sends_cot_to_the_consumers_endpoint_until_cancelled(live) -> None:  # type: ignore[no-untyped-def]
    rx, url = receiver()
    port = free_udp_port()
    stop = threading.Event()
    vsm = threading.Thread(target=_vsm, args=(port, stop), daemon=True)
    try:
        add_consumer(live, "tak-north", "UNCLASSIFIED", [], [url])
        r = _tak(
            live,
            consumer="tak-north",
            telemetry=f"udp://127.0.0.1:{port}",
            callsign="HAWK11",
            video="udp://239.1.1.1:5000",
            rate=10,
        )
        assert r.status_code == 202, r.text
        job = r.json()
        assert job["kind"] == "tak" and job["params"]["to"] == url
        vsm.start()
        evs = _vehicle_events(rx, 5)
        assert len(evs) >= 5
        for e in evs:
            assert e.lat == pytest.approx(LAT, abs=1e-6)
            assert e.lon == pytest.approx(LON, abs=1e-6)
            assert e.detail.contact.callsign == "HAWK11"
            assert '<__video url="udp://239.1.1.1:5000"' in e.detail.xmlDetail
        with live.client() as c:
            d = c.get(f"/jobs/{job['id']}", headers=live.h("viewer")).json()
            assert d["state"] == "running"
            assert f"DLI on udp port {port}" in (d["message"] or "")
            r = c.post(f"/jobs/{job['id']}/cancel", headers=live.h("operator"))
            assert r.status_code == 200, r.text
        assert wait_job(live, job["id"], timeout=20)["state"] == "cancelled"
        drain(rx, 0.5)  # what was in flight
        assert drain(rx, 1.0) == 0  # and then nothing more
        started = audit(live, action="tak.started")
        assert [(a["outcome"], a["details"]["to"]) for a in started] == [("ok", url)]
    finally:
        stop.set()
        rx.close()


def test_tak_job_with_a_duration_ends_by_itself(live) -> None:  # type: ignore[no-untyped-def]
    rx, url = receiver()
    port = free_udp_port()
    stop = threading.Event()
    vsm = threading.Thread(target=_vsm, args=(port, stop), daemon=True)
    try:
        add_consumer(live, "tak-south", "SECRET", [], [url])
        r = _tak(live, consumer="tak-south", telemetry=f"udp://127.0.0.1:{port}", duration=2)
        assert r.status_code == 202, r.text
        vsm.start()
        d = wait_job(live, r.json()["id"], timeout=30)
        assert d["state"] == "succeeded", d
        res = d["result"]
        assert res["vehicle_events"] >= 1 and res["withheld"] == 0
        assert res["stopped_by"] == "duration" and res["telemetry_port"] == port
        assert drain(rx) >= res["vehicle_events"]
    finally:
        stop.set()
        rx.close()


def test_tak_to_an_address_that_is_not_the_consumers_is_refused(live) -> None:  # type: ignore[no-untyped-def]
    good, good_url = receiver()
    evil, evil_url = receiver()
    try:
        add_consumer(live, "tak-north", "SECRET", [], [good_url])
        for to in (evil_url, evil_url + "?ttl=4"):
            r = _tak(live, consumer="tak-north", to=to, telemetry="udp://127.0.0.1:5601")
            assert r.status_code == 403, r.text
            assert "not a registered endpoint" in r.json()["message"]
        refused = audit(live, action="tak.started", outcome="refused")
        assert len(refused) == 2 and {a["details"]["to"] for a in refused} == {
            evil_url,
            evil_url + "?ttl=4",
        }
        # a consumer with no endpoint gets no TAK output at all
        add_consumer(live, "tak-none", "SECRET")
        r = _tak(live, consumer="tak-none", telemetry="udp://127.0.0.1:5601")
        assert r.status_code in (400, 422), r.text
        with live.client() as c:
            assert c.get("/jobs", params={"kind": "tak"}, headers=live.h("viewer")).json() == []
        assert drain(evil, 0.3) == 0
    finally:
        good.close()
        evil.close()


def test_tak_above_the_consumers_clearance_is_refused(live) -> None:  # type: ignore[no-untyped-def]
    rx, url = receiver()
    try:
        add_consumer(live, "tak-north", "UNCLASSIFIED", [], [url])
        # SECRET telemetry to an UNCLASSIFIED consumer
        r = _tak(
            live,
            consumer="tak-north",
            telemetry="udp://127.0.0.1:5601",
            classification="NATO SECRET",
        )
        assert r.status_code == 403, r.text
        # the route of a SECRET plan to it
        pid = approved_plan(live, ato_marked("NATO SECRET"))
        r = _tak(live, consumer="tak-north", telemetry="udp://127.0.0.1:5601", plan=pid)
        assert r.status_code == 403, r.text
        refused = audit(live, action="tak.started", outcome="refused")
        assert len(refused) == 2
        assert all(a["details"]["consumer"] == "tak-north" for a in refused)
        with live.client() as c:
            assert c.get("/jobs", params={"kind": "tak"}, headers=live.h("viewer")).json() == []
        assert drain(rx, 0.3) == 0
    finally:
        rx.close()


def test_tak_needs_an_operator_and_a_sane_request(live) -> None:  # type: ignore[no-untyped-def]
    rx, url = receiver()
    try:
        add_consumer(live, "tak-north", "UNCLASSIFIED", [], [url])
        ok = {"consumer": "tak-north", "telemetry": "udp://127.0.0.1:5601"}
        for role in ("viewer", "planner", "approver"):
            assert _tak(live, role, **ok).status_code == 403
        bad = [
            {"telemetry": "udp://127.0.0.1:53"},  # a privileged port
            {"telemetry": "tcp://127.0.0.1:5601"},
            {"rate": 0},
            {"rate": 1000},
            {"uid": "a b<c>"},
            {"video": 'udp://x"/><evil/>'},
            {"consumer": "nobody"},
        ]
        for b in bad:
            r = _tak(live, **(ok | b))
            assert r.status_code in (400, 404, 422), (b, r.text)
        with live.client() as c:
            assert c.get("/jobs", params={"kind": "tak"}, headers=live.h("viewer")).json() == []
        assert drain(rx, 0.3) == 0
    finally:
        rx.close()
