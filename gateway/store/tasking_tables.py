"""The tables of the ATO tasking tree in SQLAlchemy Core: tasked units, missions, aircraft,
locations, targets, routes.

The tree (country / service / unit, or the newer task grouping) is ``tasking_unit``; each
AMSNDAT opens a ``mission`` row with its aircraft (MSNACFT), mission locations (AMSNLOC),
targets (GTGTLOC) and route points. Every set of the mission is also kept verbatim in
``raw_set``. Positions are WGS-84 decimal degrees; times timezone-aware UTC.

The ORM classes of :mod:`gateway.store.tasking` are mapped onto these tables; this module
imports no ``sqlalchemy.orm`` (start-up time of the read-only commands, issue 12 §6).
"""

from __future__ import annotations

from sqlalchemy import JSON, Column, Float, ForeignKey, Index, Integer, String, Table, Text

from .schema import METADATA, UtcDateTime

#: A tasked unit: TSKCNTRY / SVCTASK / TASKUNIT, or TSKGRPG / TASKUNIT.
tasking_unit_table = Table(
    "tasking_unit",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "message_id",
        Integer,
        ForeignKey("message.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning ATO",
    ),
    Column("seq", Integer, nullable=False, comment="order of first appearance in the ATO"),
    Column("country", String, comment="TSKCNTRY f1 country code"),
    Column("service", String, comment="SVCTASK armed service code"),
    Column("unit", String, comment="TASKUNIT unit designator"),
    Column("unit_location", String, comment="TASKUNIT location"),
    Column(
        "task_grouping_category",
        String,
        comment="TSKGRPG f1 task grouping category (UNIT, PACKAGE ...)",
    ),
    Column("task_grouping_value", String, comment="TSKGRPG f2 task grouping value"),
    comment="Tasking tree nodes of an ATO (country, service, unit).",
)


#: One aircraft mission (AMSNDAT) with its departure and recovery.
mission_table = Table(
    "mission",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "message_id",
        Integer,
        ForeignKey("message.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning message",
    ),
    Column(
        "unit_id",
        Integer,
        ForeignKey("tasking_unit.id", ondelete="CASCADE"),
        index=True,
        comment="tasked unit",
    ),
    Column("seq", Integer, nullable=False, comment="order of the mission in its message"),
    Column("mission_number", String, nullable=False, comment="AMSNDAT mission number"),
    Column("amc_mission_number", String, comment="AMSNDAT AMC mission / event number"),
    Column("package_id", String, comment="AMSNDAT package id"),
    Column("mission_commander", String, comment="AMSNDAT mission commander"),
    Column("primary_mission_type", String, comment="AMSNDAT primary mission type (CAS, RECCE ...)"),
    Column("secondary_mission_type", String, comment="AMSNDAT secondary mission type"),
    Column("alert_status", String, comment="AMSNDAT alert status"),
    Column("residual_indicator", String, comment="AMSNDAT residual mission indicator (F, N, R)"),
    Column("comao_id", String, comment="AMSNDAT COMAO identifier"),
    Column("mission_role", String, comment="AMSNDAT mission role"),
    Column("departure_name", String, comment="DEPLOC value"),
    Column("departure_kind", String, comment="DEPLOC kind (ICAO, NAME, POSITION)"),
    Column("departure_lat", Float, comment="DEPLOC latitude, deg"),
    Column("departure_lon", Float, comment="DEPLOC longitude, deg"),
    Column("departure_time", UtcDateTime, comment="departure time (UTC)"),
    Column("recovery_name", String, comment="ARRLOC value"),
    Column("recovery_kind", String, comment="ARRLOC kind (ICAO, NAME, POSITION)"),
    Column("recovery_lat", Float, comment="ARRLOC latitude, deg"),
    Column("recovery_lon", Float, comment="ARRLOC longitude, deg"),
    Column("recovery_time", UtcDateTime, comment="recovery time (UTC)"),
    Column("remarks", JSON, comment="AMPN / NARR text of the mission"),
    Column(
        "classification",
        JSON,
        comment="classification of the mission when it differs from the message's",
    ),
    Column("points_min_lat", Float, comment="least latitude of the mission's points, deg"),
    Column("points_max_lat", Float, comment="greatest latitude of the mission's points, deg"),
    Column("points_min_lon", Float, comment="least longitude of the mission's points, deg"),
    Column("points_max_lon", Float, comment="greatest longitude of the mission's points, deg"),
    Index("ix_mission_mission_number", "mission_number"),
    Index(
        "ix_mission_points_extent",
        "points_min_lon",
        "points_max_lon",
        "points_min_lat",
        "points_max_lat",
    ),
    comment="Aircraft missions of an ATO / AIRTASK (AMSNDAT and what follows it).",
)


