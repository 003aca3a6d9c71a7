"""The tables of ACO airspaces in SQLAlchemy Core: the ACMs, their activation periods and
control points.

Geometry is kept twice: ``geometry`` is GeoJSON (lon/lat degrees; a circle, arc or corridor is
approximated by its outline so any GeoJSON consumer sees the area), and ``geometry_params``
holds the exact parameters of the model's geometry (centre and radius, bearings, widths) so the
model comes back unchanged. A circle's centre and radius are also plain columns, and the
bounding box is stored for coarse spatial filters.

The ORM classes of :mod:`gateway.store.airspaces` are mapped onto these tables; this module
imports no ``sqlalchemy.orm`` (start-up time of the read-only commands, issue 12 §6).
"""

from __future__ import annotations

from sqlalchemy import JSON, Column, Float, ForeignKey, Index, Integer, String, Table, Text

from .schema import METADATA, UtcDateTime

#: One airspace control means (ACMID and the sets that follow it).
airspace_table = Table(
    "airspace",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "message_id",
        Integer,
        ForeignKey("message.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning ACO",
    ),
    Column("seq", Integer, nullable=False, comment="order of the ACM in its message"),
    Column("name", String, nullable=False, comment="ACMID NAME: or DESIG: value"),
    Column("identifier_kind", String, nullable=False, comment="NAME or DESIG"),
    Column("acm_type", String, nullable=False, comment="ACMID ACM: type (ROZ, ROA ...)"),
    Column("usages", JSON, nullable=False, comment="ACMID USE: values"),
    Column("shape", String, nullable=False, comment="shape word (POLYGON, CIRCLE ...)"),
    Column(
        "geometry", Text, comment="GeoJSON geometry, lon/lat degrees (circles and arcs as outlines)"
    ),
    Column(
        "geometry_params",
        JSON,
        comment="exact parameters of the geometry (centre, radius_m, bearings, width_m)",
    ),
    Column("centre_lat", Float, comment="circle centre latitude"),
    Column("centre_lon", Float, comment="circle centre longitude"),
    Column("radius_m", Float, comment="circle radius, metres"),
    Column("min_lat", Float, comment="bounding box south, degrees"),
    Column("min_lon", Float, comment="bounding box west, degrees"),
    Column("max_lat", Float, comment="bounding box north, degrees"),
    Column("max_lon", Float, comment="bounding box east, degrees"),
    Column("lower_value", Float, comment="lower limit value"),
    Column("lower_unit", String, comment="lower limit unit"),
    Column("lower_reference", String, comment="lower limit reference (MSL, AGL, FL, SFC ...)"),
    Column("lower_m", Float, comment="lower limit in metres above its reference"),
    Column("upper_value", Float, comment="upper limit value"),
    Column("upper_unit", String, comment="upper limit unit"),
    Column("upper_reference", String, comment="upper limit reference (MSL, AGL, FL, UNL ...)"),
    Column("upper_m", Float, comment="upper limit in metres above its reference (NULL: unlimited)"),
    Column("efflevel", String, comment="EFFLEVEL as given"),
    Column("remarks", JSON, comment="remarks / free text"),
    Column("acm_status", String, comment="ACMSTAT/CMSTAT: ADD, CHANGE, DELETE"),
    Column("datum", String, comment="GEODATUM of the ACM"),
    Index("ix_airspace_name", "name"),
    comment="ACO airspaces (ACMs): shape, geometry, vertical limits.",
)


#: APERIOD / PERIOD / RPERIOD of an airspace: when it is active.
airspace_period_table = Table(
    "airspace_period",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "airspace_id",
        Integer,
        ForeignKey("airspace.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning airspace",
    ),
    Column("seq", Integer, nullable=False, comment="order within the airspace"),
    Column("start", UtcDateTime, nullable=False, comment="start (UTC)"),
    Column("end", UtcDateTime, comment="end (UTC; NULL: open)"),
    Column("mode", String, nullable=False, comment="DISCRETE or INTERVAL"),
    Column("interval", String, comment="INTERVAL frequency word"),
    Column("duration", String, comment="INTERVAL duration text"),
    Column("stop_qualifier", String, comment="stop qualifier as given (UFN, NLT ...)"),
    Column("extra", JSON, comment="other period fields"),
    Index("ix_airspace_period_window", "start", "end"),
    comment="Activation periods of airspaces.",
)


#: CNTRLPT: a named control point of an airspace.
airspace_control_point_table = Table(
    "airspace_control_point",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "airspace_id",
        Integer,
        ForeignKey("airspace.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning airspace",
    ),
    Column("seq", Integer, nullable=False, comment="order within the airspace"),
    Column("type", String, nullable=False, comment="control point type (IP, CP, EP ...)"),
    Column("name", String, nullable=False, comment="control point name"),
    Column("lat", Float, comment="latitude, degrees"),
    Column("lon", Float, comment="longitude, degrees"),
    Column("altitude", String, comment="altitude as given"),
    comment="Control points (CNTRLPT) of airspaces.",
)
