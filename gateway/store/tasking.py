"""The ATO tasking tree as ORM classes, mapped onto the Core tables of
:mod:`gateway.store.tasking_tables`: tasked units, missions, aircraft, locations, targets, routes.

The tree (country / service / unit, or the newer task grouping) is :class:`TaskingUnitRow`;
each AMSNDAT opens a :class:`MissionRow` with its aircraft (MSNACFT), mission locations
(AMSNLOC), targets (GTGTLOC) and route points. Every set of the mission is also kept verbatim
in ``raw_set``. Positions are WGS-84 decimal degrees; times timezone-aware UTC.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Mapped, relationship

from .base import Base
from .messages import RawSetRow
from .tasking_tables import (
    mission_aircraft_table,
    mission_location_table,
    mission_route_point_table,
    mission_table,
    mission_target_table,
    tasking_unit_table,
)

if TYPE_CHECKING:
    from .messages import MessageRow


class TaskingUnitRow(Base):
    """A tasked unit: TSKCNTRY / SVCTASK / TASKUNIT, or TSKGRPG / TASKUNIT."""

    __table__ = tasking_unit_table

    id: Mapped[int]
    message_id: Mapped[int]
    seq: Mapped[int]
    country: Mapped[str | None]
    service: Mapped[str | None]
    unit: Mapped[str | None]
    unit_location: Mapped[str | None]
    task_grouping_category: Mapped[str | None]
    task_grouping_value: Mapped[str | None]

    message: Mapped[MessageRow] = relationship(back_populates="units")

    missions: Mapped[list[MissionRow]] = relationship(back_populates="unit_row")


class MissionRow(Base):
    """One aircraft mission (AMSNDAT) with its departure and recovery."""

    __table__ = mission_table

    id: Mapped[int]
    message_id: Mapped[int]
    unit_id: Mapped[int | None]
    seq: Mapped[int]
    mission_number: Mapped[str]
    amc_mission_number: Mapped[str | None]
    package_id: Mapped[str | None]
    mission_commander: Mapped[str | None]
    primary_mission_type: Mapped[str | None]
    secondary_mission_type: Mapped[str | None]
    alert_status: Mapped[str | None]
    residual_indicator: Mapped[str | None]
    comao_id: Mapped[str | None]
    mission_role: Mapped[str | None]
    departure_name: Mapped[str | None]
    departure_kind: Mapped[str | None]
    departure_lat: Mapped[float | None]
    departure_lon: Mapped[float | None]
    departure_time: Mapped[datetime | None]
    recovery_name: Mapped[str | None]
    recovery_kind: Mapped[str | None]
    recovery_lat: Mapped[float | None]
    recovery_lon: Mapped[float | None]
    recovery_time: Mapped[datetime | None]
    remarks: Mapped[list[str] | None]
    classification: Mapped[dict[str, Any] | None]
    points_min_lat: Mapped[float | None]
    points_max_lat: Mapped[float | None]
    points_min_lon: Mapped[float | None]
    points_max_lon: Mapped[float | None]

    message: Mapped[MessageRow] = relationship(back_populates="missions")

    unit_row: Mapped[TaskingUnitRow | None] = relationship(back_populates="missions")

    aircraft: Mapped[list[AircraftRow]] = relationship(
        cascade="all, delete-orphan", order_by="AircraftRow.seq"
    )

    locations: Mapped[list[MissionLocationRow]] = relationship(
        cascade="all, delete-orphan", order_by="MissionLocationRow.seq"
    )

    targets: Mapped[list[TargetRow]] = relationship(
        cascade="all, delete-orphan", order_by="TargetRow.seq"
    )

    route: Mapped[list[RoutePointRow]] = relationship(
        cascade="all, delete-orphan", order_by="RoutePointRow.seq"
    )

    raw_sets: Mapped[list[RawSetRow]] = relationship(
        primaryjoin="RawSetRow.mission_id == MissionRow.id",
        order_by="RawSetRow.seq",
        viewonly=True,
    )


class AircraftRow(Base):
    """MSNACFT: a group of aircraft of one type under one call sign, with IFF/SIF codes."""

    __table__ = mission_aircraft_table

    id: Mapped[int]
    mission_id: Mapped[int]
    seq: Mapped[int]
    count: Mapped[int]
    type: Mapped[str]
    type_descriptor: Mapped[str]
    callsign: Mapped[str | None]
    primary_config: Mapped[str | None]
    secondary_config: Mapped[str | None]
    iff_mode1: Mapped[str | None]
    iff_mode2: Mapped[str | None]
    iff_mode3: Mapped[str | None]
    iff_mode4: Mapped[str | None]
    iff_mode5: Mapped[str | None]
    datalink: Mapped[list[str] | None]


class MissionLocationRow(Base):
    """AMSNLOC: where and when a mission operates, with its points and altitude."""

    __table__ = mission_location_table

    id: Mapped[int]
    mission_id: Mapped[int]
    seq: Mapped[int]
    kind: Mapped[str | None]
    name: Mapped[str | None]
    start: Mapped[datetime | None]
    stop: Mapped[datetime | None]
    altitude_ft: Mapped[float | None]
    upper_altitude_ft: Mapped[float | None]
    priority: Mapped[int | None]
    radius_m: Mapped[float | None]
    points: Mapped[str | None]


class TargetRow(Base):
    """GTGTLOC: a ground target with TOT / NET / NLT and its DMPI."""

    __table__ = mission_target_table

    id: Mapped[int]
    mission_id: Mapped[int]
    seq: Mapped[int]
    designator: Mapped[str | None]
    name: Mapped[str | None]
    target_id: Mapped[str | None]
    category: Mapped[str | None]
    tot: Mapped[datetime | None]
    net: Mapped[datetime | None]
    nlt: Mapped[datetime | None]
    dmpi_id: Mapped[str | None]
    dmpi_description: Mapped[str | None]
    dmpi_lat: Mapped[float | None]
    dmpi_lon: Mapped[float | None]
    datum: Mapped[str | None]
    elevation_ft: Mapped[float | None]
    priority: Mapped[int | None]
    objective: Mapped[str | None]


class RoutePointRow(Base):
    """One point of a mission's route (ROUTE / 6ROUTE)."""

    __table__ = mission_route_point_table

    id: Mapped[int]
    mission_id: Mapped[int]
    seq: Mapped[int]
    name: Mapped[str | None]
    kind: Mapped[str | None]
    lat: Mapped[float | None]
    lon: Mapped[float | None]
    time: Mapped[datetime | None]
    altitude_ft: Mapped[float | None]
