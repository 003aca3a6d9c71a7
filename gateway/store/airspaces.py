"""ACO airspaces as ORM classes, mapped onto the Core tables of
:mod:`gateway.store.airspace_tables`: the ACMs, their activation periods and control points.

Geometry is kept twice: ``geometry`` is GeoJSON (lon/lat degrees; a circle, arc or corridor is
approximated by its outline so any GeoJSON consumer sees the area), and ``geometry_params``
holds the exact parameters of the model's geometry (centre and radius, bearings, widths) so the
model comes back unchanged. A circle's centre and radius are also plain columns, and the
bounding box is stored for coarse spatial filters.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Mapped, relationship

from .airspace_tables import airspace_control_point_table, airspace_period_table, airspace_table
from .base import Base
from .messages import RawSetRow

if TYPE_CHECKING:
    from .messages import MessageRow


class AirspaceRow(Base):
    """One airspace control means (ACMID and the sets that follow it)."""

    __table__ = airspace_table

    id: Mapped[int]
    message_id: Mapped[int]
    seq: Mapped[int]
    name: Mapped[str]
    identifier_kind: Mapped[str]
    acm_type: Mapped[str]
    usages: Mapped[list[str]]
    shape: Mapped[str]
    geometry: Mapped[str | None]
    geometry_params: Mapped[dict[str, Any] | None]
    centre_lat: Mapped[float | None]
    centre_lon: Mapped[float | None]
    radius_m: Mapped[float | None]
    min_lat: Mapped[float | None]
    min_lon: Mapped[float | None]
    max_lat: Mapped[float | None]
    max_lon: Mapped[float | None]
    lower_value: Mapped[float | None]
    lower_unit: Mapped[str | None]
    lower_reference: Mapped[str | None]
    lower_m: Mapped[float | None]
    upper_value: Mapped[float | None]
    upper_unit: Mapped[str | None]
    upper_reference: Mapped[str | None]
    upper_m: Mapped[float | None]
    efflevel: Mapped[str | None]
    remarks: Mapped[list[str] | None]
    acm_status: Mapped[str | None]
    datum: Mapped[str | None]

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

    __table__ = airspace_period_table

    id: Mapped[int]
    airspace_id: Mapped[int]
    seq: Mapped[int]
    start: Mapped[datetime]
    end: Mapped[datetime | None]
    mode: Mapped[str]
    interval: Mapped[str | None]
    duration: Mapped[str | None]
    stop_qualifier: Mapped[str | None]
    extra: Mapped[dict[str, str] | None]


class ControlPointRow(Base):
    """CNTRLPT: a named control point of an airspace."""

    __table__ = airspace_control_point_table

    id: Mapped[int]
    airspace_id: Mapped[int]
    seq: Mapped[int]
    type: Mapped[str]
    name: Mapped[str]
    lat: Mapped[float | None]
    lon: Mapped[float | None]
    altitude: Mapped[str | None]
