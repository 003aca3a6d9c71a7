"""Time windows. Every datetime in the model is timezone-aware UTC."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime


def utc(dt: datetime) -> datetime:
    """Return ``dt`` as aware UTC; a naive datetime is taken to be UTC already."""
    if dt.tzinfo is None:
        return dt.replace(tzinfo=UTC)
    return dt.astimezone(UTC)


@dataclass(slots=True, kw_only=True)
class TimeWindow:
    """A period from ``start`` to ``end`` (``None`` = open: until further notice).

    ``mode`` keeps the ADatP-3 APERIOD time mode (``DISCRETE`` or ``INTERVAL``); for INTERVAL,
    ``interval`` holds the frequency word (``DAILY``...) and ``duration`` its duration text, and
    ``stop_qualifier`` words such as ``UFN`` or ``NLT`` are kept as given.
    """

    start: datetime
    end: datetime | None = None
    mode: str = "DISCRETE"
    interval: str | None = None
    duration: str | None = None
    stop_qualifier: str | None = None
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.start = utc(self.start)
        if self.end is not None:
            self.end = utc(self.end)
            if self.end < self.start:
                raise ValueError(f"window ends ({self.end}) before it starts ({self.start})")

    def contains(self, t: datetime) -> bool:
        t = utc(t)
        return self.start <= t and (self.end is None or t <= self.end)

    def overlap(
        self, start: datetime, end: datetime | None
    ) -> tuple[datetime, datetime | None] | None:
        """The overlap of this window with [start, end], or None."""
        s = max(self.start, utc(start))
        ends = [e for e in (self.end, utc(end) if end is not None else None) if e is not None]
        e = min(ends) if ends else None
        if e is not None and e < s:
            return None
        return (s, e)
