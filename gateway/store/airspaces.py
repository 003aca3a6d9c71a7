"""Tables of ACO airspaces: the ACMs, their activation periods and control points.

Geometry is kept twice: ``geometry`` is GeoJSON (lon/lat degrees; a circle, arc or corridor is
approximated by its outline so any GeoJSON consumer sees the area), and ``geometry_params``
holds the exact parameters of the model's geometry (centre and radius, bearings, widths) so the
model comes back unchanged. A circle's centre and radius are also plain columns, and the
bounding box is stored for coarse spatial filters.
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


class AirspaceRow(Base):
    """One airspace control means (ACMID and the sets that follow it)."""

    __tablename__ = "airspace"
    __table_args__ = (
        Index("ix_airspace_name", "name"),
        {"comment": "ACO airspaces (ACMs): shape, geometry, vertical limits."},
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    message_id: Mapped[int] = mapped_column(
        ForeignKey("message.id", ondelete="CASCADE"), index=True, comment="owning ACO"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order of the ACM in its message")
    name: Mapped[str] = mapped_column(String, comment="ACMID NAME: or DESIG: value")
    identifier_kind: Mapped[str] = mapped_column(String, comment="NAME or DESIG")
    acm_type: Mapped[str] = mapped_column(String, comment="ACMID ACM: type (ROZ, ROA ...)")
    usages: Mapped[list[str]] = mapped_column(JSON, comment="ACMID USE: values")
    shape: Mapped[str] = mapped_column(String, comment="shape word (POLYGON, CIRCLE ...)")
    geometry: Mapped[str | None] = mapped_column(
        Text, comment="GeoJSON geometry, lon/lat degrees (circles and arcs as outlines)"
    )
    geometry_params: Mapped[dict[str, Any] | None] = mapped_column(
        JSON, comment="exact parameters of the geometry (centre, radius_m, bearings, width_m)"
    )
    centre_lat: Mapped[float | None] = mapped_column(Float, comment="circle centre latitude")
    centre_lon: Mapped[float | None] = mapped_column(Float, comment="circle centre longitude")
    radius_m: Mapped[float | None] = mapped_column(Float, comment="circle radius, metres")
    min_lat: Mapped[float | None] = mapped_column(Float, comment="bounding box south, degrees")
    min_lon: Mapped[float | None] = mapped_column(Float, comment="bounding box west, degrees")
    max_lat: Mapped[float | None] = mapped_column(Float, comment="bounding box north, degrees")
    max_lon: Mapped[float | None] = mapped_column(Float, comment="bounding box east, degrees")
    lower_value: Mapped[float | None] = mapped_column(Float, comment="lower limit value")
    lower_unit: Mapped[str | None] = mapped_column(String, comment="lower limit unit")
    lower_reference: Mapped[str | None] = mapped_column(
        String, comment="lower limit reference (MSL, AGL, FL, SFC ...)"
    )
    lower_m: Mapped[float | None] = mapped_column(
        Float, comment="lower limit in metres above its reference"
    )
    upper_value: Mapped[float | None] = mapped_column(Float, comment="upper limit value")
    upper_unit: Mapped[str | None] = mapped_column(String, comment="upper limit unit")
    upper_reference: Mapped[str | None] = mapped_column(
        String, comment="upper limit reference (MSL, AGL, FL, UNL ...)"
    )
    upper_m: Mapped[float | None] = mapped_column(
        Float, comment="upper limit in metres above its reference (NULL: unlimited)"
    )
    efflevel: Mapped[str | None] = mapped_column(String, comment="EFFLEVEL as given")
    remarks: Mapped[list[str] | None] = mapped_column(JSON, comment="remarks / free text")
    acm_status: Mapped[str | None] = mapped_column(
        String, comment="ACMSTAT/CMSTAT: ADD, CHANGE, DELETE"
    )
    datum: Mapped[str | None] = mapped_column(String, comment="GEODATUM of the ACM")

    message: Mapped[MessageRow] = relationship(back_populates="airspaces")
    periods: Mapped[list[AirspacePeriodRow]] = relationship(
        cascade="all, delete-orphan", order_by="AirspacePeriodRow.seq"
    )
    control_points: Mapped[list[ControlPointRow]] = relationship(
        cascade="all, delete-orphan", order_by="ControlPointRow.seq"
    )
    raw_sets: Mapped[list[RawSetRow]] = relationship(
        primaryjoin="RawSetRow.airspace_id == AirspaceRow.id",
        order_by="RawSetRow.seq",
        viewonly=True,
    )


class AirspacePeriodRow(Base):
    """APERIOD / PERIOD / RPERIOD of an airspace: when it is active."""

    __tablename__ = "airspace_period"
    __table_args__ = (
        Index("ix_airspace_period_window", "start", "end"),
        {"comment": "Activation periods of airspaces."},
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    airspace_id: Mapped[int] = mapped_column(
        ForeignKey("airspace.id", ondelete="CASCADE"), index=True, comment="owning airspace"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order within the airspace")
    start: Mapped[datetime] = mapped_column(UtcDateTime, comment="start (UTC)")
    end: Mapped[datetime | None] = mapped_column(UtcDateTime, comment="end (UTC; NULL: open)")
    mode: Mapped[str] = mapped_column(String, comment="DISCRETE or INTERVAL")
    interval: Mapped[str | None] = mapped_column(String, comment="INTERVAL frequency word")
    duration: Mapped[str | None] = mapped_column(String, comment="INTERVAL duration text")
    stop_qualifier: Mapped[str | None] = mapped_column(
        String, comment="stop qualifier as given (UFN, NLT ...)"
    )
    extra: Mapped[dict[str, str] | None] = mapped_column(JSON, comment="other period fields")


class ControlPointRow(Base):
    """CNTRLPT: a named control point of an airspace."""

    __tablename__ = "airspace_control_point"
    __table_args__ = ({"comment": "Control points (CNTRLPT) of airspaces."},)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, comment="database id")
    airspace_id: Mapped[int] = mapped_column(
        ForeignKey("airspace.id", ondelete="CASCADE"), index=True, comment="owning airspace"
    )
    seq: Mapped[int] = mapped_column(Integer, comment="order within the airspace")
    type: Mapped[str] = mapped_column(String, comment="control point type (IP, CP, EP ...)")
    name: Mapped[str] = mapped_column(String, comment="control point name")
    lat: Mapped[float | None] = mapped_column(Float, comment="latitude, degrees")
    lon: Mapped[float | None] = mapped_column(Float, comment="longitude, degrees")
    altitude: Mapped[str | None] = mapped_column(String, comment="altitude as given")
