"""The domain model's own invariants."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone

import pytest

from gateway.model import (
    AltitudeReference,
    Classification,
    GeoPoint,
    LengthUnit,
    Level,
    TimeWindow,
    VerticalLimit,
    highest,
)


def test_geopoint_range_checked() -> None:
    GeoPoint(lat=90, lon=-180)
    with pytest.raises(ValueError):
        GeoPoint(lat=90.1, lon=0)
    with pytest.raises(ValueError):
        GeoPoint(lat=0, lon=180.5)


def test_vertical_limit_metres() -> None:
    assert VerticalLimit(
        value=100, unit=LengthUnit.FL, reference=AltitudeReference.FL
    ).metres == pytest.approx(3048.0)
    assert VerticalLimit(
        value=1000, unit=LengthUnit.FT, reference=AltitudeReference.MSL
    ).metres == pytest.approx(304.8)
    assert VerticalLimit.unlimited().metres is None


def test_time_window_is_utc_and_ordered() -> None:
    plus2 = timezone(timedelta(hours=2))
    w = TimeWindow(start=datetime(2026, 1, 1, 12, tzinfo=plus2), end=datetime(2026, 1, 1, 14))
    assert w.start == datetime(2026, 1, 1, 10, tzinfo=UTC)
    assert w.contains(datetime(2026, 1, 1, 13, tzinfo=UTC))
    assert not w.contains(datetime(2026, 1, 1, 14, 1, tzinfo=UTC))
    assert w.overlap(datetime(2026, 1, 1, 13, tzinfo=UTC), None) == (
        datetime(2026, 1, 1, 13, tzinfo=UTC),
        datetime(2026, 1, 1, 14, tzinfo=UTC),
    )
    with pytest.raises(ValueError):
        TimeWindow(start=datetime(2026, 1, 2), end=datetime(2026, 1, 1))


def test_classification_levels_and_highest() -> None:
    assert Level.parse("NATO SECRET") is Level.SECRET
    assert Level.parse("unclas") is Level.UNCLASSIFIED
    with pytest.raises(ValueError):
        Level.parse("SORTA SECRET")
    a = Classification(level=Level.CONFIDENTIAL, releasable_to=["NATO", "USA"])
    b = Classification(level=Level.SECRET, releasable_to=["USA", "GBR"], caveats=["X"])
    h = highest(a, None, b)
    assert h.level is Level.SECRET and h.releasable_to == ["USA"] and h.caveats == ["X"]
    cleared = Classification(level=Level.SECRET, releasable_to=["USA"])
    assert cleared.dominates(h)
    assert not Classification(level=Level.CONFIDENTIAL).dominates(h)
