"""Air tasking: the ATO's country / service / unit / mission tree, flattened onto missions.

Each :class:`Mission` carries the tasking path it sits in (country, service, unit), its AMSNDAT
fields, the aircraft (MSNACFT), mission locations (AMSNLOC), targets (GTGTLOC) and route; every
other set of the mission is kept as :class:`RawSet` so nothing received is lost.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

from .classification import Classification
from .geo import GeoPoint
from .message import MessageHeader


@dataclass(slots=True, kw_only=True)
class RawSet:
    """A set kept verbatim: its identifier, its fields as text, and where it came from."""

    set_id: str
    fields: list[str] = field(default_factory=list)
    text: str = ""
    line: int | None = None


@dataclass(slots=True, kw_only=True)
class Place:
    """A named place (ICAO code, name or position) and the time there."""

    name: str | None = None  # DEPLOC:/ARRLOC: value as given (ICAO code or name)
    kind: str | None = None  # ICAO, NAME, POSITION...
    position: GeoPoint | None = None
    time: datetime | None = None


@dataclass(slots=True, kw_only=True)
class IffCodes:
    """IFF/SIF modes as given (octal code strings)."""

    mode1: str | None = None
    mode2: str | None = None
    mode3: str | None = None
    mode4: str | None = None
    mode5: str | None = None


@dataclass(slots=True, kw_only=True)
class Aircraft:
    """One MSNACFT set: a group of aircraft of one type under one call sign."""

    count: int
    type: str  # ACTYP: code or OTHAC: text
    type_descriptor: str = "ACTYP"  # ACTYP or OTHAC
    callsign: str | None = None
    primary_config: str | None = None
    secondary_config: str | None = None
    iff: IffCodes = field(default_factory=IffCodes)
    datalink: list[str] = field(default_factory=list)  # Link 16 call sign, TACAN, JU... as given


@dataclass(slots=True, kw_only=True)
class MissionLocation:
    """AMSNLOC: where and when a mission operates (orbit, area, point...)."""

    kind: str | None = None  # ORBIT, CAPPT, TGTAR ... when given
    name: str | None = None
    start: datetime | None = None
    stop: datetime | None = None
    altitude_ft: float | None = None  # AMSNLOC altitude (the set gives hundreds of feet MSL)
    upper_altitude_ft: float | None = None
    priority: int | None = None
    points: list[GeoPoint] = field(default_factory=list)
    radius_m: float | None = None


@dataclass(slots=True, kw_only=True)
class Target:
    """GTGTLOC: a ground target with its time on target and desired point of impact."""

    designator: str | None = None  # P primary / A alternate
    name: str | None = None
    id: str | None = None  # ID: target identifier
    category: str | None = None  # NONSHIP: category etc.
    tot: datetime | None = None
    net: datetime | None = None
    nlt: datetime | None = None
    dmpi_id: str | None = None
    dmpi_description: str | None = None
    dmpi: GeoPoint | None = None
    datum: str | None = None
    elevation_ft: float | None = None
    priority: int | None = None
    objective: str | None = None


@dataclass(slots=True, kw_only=True)
class RoutePointRef:
    """One point of an ATO route set (ROUTE / 6ROUTE)."""

    name: str | None = None
    kind: str | None = None  # ICAO, NAME, POSITION
    position: GeoPoint | None = None
    time: datetime | None = None
    altitude_ft: float | None = None


@dataclass(slots=True, kw_only=True)
class Mission:
    """One aircraft mission of an ATO (AMSNDAT and the sets that follow it)."""

    mission_number: str
    amc_mission_number: str | None = None
    package_id: str | None = None
    mission_commander: str | None = None
    primary_mission_type: str | None = None
    secondary_mission_type: str | None = None
    alert_status: str | None = None
    residual_indicator: str | None = None
    comao_id: str | None = None
    mission_role: str | None = None
    country: str | None = None
    service: str | None = None
    unit: str | None = None
    unit_location: str | None = None
    task_grouping: tuple[str, str] | None = None  # TSKGRPG category, value
    departure: Place = field(default_factory=Place)
    recovery: Place = field(default_factory=Place)
    aircraft: list[Aircraft] = field(default_factory=list)
    locations: list[MissionLocation] = field(default_factory=list)
    targets: list[Target] = field(default_factory=list)
    route: list[RoutePointRef] = field(default_factory=list)
    remarks: list[str] = field(default_factory=list)  # AMPN / NARR text of the mission
    raw_sets: list[RawSet] = field(default_factory=list)  # every set of the mission, verbatim
    classification: Classification | None = None


@dataclass(slots=True, kw_only=True)
class AirTaskingOrder:
    """An ATO: header, period and missions (with their tasking path)."""

    header: MessageHeader
    missions: list[Mission] = field(default_factory=list)
    general_text: list[tuple[str, str]] = field(default_factory=list)  # (GENTEXT heading, text)
    raw_sets: list[RawSet] = field(default_factory=list)  # sets outside any mission


@dataclass(slots=True, kw_only=True)
class AirTask:
    """An AIRTASK or FRAGO kept structured as far as its sets allow."""

    header: MessageHeader
    missions: list[Mission] = field(default_factory=list)
    raw_sets: list[RawSet] = field(default_factory=list)


@dataclass(slots=True, kw_only=True)
class GenericMessage:
    """Any other ADatP-3 message (MSGCORRCANX, SYS.RRM, RESPONSE, MISREP...): its header and
    every set after the header, verbatim."""

    header: MessageHeader
    raw_sets: list[RawSet] = field(default_factory=list)