# The bounding-box prefilter of GET /missions?bbox= (gateway/store/queries.py): a range on the
# least longitude, bounded below by the widest longitude extent, which this expression index
# gives without a scan (max() of an indexed expression).
Index(
    "ix_mission_points_lon_span",
    mission_table.c.points_max_lon - mission_table.c.points_min_lon,
)


#: MSNACFT: a group of aircraft of one type under one call sign, with IFF/SIF codes.
mission_aircraft_table = Table(
    "mission_aircraft",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "mission_id",
        Integer,
        ForeignKey("mission.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning mission",
    ),
    Column("seq", Integer, nullable=False, comment="order within the mission"),
    Column("count", Integer, nullable=False, comment="MSNACFT f1 number of aircraft"),
    Column("type", String, nullable=False, comment="ACTYP: code or OTHAC: text"),
    Column("type_descriptor", String, nullable=False, comment="ACTYP or OTHAC"),
    Column("callsign", String, comment="MSNACFT call sign"),
    Column("primary_config", String, comment="primary configuration code"),
    Column("secondary_config", String, comment="secondary configuration code"),
    Column("iff_mode1", String, comment="IFF/SIF mode 1 code"),
    Column("iff_mode2", String, comment="IFF/SIF mode 2 code"),
    Column("iff_mode3", String, comment="IFF/SIF mode 3/A code"),
    Column("iff_mode4", String, comment="IFF mode 4 as given"),
    Column("iff_mode5", String, comment="IFF mode 5 as given"),
    Column("datalink", JSON, comment="Link 16 call sign, TACAN channel, JU address ... as given"),
    comment="MSNACFT sets of a mission.",
)


#: AMSNLOC: where and when a mission operates, with its points and altitude.
mission_location_table = Table(
    "mission_location",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "mission_id",
        Integer,
        ForeignKey("mission.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning mission",
    ),
    Column("seq", Integer, nullable=False, comment="order within the mission"),
    Column("kind", String, comment="location type (ORBIT ...)"),
    Column("name", String, comment="mission location name"),
    Column("start", UtcDateTime, comment="start time (UTC)"),
    Column("stop", UtcDateTime, comment="stop time (UTC)"),
    Column("altitude_ft", Float, comment="altitude, feet MSL"),
    Column("upper_altitude_ft", Float, comment="upper altitude of a block, feet MSL"),
    Column("priority", Integer, comment="mission priority"),
    Column("radius_m", Float, comment="area radius, metres"),
    Column(
        "points", Text, comment="the points as a GeoJSON MultiPoint (lon, lat degrees, in order)"
    ),
    comment="AMSNLOC sets of a mission.",
)


#: GTGTLOC: a ground target with TOT / NET / NLT and its DMPI.
mission_target_table = Table(
    "mission_target",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "mission_id",
        Integer,
        ForeignKey("mission.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning mission",
    ),
    Column("seq", Integer, nullable=False, comment="order within the mission"),
    Column("designator", String, comment="P primary / A alternate"),
    Column("name", String, comment="target name"),
    Column("target_id", String, comment="ID: target identifier"),
    Column("category", String, comment="NONSHIP: category etc."),
    Column("tot", UtcDateTime, comment="time on target (UTC)"),
    Column("net", UtcDateTime, comment="not earlier than (UTC)"),
    Column("nlt", UtcDateTime, comment="not later than (UTC)"),
    Column("dmpi_id", String, comment="DMPI identifier"),
    Column("dmpi_description", String, comment="DMPI text"),
    Column("dmpi_lat", Float, comment="DMPI latitude, degrees"),
    Column("dmpi_lon", Float, comment="DMPI longitude, degrees"),
    Column("datum", String, comment="geodetic datum as given"),
    Column("elevation_ft", Float, comment="target elevation, feet"),
    Column("priority", Integer, comment="target priority"),
    Column("objective", String, comment="objective (DESTROY ...)"),
    comment="GTGTLOC sets of a mission.",
)


#: One point of a mission's route (ROUTE / 6ROUTE).
mission_route_point_table = Table(
    "mission_route_point",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "mission_id",
        Integer,
        ForeignKey("mission.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning mission",
    ),
    Column("seq", Integer, nullable=False, comment="order along the route"),
    Column("name", String, comment="point name or ICAO code"),
    Column("kind", String, comment="ICAO, NAME or POSITION"),
    Column("lat", Float, comment="latitude, degrees"),
    Column("lon", Float, comment="longitude, degrees"),
    Column("time", UtcDateTime, comment="time there (UTC)"),
    Column("altitude_ft", Float, comment="altitude, feet"),
    comment="Route points of a mission.",
)
