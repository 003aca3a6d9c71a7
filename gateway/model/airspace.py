"""Airspace control means (ACMs) of an ACO, with their geometry, vertical limits and periods."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from .geo import GeoPoint, VerticalLimit
from .message import MessageHeader
from .tasking import RawSet
from .time import TimeWindow


class Shape(enum.StrEnum):
    """ACM shapes (ACMID f3 words; the geometry set is named in parentheses)."""

    POLYGON = "POLYGON"
    CIRCLE = "CIRCLE"
    CORRIDOR = "CORRIDOR"
    LINE = "LINE"  # GEOLINE
    POINT = "POINT"  # APOINT
    ORBIT = "ORBIT"  # AORBIT
    RADARC = "RADARC"
    POLYARC = "POLYARC"
    TRACK = "TRACK"
    GRID = "GRID"
    UNKNOWN = "UNKNOWN"


@dataclass(slots=True, kw_only=True)
class Polygon:
    points: list[GeoPoint]


@dataclass(slots=True, kw_only=True)
class Circle:
    centre: GeoPoint
    radius_m: float


@dataclass(slots=True, kw_only=True)
class Corridor:
    """A corridor: a centreline and its total width (half on each side)."""

    points: list[GeoPoint]
    width_m: float


@dataclass(slots=True, kw_only=True)
class Line:
    points: list[GeoPoint]
    width_m: float | None = None


@dataclass(slots=True, kw_only=True)
class Point:
    point: GeoPoint


@dataclass(slots=True, kw_only=True)
class Orbit:
    """AORBIT: two points, a width, and the alignment C (centred), L (left) or R (right)."""

    start: GeoPoint
    end: GeoPoint
    width_m: float
    alignment: str = "C"


@dataclass(slots=True, kw_only=True)
class RadArc:
    """RADARC: the area between two radii and two true bearings about an origin."""

    origin: GeoPoint
    start_bearing_deg: float
    end_bearing_deg: float
    inner_radius_m: float
    outer_radius_m: float


@dataclass(slots=True, kw_only=True)
class PolyArc:
    """POLYARC: an arc of a circle about an origin closed by polygon points."""

    origin: GeoPoint
    start_bearing_deg: float
    end_bearing_deg: float
    radius_m: float
    points: list[GeoPoint] = field(default_factory=list)


Geometry = Polygon | Circle | Corridor | Line | Point | Orbit | RadArc | PolyArc


@dataclass(slots=True, kw_only=True)
class ControlPoint:
    """CNTRLPT: a named point of an ACM (IP, CP, EP, WP ...)."""

    type: str
    name: str
    position: GeoPoint | None = None
    altitude: str | None = None


@dataclass(slots=True, kw_only=True)
class Airspace:
    """One ACM: identification, shape and geometry, vertical band, activation periods."""

    name: str
    acm_type: str  # ACM: ROZ, CORRTE, ROA, MRR, HIDACZ ...
    identifier_kind: str = "NAME"  # NAME or DESIG
    usages: list[str] = field(default_factory=list)  # USE: values
    shape: Shape = Shape.UNKNOWN
    geometry: Geometry | None = None
    lower: VerticalLimit | None = None
    upper: VerticalLimit | None = None
    efflevel: str | None = None  # the EFFLEVEL field as given
    periods: list[TimeWindow] = field(default_factory=list)
    control_points: list[ControlPoint] = field(default_factory=list)
    remarks: list[str] = field(default_factory=list)
    status: str | None = None  # ACMSTAT/CMSTAT: ADD, CHANGE, DELETE
    datum: str | None = None
    raw_sets: list[RawSet] = field(default_factory=list)

    def admits(self, usage: str) -> bool:
        """True when the airspace lists ``usage`` (for example ``UAV``) among its USE: values."""
        return usage.upper() in (u.upper() for u in self.usages)


@dataclass(slots=True, kw_only=True)
class AirspaceControlOrder:
    """An ACO: header, ACOID, period and airspaces."""

    header: MessageHeader
    area: str | None = None  # ACOID f1 name of area of validity
    aco_serial: str | None = None  # ACOID f2
    datum: str | None = None  # GEODATUM
    airspaces: list[Airspace] = field(default_factory=list)
    general_text: list[tuple[str, str]] = field(default_factory=list)
    raw_sets: list[RawSet] = field(default_factory=list)
