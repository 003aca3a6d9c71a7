"""Cursor-on-Target event XML (CoT 2.0 base schema: ``event``, ``point``, ``detail``).

Event types used (the MIL-STD-2525 derived CoT type tree):

* ``a-f-A-M-F-Q`` the vehicle: atom, friendly, air, military, fixed wing, UAV (drone);
* ``b-m-p-s-p-i`` the sensor point of interest (SPI), linked to the vehicle (``p-p``);
* ``u-d-f`` a drawn closed shape: the sensor footprint on the ground, and an airspace;
* ``u-d-c-c`` a drawn circle: a circular airspace;
* ``b-m-r`` a route with its waypoints as ``link`` points.

The vehicle's ``detail`` holds ``contact`` (callsign), ``track`` (course, speed),
``sensor`` (azimuth, field of view, range: what TAK clients draw as the camera cone) and
``__video`` (the URL of the published KLV stream, so ATAK offers to open it). Heights are
``hae`` (height above the WGS 84 ellipsoid), as CoT defines; the reference the telemetry gave
(MSL) and the geoid offset used are in ``precisionlocation``'s ``altsrc`` and ``remarks``.
Every event carries the gateway's marking in ``__gateway`` (``classification``) and the
``remarks``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from functools import lru_cache
from xml.sax.saxutils import escape as _escape
from xml.sax.saxutils import quoteattr as _quoteattr

UAV_TYPE = "a-f-A-M-F-Q"
SPI_TYPE = "b-m-p-s-p-i"
SHAPE_TYPE = "u-d-f"
CIRCLE_TYPE = "u-d-c-c"
ROUTE_TYPE = "b-m-r"
WAYPOINT_TYPE = "b-m-p-w"
UNKNOWN_ERROR = 9999999.0  # CoT's "unknown" circular / linear error


@lru_cache(maxsize=4096)
def quoteattr(v: str) -> str:
    """An XML attribute value, quoted and escaped (cached: uids, callsigns and types repeat
    in every event)."""
    return _quoteattr(v)


def cot_time(t: datetime) -> str:
    """``2026-12-24T22:10:03.123Z`` (UTC, milliseconds truncated)."""
    if t.tzinfo is not UTC:
        t = t.astimezone(UTC)
    # datetime's own formatting truncates to milliseconds, as CoT wants; then "+00:00" -> "Z"
    return t.isoformat(timespec="milliseconds")[:-6] + "Z"


_FORMATS = {d: f"%.{d}f" for d in range(10)}


def _num(v: float, digits: int = 7) -> str:
    s = (_FORMATS[digits] % v).rstrip("0").rstrip(".")
    return s if s not in ("-0", "") else "0"


@dataclass(slots=True)
class CotEvent:
    """One CoT event; :meth:`xml` gives its bytes."""

    uid: str
    type: str
    lat: float
    lon: float
    hae: float | None
    time: datetime
    stale_s: float
    how: str = "m-g"
    ce: float = UNKNOWN_ERROR
    le: float = UNKNOWN_ERROR
    detail: str = ""
    level: int = 0  # classification level of the content (0 U .. 4 TS)

    def xml(self) -> bytes:
        times = _times(self.time, self.stale_s)
        hae = _num(self.hae, 2) if self.hae is not None else _UNKNOWN_HAE
        ce = _UNKNOWN_CE if self.ce == UNKNOWN_ERROR else _num(self.ce, 1)
        le = _UNKNOWN_CE if self.le == UNKNOWN_ERROR else _num(self.le, 1)
        return (
            f'{_head(self.uid, self.type, self.how)}{times}<point lat="{_num(self.lat)}" '
            f'lon="{_num(self.lon)}" hae="{hae}" ce="{ce}" le="{le}"/>'
            f"<detail>{self.detail}</detail></event>"
        ).encode()


_UNKNOWN_HAE = _num(UNKNOWN_ERROR, 1)
_UNKNOWN_CE = _num(UNKNOWN_ERROR, 1)


@lru_cache(maxsize=1024)
def _head(uid: str, type_: str, how: str) -> str:
    """The start of an event's XML up to its times (built once per uid, type and how)."""
    return (
        '<?xml version="1.0" encoding="UTF-8" standalone="yes"?>'
        f'<event version="2.0" uid={quoteattr(uid)} type={quoteattr(type_)} '
        f"how={quoteattr(how)} "
    )


_LAST_TIMES: tuple[datetime, float, str] | None = None


def _times(t: datetime, stale_s: float) -> str:
    """``time="..." start="..." stale="...">``; the events of one update share their time,
    so the text of the last one is kept."""
    global _LAST_TIMES
    last = _LAST_TIMES
    if last is not None and last[0] == t and last[1] == stale_s:
        return last[2]
    now = cot_time(t)
    text = f'time="{now}" start="{now}" stale="{cot_time(t + timedelta(seconds=stale_s))}">'
    _LAST_TIMES = (t, stale_s, text)
    return text


