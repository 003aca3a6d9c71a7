"""Airspace conflicts found by the 4-D deconfliction of a mission plan (gateway.planning).

A :class:`Conflict` says that one leg of a route (or the loiter pattern flown at a waypoint)
shares horizontal extent, altitude and time with one airspace control means of the ACO. STANAG
4586 leaves deconfliction to the tasking authority and the mission planner (seed L16712-L16717,
L16764-L16765, L16944-L16946); the gateway reports what it finds and classifies it:

* ``blocking``  -- the airspace does not admit the vehicle: the plan must change or be cleared;
* ``admitted``  -- the airspace lists the vehicle's usage (for example a ROZ with ``USE:UAV``):
  a permitted intersection, reported so a planner sees it;
* ``advisory``  -- a crossing of a line ACM without area (no volume to infringe).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from datetime import datetime

from .geo import GeoPoint


class ConflictSeverity(enum.StrEnum):
    BLOCKING = "blocking"
    ADMITTED = "admitted"
    ADVISORY = "advisory"


@dataclass(slots=True, kw_only=True, frozen=True)
class LegRef:
    """One leg of a plan: a route and its from/to waypoint numbers.

    ``kind`` is ``"leg"`` for the flight between two waypoints and ``"loiter"`` for the pattern
    flown at a waypoint (then ``from_waypoint == to_waypoint``).
    """

    route_id: str
    from_waypoint: int
    to_waypoint: int
    kind: str = "leg"

    def __str__(self) -> str:
        if self.kind == "loiter":
            return f"{self.route_id}:loiter@{self.from_waypoint}"
        return f"{self.route_id}:{self.from_waypoint}->{self.to_waypoint}"


@dataclass(slots=True, kw_only=True)
class Conflict:
    """A leg that meets an airspace in horizontal extent, altitude and time.

    ``time_start``/``time_end`` bound the time the vehicle is inside the airspace's horizontal
    extent and vertical band while it is active (``None`` when the plan carries no times, or
    for an airspace active until further notice). ``lower_m``/``upper_m`` bound the altitudes
    (metres, approximately MSL: see docs/planning.md) the vehicle flies inside the airspace.
    ``entry``/``exit`` are the first and last positions of the leg inside the airspace.
    """

    leg: LegRef
    airspace_name: str
    airspace_type: str
    airspace_shape: str | None = None
    usages: list[str] = field(default_factory=list)
    time_start: datetime | None = None
    time_end: datetime | None = None
    lower_m: float = 0.0
    upper_m: float = 0.0
    usage_admits_uav: bool = False
    severity: ConflictSeverity = ConflictSeverity.BLOCKING
    entry: GeoPoint | None = None
    exit: GeoPoint | None = None
    notes: list[str] = field(default_factory=list)  # assumptions the comparison relied on

    @property
    def blocking(self) -> bool:
        return self.severity is ConflictSeverity.BLOCKING

    @property
    def time_overlap(self) -> tuple[datetime | None, datetime | None]:
        return (self.time_start, self.time_end)

    @property
    def altitude_overlap(self) -> tuple[float, float]:
        return (self.lower_m, self.upper_m)
