"""A tick of the TAK output with nothing new since the last one sends the same events again
without building them again; a new sample gives new events."""

from __future__ import annotations

import socket

import pytest

import gateway.klv.dli_mapping as dli_mapping
from gateway.app.tak import TakOutput
from gateway.klv.dli_mapping import MappingOptions
from gateway.klv.telemetry import synthetic_flight
from gateway.tak.transport import CotSender, parse_target


def _received(rx: socket.socket, n: int) -> list[bytes]:
    return [rx.recv(65536) for _ in range(n)]


def test_tick_reuses_the_events_until_telemetry_comes(monkeypatch: pytest.MonkeyPatch) -> None:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    out = TakOutput(
        "udp://127.0.0.1:0",
        [CotSender(parse_target(f"udp://127.0.0.1:{rx.getsockname()[1]}"))],
        callsign="HAWK11",
        rate_hz=10.0,
        options=MappingOptions(geoid_offset_m=47.0),
    )
    built = []
    real = dli_mapping.complete_geometry

    def counting(items, options=None, **kw):  # type: ignore[no-untyped-def]
        built.append(1)
        return real(items, options, **kw)

    monkeypatch.setattr(dli_mapping, "complete_geometry", counting)
    flight = synthetic_flight(2.0)
    series = out.listener.series
    try:
        assert out.tick() == 0  # no telemetry yet
        for t, msgs in flight[:5]:
            for m in msgs:
                series.add(m.type, t, m.fields)
        assert out.tick() == 3  # vehicle, SPI, footprint
        first = _received(rx, 3)
        assert out.tick() == 3
        again = _received(rx, 3)
        assert again == first  # the same events
        assert len(built) == 1  # built once
        t, msgs = flight[5]
        for m in msgs:
            series.add(m.type, t, m.fields)
        assert out.tick() == 3
        new = _received(rx, 3)
        assert len(built) == 2
        assert new[0] != first[0]  # the vehicle has moved on
        assert out.report.vehicle_events == 3 and out.report.no_telemetry_ticks == 1
    finally:
        out.listener.stop()
        rx.close()


class _SlopedGeoid:
    """A geoid whose N changes with the position (m): N at the vehicle and N at the frame
    centre differ, as they do over the kilometres between them."""

    approximate = False

    def __init__(self, base: float, per_deg: float) -> None:
        self.base, self.per_deg = base, per_deg

    def undulation(self, lat: float, lon: float) -> float:
        return self.base + self.per_deg * ((lat - 50.8) + 2.0 * (lon - 4.3))


def _spi_hae(geoid: _SlopedGeoid) -> tuple[float, float, float]:
    import xml.etree.ElementTree as ET

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    out = TakOutput(
        "udp://127.0.0.1:0",
        [CotSender(parse_target(f"udp://127.0.0.1:{rx.getsockname()[1]}"))],
        callsign="HAWK11",
        options=MappingOptions(geoid=geoid, terrain_m=120.0),
    )
    try:
        for t, msgs in synthetic_flight(2.0)[:5]:
            for m in msgs:
                out.listener.series.add(m.type, t, m.fields)
        assert out.tick() == 3
        spi = [ET.fromstring(b) for b in _received(rx, 3)][1]
        assert spi.get("type", "").startswith("b-m-p-s-p-i")
        pt = spi.find("point")
        assert pt is not None
        return float(pt.get("lat", "nan")), float(pt.get("lon", "nan")), float(pt.get("hae", "nan"))
    finally:
        out.listener.stop()
        rx.close()


def test_spi_height_above_ellipsoid_takes_the_geoid_at_the_frame_centre() -> None:
    """The SPI's HAE is its MSL height (tag 25) plus N where the SPI is, not where the vehicle
    is. The ground here is 120 m above the ellipsoid (``terrain_m``), so tag 25 is 120 - N at
    the frame centre and the SPI's HAE must be 120 again (with the vehicle's N it was 121.98)."""
    _, _, hae = _spi_hae(_SlopedGeoid(30.0, 50.0))
    assert hae == pytest.approx(120.0, abs=0.006)