@lru_cache(maxsize=64)
def _marking(marking: str | None) -> str:
    if not marking:
        return ""
    return f"<__gateway classification={quoteattr(marking)}/>"


def _remarks(text: str) -> str:
    return f"<remarks>{_escape(text)}</remarks>" if text else ""


def vehicle_event(
    *,
    uid: str,
    callsign: str,
    lat: float,
    lon: float,
    hae: float | None,
    time: datetime,
    course_deg: float | None = None,
    speed_mps: float | None = None,
    alt_msl_m: float | None = None,
    sensor_azimuth_deg: float | None = None,
    sensor_elevation_deg: float | None = None,
    sensor_hfov_deg: float | None = None,
    sensor_vfov_deg: float | None = None,
    sensor_range_m: float | None = None,
    sensor_roll_deg: float | None = None,
    video_url: str | None = None,
    marking: str | None = None,
    level: int = 0,
    stale_s: float = 10.0,
) -> CotEvent:
    """The vehicle: position, course / speed, the sensor cone and the video link."""
    d = [f"<contact callsign={quoteattr(callsign)}/>"]
    if course_deg is not None or speed_mps is not None:
        d.append(
            f'<track course="{_num((course_deg or 0.0) % 360.0, 2)}" '
            f'speed="{_num(speed_mps or 0.0, 2)}"/>'
        )
    d.append('<precisionlocation geopointsrc="GPS" altsrc="GPS"/>')
    if sensor_azimuth_deg is not None:
        attrs = [f'azimuth="{_num(sensor_azimuth_deg % 360.0, 2)}"']
        if sensor_hfov_deg is not None:
            attrs.append(f'fov="{_num(sensor_hfov_deg, 3)}"')
        if sensor_vfov_deg is not None:
            attrs.append(f'vfov="{_num(sensor_vfov_deg, 3)}"')
        if sensor_range_m is not None:
            attrs.append(f'range="{_num(sensor_range_m, 1)}"')
        if sensor_elevation_deg is not None:
            attrs.append(f'elevation="{_num(sensor_elevation_deg, 2)}"')
        if sensor_roll_deg is not None:
            attrs.append(f'roll="{_num(sensor_roll_deg, 2)}"')
        d.append(f'<sensor {" ".join(attrs)} type="r-e" model="EO/IR"/>')
    if video_url:
        d.append(f"<__video url={quoteattr(video_url)}/>")
    d.append(_marking(marking))
    rem = f"altitude {alt_msl_m:.1f} m MSL" if alt_msl_m is not None else ""
    d.append(_remarks(" ".join(x for x in (marking or "", rem) if x)))
    return CotEvent(uid, UAV_TYPE, lat, lon, hae, time, stale_s, detail="".join(d), level=level)


def spi_event(
    *,
    vehicle_uid: str,
    callsign: str,
    lat: float,
    lon: float,
    hae: float | None,
    time: datetime,
    marking: str | None = None,
    level: int = 0,
    stale_s: float = 10.0,
) -> CotEvent:
    """The sensor point of interest, linked to its vehicle (relation ``p-p``, parent)."""
    return CotEvent(
        vehicle_uid + ".SPI",
        SPI_TYPE,
        lat,
        lon,
        hae,
        time,
        stale_s,
        detail=_spi_detail(vehicle_uid, callsign, marking),
        level=level,
    )


@lru_cache(maxsize=256)
def _spi_detail(vehicle_uid: str, callsign: str, marking: str | None) -> str:
    return (
        f"<contact callsign={quoteattr(callsign + '.SPI')}/>"
        f'<link uid={quoteattr(vehicle_uid)} type={quoteattr(UAV_TYPE)} relation="p-p"/>'
        + _marking(marking)
        + _remarks(marking or "")
    )


def _links(points: Iterable[tuple[float, float]]) -> str:
    return "".join(f'<link point="{_num(la)},{_num(lo)}"/>' for la, lo in points)


def _style(argb: int, fill: int | None = None) -> str:
    s = f'<strokeColor value="{argb - (1 << 32) if argb >= 1 << 31 else argb}"/>'
    s += '<strokeWeight value="3.0"/>'
    if fill is not None:
        s += f'<fillColor value="{fill - (1 << 32) if fill >= 1 << 31 else fill}"/>'
    return s + '<labels_on value="true"/>'


