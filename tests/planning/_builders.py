"""Builders of small plans and airspaces for the planning tests."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from gateway.model import (
    Airspace,
    AltitudeReference,
    AltitudeType,
    GeoPoint,
    LengthUnit,
    MissionPlan,
    Route,
    Shape,
    TimeWindow,
    VerticalLimit,
    Waypoint,
)

T0 = datetime(2026, 7, 1, 10, 0, tzinfo=UTC)
M_PER_DEG_EQ = 111_319.49  # WGS-84 metres per degree of longitude on the equator


def fl(n: float) -> VerticalLimit:
    return VerticalLimit(value=n, unit=LengthUnit.FL, reference=AltitudeReference.FL)


def ft(n: float, ref: AltitudeReference = AltitudeReference.MSL) -> VerticalLimit:
    return VerticalLimit(value=n, unit=LengthUnit.FT, reference=ref)


def leg_plan(
    a: tuple[float, float],
    b: tuple[float, float],
    *,
    alt_a: float = 1000.0,
    alt_b: float | None = None,
    t_a: datetime | None = T0,
    minutes: float | None = 60.0,
    altitude_type: AltitudeType = AltitudeType.BARO,
) -> MissionPlan:
    """A one-leg plan from a=(lat, lon) to b=(lat, lon)."""
    t_b = t_a + timedelta(minutes=minutes) if t_a is not None and minutes is not None else None
    wps = [
        Waypoint(
            number=1,
            position=GeoPoint(lat=a[0], lon=a[1]),
            altitude_m=alt_a,
            altitude_type=altitude_type,
            arrival_time=t_a,
        ),
        Waypoint(
            number=2,
            position=GeoPoint(lat=b[0], lon=b[1]),
            altitude_m=alt_a if alt_b is None else alt_b,
            altitude_type=altitude_type,
            arrival_time=t_b,
        ),
    ]
    return MissionPlan(plan_id="T", routes=[Route(route_id="R1", waypoints=wps)])


def airspace(
    geometry: object,
    shape: Shape,
    *,
    name: str = "A1",
    acm: str = "ROA",
    lower: VerticalLimit | None = None,
    upper: VerticalLimit | None = None,
    usages: list[str] | None = None,
    periods: list[TimeWindow] | None = None,
) -> Airspace:
    return Airspace(
        name=name,
        acm_type=acm,
        shape=shape,
        geometry=geometry,  # type: ignore[arg-type]
        lower=lower if lower is not None else VerticalLimit.surface(),
        upper=upper if upper is not None else fl(200),
        usages=usages or [],
        periods=periods or [],
    )
