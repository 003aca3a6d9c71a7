"""Tables of the ATO tasking tree: tasked units, missions, aircraft, locations, targets, routes.

The tree (country / service / unit, or the newer task grouping) is :class:`TaskingUnitRow`;
each AMSNDAT opens a :class:`MissionRow` with its aircraft (MSNACFT), mission locations
(AMSNLOC), targets (GTGTLOC) and route points. Every set of the mission is also kept verbatim
in ``raw_set``. Positions are WGS-84 decimal degrees; times timezone-aware UTC.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy import JSON, Float, ForeignKey, Index, Integer, String, Text
from sqlalchemy.orm import Mapped, mapped_column, relationship

from .base import Base, UtcDateTime
from .messages import RawSetRow

if TYPE_CHECKING:
    from .messages import MessageRow


class TaskingUnitRow(Base):
    """A tasked unit: TSKCNTRY / SVCTASK / TASKUNIT, or TSKGRPG / TASKUNIT."""

    __tablename__ = "tasking_unit"
    __table_args__ = ({"comment": "Tasking tree nodes of an ATO (country, service, unit)."},)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    message_id: Mapped[int] = mapped_column(
        ForeignKey("message.id", ondelete="CASCADE"), index=True, comment="owning ATO"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order of first appearance in the ATO")
    country: Mapped[str | None] = mapped_column(String, comment="TSKCNTRY f1 country code")
    service: Mapped[str | None] = mapped_column(String, comment="SVCTASK armed service code")
    unit: Mapped[str | None] = mapped_column(String, comment="TASKUNIT unit designator")
    unit_location: Mapped[str | None] = mapped_column(String, comment="TASKUNIT location")
    task_grouping_category: Mapped[str | None] = mapped_column(
        String, comment="TSKGRPG f1 task grouping category (UNIT, PACKAGE ...)"
    )
    task_grouping_value: Mapped[str | None] = mapped_column(
        String, comment="TSKGRPG f2 task grouping value"
    )

    message: Mapped[MessageRow] = relationship(back_populates="units")
    missions: Mapped[list[MissionRow]] = relationship(back_populates="unit_row")


class MissionRow(Base):
    """One aircraft mission (AMSNDAT) with its departure and recovery."""

    __tablename__ = "mission"
    __table_args__ = (
        Index("ix_mission_mission_number", "mission_number"),
        # the bbox prefilter: a range on the least longitude, the rest tested in the index
        Index(
            "ix_mission_points_extent",
            "points_min_lon",
            "points_max_lon",
            "points_min_lat",
            "points_max_lat",
        ),
        {"comment": "Aircraft missions of an ATO / AIRTASK (AMSNDAT and what follows it)."},
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    message_id: Mapped[int] = mapped_column(
        ForeignKey("message.id", ondelete="CASCADE"), index=True, comment="owning message"
    )
    unit_id: Mapped[int | None] = mapped_column(
        ForeignKey("tasking_unit.id", ondelete="CASCADE"), index=True, comment="tasked unit"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order of the mission in its message")
    mission_number: Mapped[str] = mapped_column(String, comment="AMSNDAT mission number")
    amc_mission_number: Mapped[str | None] = mapped_column(
        String, comment="AMSNDAT AMC mission / event number"
    )
    package_id: Mapped[str | None] = mapped_column(String, comment="AMSNDAT package id")
    mission_commander: Mapped[str | None] = mapped_column(
        String, comment="AMSNDAT mission commander"
    )
    primary_mission_type: Mapped[str | None] = mapped_column(
        String, comment="AMSNDAT primary mission type (CAS, RECCE ...)"
    )
    secondary_mission_type: Mapped[str | None] = mapped_column(
        String, comment="AMSNDAT secondary mission type"
    )
    alert_status: Mapped[str | None] = mapped_column(String, comment="AMSNDAT alert status")
    residual_indicator: Mapped[str | None] = mapped_column(
        String, comment="AMSNDAT residual mission indicator (F, N, R)"
    )
    comao_id: Mapped[str | None] = mapped_column(String, comment="AMSNDAT COMAO identifier")
    mission_role: Mapped[str | None] = mapped_column(String, comment="AMSNDAT mission role")
    departure_name: Mapped[str | None] = mapped_column(String, comment="DEPLOC value")
    departure_kind: Mapped[str | None] = mapped_column(
        String, comment="DEPLOC kind (ICAO, NAME, POSITION)"
    )
    departure_lat: Mapped[float | None] = mapped_column(Float, comment="DEPLOC latitude, deg")
    departure_lon: Mapped[float | None] = mapped_column(Float, comment="DEPLOC longitude, deg")
    departure_time: Mapped[datetime | None] = mapped_column(
        UtcDateTime, comment="departure time (UTC)"
    )
    recovery_name: Mapped[str | None] = mapped_column(String, comment="ARRLOC value")
    recovery_kind: Mapped[str | None] = mapped_column(
        String, comment="ARRLOC kind (ICAO, NAME, POSITION)"
    )
    recovery_lat: Mapped[float | None] = mapped_column(Float, comment="ARRLOC latitude, deg")
    recovery_lon: Mapped[float | None] = mapped_column(Float, comment="ARRLOC longitude, deg")
    recovery_time: Mapped[datetime | None] = mapped_column(
        UtcDateTime, comment="recovery time (UTC)"
    )
    remarks: Mapped[list[str] | None] = mapped_column(
        JSON, comment="AMPN / NARR text of the mission"
    )
    classification: Mapped[dict[str, Any] | None] = mapped_column(
        JSON, comment="classification of the mission when it differs from the message's"
    )
    # The extent of every point of the mission (DEPLOC / ARRLOC positions, AMSNLOC points,
    # target DMPIs, route points), NULL when it has none: set at insert (convert.mission_row),
    # never updated (mission rows are not), only a prefilter for the exact point test.
    points_min_lat: Mapped[float | None] = mapped_column(
        Float, comment="least latitude of the mission's points, deg"
    )
    points_max_lat: Mapped[float | None] = mapped_column(
        Float, comment="greatest latitude of the mission's points, deg"
    )
    points_min_lon: Mapped[float | None] = mapped_column(
        Float, comment="least longitude of the mission's points, deg"
    )
    points_max_lon: Mapped[float | None] = mapped_column(
        Float, comment="greatest longitude of the mission's points, deg"
    )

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


# The bounding-box prefilter of GET /missions?bbox= (gateway/store/queries.py): a range on the
# least longitude, bounded below by the widest longitude extent, which this expression index
# gives without a scan (max() of an indexed expression).
Index("ix_mission_points_lon_span", MissionRow.points_max_lon - MissionRow.points_min_lon)


class AircraftRow(Base):
    """MSNACFT: a group of aircraft of one type under one call sign, with IFF/SIF codes."""

    __tablename__ = "mission_aircraft"
    __table_args__ = ({"comment": "MSNACFT sets of a mission."},)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    mission_id: Mapped[int] = mapped_column(
        ForeignKey("mission.id", ondelete="CASCADE"), index=True, comment="owning mission"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order within the mission")
    count: Mapped[int] = mapped_column(Integer, comment="MSNACFT f1 number of aircraft")
    type: Mapped[str] = mapped_column(String, comment="ACTYP: code or OTHAC: text")
    type_descriptor: Mapped[str] = mapped_column(String, comment="ACTYP or OTHAC")
    callsign: Mapped[str | None] = mapped_column(String, comment="MSNACFT call sign")
    primary_config: Mapped[str | None] = mapped_column(String, comment="primary configuration code")
    secondary_config: Mapped[str | None] = mapped_column(
        String, comment="secondary configuration code"
    )
    iff_mode1: Mapped[str | None] = mapped_column(String, comment="IFF/SIF mode 1 code")
    iff_mode2: Mapped[str | None] = mapped_column(String, comment="IFF/SIF mode 2 code")
    iff_mode3: Mapped[str | None] = mapped_column(String, comment="IFF/SIF mode 3/A code")
    iff_mode4: Mapped[str | None] = mapped_column(String, comment="IFF mode 4 as given")
    iff_mode5: Mapped[str | None] = mapped_column(String, comment="IFF mode 5 as given")
    datalink: Mapped[list[str] | None] = mapped_column(
        JSON, comment="Link 16 call sign, TACAN channel, JU address ... as given"
    )


class MissionLocationRow(Base):
    """AMSNLOC: where and when a mission operates, with its points and altitude."""

    __tablename__ = "mission_location"
    __table_args__ = ({"comment": "AMSNLOC sets of a mission."},)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    mission_id: Mapped[int] = mapped_column(
        ForeignKey("mission.id", ondelete="CASCADE"), index=True, comment="owning mission"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order within the mission")
    kind: Mapped[str | None] = mapped_column(String, comment="location type (ORBIT ...)")
    name: Mapped[str | None] = mapped_column(String, comment="mission location name")
    start: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="start time (UTC)")
    stop: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="stop time (UTC)")
    altitude_ft: Mapped[float | None] = mapped_column(Float, comment="altitude, feet MSL")
    upper_altitude_ft: Mapped[float | None] = mapped_column(
        Float, comment="upper altitude of a block, feet MSL"
    )
    priority: Mapped[int | None] = mapped_column(Integer, comment="mission priority")
    radius_m: Mapped[float | None] = mapped_column(Float, comment="area radius, metres")
    points: Mapped[str | None] = mapped_column(
        Text, comment="the points as a GeoJSON MultiPoint (lon, lat degrees, in order)"
    )


class TargetRow(Base):
    """GTGTLOC: a ground target with TOT / NET / NLT and its DMPI."""

    __tablename__ = "mission_target"
    __table_args__ = ({"comment": "GTGTLOC sets of a mission."},)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    mission_id: Mapped[int] = mapped_column(
        ForeignKey("mission.id", ondelete="CASCADE"), index=True, comment="owning mission"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order within the mission")
    designator: Mapped[str | None] = mapped_column(String, comment="P primary / A alternate")
    name: Mapped[str | None] = mapped_column(String, comment="target name")
    target_id: Mapped[str | None] = mapped_column(String, comment="ID: target identifier")
    category: Mapped[str | None] = mapped_column(String, comment="NONSHIP: category etc.")
    tot: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="time on target (UTC)")
    net: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="not earlier than (UTC)")
    nlt: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="not later than (UTC)")
    dmpi_id: Mapped[str | None] = mapped_column(String, comment="DMPI identifier")
    dmpi_description: Mapped[str | None] = mapped_column(String, comment="DMPI text")
    dmpi_lat: Mapped[float | None] = mapped_column(Float, comment="DMPI latitude, degrees")
    dmpi_lon: Mapped[float | None] = mapped_column(Float, comment="DMPI longitude, degrees")
    datum: Mapped[str | None] = mapped_column(String, comment="geodetic datum as given")
    elevation_ft: Mapped[float | None] = mapped_column(Float, comment="target elevation, feet")
    priority: Mapped[int | None] = mapped_column(Integer, comment="target priority")
    objective: Mapped[str | None] = mapped_column(String, comment="objective (DESTROY ...)")


class RoutePointRow(Base):
    """One point of a mission's route (ROUTE / 6ROUTE)."""

    __tablename__ = "mission_route_point"
    __table_args__ = ({"comment": "Route points of a mission."},)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    mission_id: Mapped[int] = mapped_column(
        ForeignKey("mission.id", ondelete="CASCADE"), index=True, comment="owning mission"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order along the route")
    name: Mapped[str | None] = mapped_column(String, comment="point name or ICAO code")
    kind: Mapped[str | None] = mapped_column(String, comment="ICAO, NAME or POSITION")
    lat: Mapped[float | None] = mapped_column(Float, comment="latitude, degrees")
    lon: Mapped[float | None] = mapped_column(Float, comment="longitude, degrees")
    time: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="time there (UTC)")
    altitude_ft: Mapped[float | None] = mapped_column(Float, comment="altitude, feet")