def footprint_event(
    *,
    vehicle_uid: str,
    callsign: str,
    corners: Sequence[tuple[float, float]],
    time: datetime,
    marking: str | None = None,
    level: int = 0,
    stale_s: float = 10.0,
) -> CotEvent:
    """The sensor footprint on the ground (four corners, closed), linked to the vehicle."""
    clat = sum(p[0] for p in corners) / len(corners)
    clon = sum(p[1] for p in corners) / len(corners)
    head, tail = _footprint_parts(vehicle_uid, callsign, marking)
    links = [f'<link point="{_num(la)},{_num(lo)}"/>' for la, lo in corners]
    d = head + "".join(links) + links[0] + tail  # closed: the first corner again
    return CotEvent(
        vehicle_uid + ".FOOTPRINT",
        SHAPE_TYPE,
        clat,
        clon,
        None,
        time,
        stale_s,
        how="h-e",
        detail=d,
        level=level,
    )


@lru_cache(maxsize=256)
def _footprint_parts(vehicle_uid: str, callsign: str, marking: str | None) -> tuple[str, str]:
    """The footprint's detail around its corner links (the same in every update)."""
    return (
        f"<contact callsign={quoteattr(callsign + '.FOOTPRINT')}/>",
        f'<link uid={quoteattr(vehicle_uid)} type="{UAV_TYPE}" relation="p-p"/>'
        + _style(0xFFFFFF00, 0x40FFFF00)
        + _marking(marking)
        + _remarks(marking or ""),
    )


def route_event(
    *,
    uid: str,
    name: str,
    waypoints: Sequence[tuple[float, float, float | None]],
    time: datetime,
    marking: str | None = None,
    level: int = 0,
    stale_s: float = 3600.0,
) -> CotEvent:
    """A planned route: its waypoints in order (``link`` children of type ``b-m-p-w``)."""
    links = "".join(
        f'<link uid={quoteattr(f"{uid}.WP{i + 1}")} type="{WAYPOINT_TYPE}" '
        f'point="{_num(la)},{_num(lo)}{"," + _num(h, 1) if h is not None else ""}" '
        f'callsign="WP{i + 1}" relation="c"/>'
        for i, (la, lo, h) in enumerate(waypoints)
    )
    d = (
        f"<contact callsign={quoteattr(name)}/>"
        + links
        + '<link_attr color="-16776961" method="Flying" direction="Infil" routetype="Primary" '
        'order="Ascending Check Points"/>'
        + _marking(marking)
        + _remarks(" ".join(x for x in (marking or "", f"plan route {name}") if x))
    )
    la, lo, h = waypoints[0]
    return CotEvent(uid, ROUTE_TYPE, la, lo, h, time, stale_s, how="h-e", detail=d, level=level)


def airspace_event(
    *,
    uid: str,
    name: str,
    outline: Sequence[tuple[float, float]] | None,
    time: datetime,
    lower: str | None = None,
    upper: str | None = None,
    acm_type: str = "",
    circle: tuple[float, float, float] | None = None,
    marking: str | None = None,
    level: int = 0,
    stale_s: float = 3600.0,
) -> CotEvent:
    """An ACO airspace as a shape: a closed outline (``u-d-f``) or a circle (``u-d-c-c``,
    ``circle`` = (lat, lon, radius m)); name and vertical limits in the remarks."""
    limits = f"{acm_type} {name}: {lower or 'SFC'} to {upper or 'UNL'}".strip()
    tail = (
        f"<contact callsign={quoteattr(name)}/>"
        + _style(0xFFFF0000, 0x30FF0000)
        + _marking(marking)
        + _remarks(" ".join(x for x in (marking or "", limits) if x))
    )
    if circle is not None:
        la, lo, r = circle
        d = f'<shape><ellipse major="{_num(r, 1)}" minor="{_num(r, 1)}" angle="0"/></shape>' + tail
        return CotEvent(
            uid, CIRCLE_TYPE, la, lo, None, time, stale_s, how="h-e", detail=d, level=level
        )
    assert outline, "an airspace needs an outline or a circle"
    pts = list(outline)
    if pts[0] != pts[-1]:
        pts.append(pts[0])
    clat = sum(p[0] for p in pts[:-1]) / (len(pts) - 1)
    clon = sum(p[1] for p in pts[:-1]) / (len(pts) - 1)
    d = _links(pts) + tail
    return CotEvent(
        uid, SHAPE_TYPE, clat, clon, None, time, stale_s, how="h-e", detail=d, level=level
    )


def course_between(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Initial great-circle bearing, degrees from north."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dl = math.radians(lon2 - lon1)
    x = math.sin(dl) * math.cos(p2)
    y = math.cos(p1) * math.sin(p2) - math.sin(p1) * math.cos(p2) * math.cos(dl)
    return math.degrees(math.atan2(x, y)) % 360.0
