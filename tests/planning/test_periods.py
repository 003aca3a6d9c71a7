"""APERIOD expansion (gateway.planning.periods)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.model import Airspace, TimeWindow
from gateway.planning.periods import active_spans, parse_duration, window_spans

MON = datetime(2026, 6, 29, 8, 0, tzinfo=UTC)  # a Monday
H = timedelta(hours=1)
D = timedelta(days=1)


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("7DAY", timedelta(days=7)),
        ("4WK", timedelta(weeks=4)),
        ("12HR", timedelta(hours=12)),
        ("90MIN", timedelta(minutes=90)),
        ("UFN", None),
        ("", None),
        (None, None),
        ("301200ZJUN", None),
    ],
)
def test_parse_duration(text: str | None, want: timedelta | None) -> None:
    assert parse_duration(text) == want


def _interval(freq: str, duration: str | None = "14DAY") -> TimeWindow:
    return TimeWindow(start=MON, end=MON + H, mode="INTERVAL", interval=freq, duration=duration)


def test_discrete_clipped_to_query() -> None:
    tw = TimeWindow(start=MON, end=MON + 3 * H)
    assert window_spans(tw, MON + H, MON + 10 * H) == ([(MON + H, MON + 3 * H)], None)
    assert window_spans(tw, MON + 4 * H, MON + 5 * H) == ([], None)


def test_daily_for_a_week() -> None:
    spans, note = window_spans(_interval("DAILY", "7DAY"), MON - D, MON + 30 * D)
    assert note is None
    assert [s for s, _ in spans] == [MON + k * D for k in range(7)]  # 7 days: 7 occurrences
    assert all(e - s == H for s, e in spans)


def test_weekdays_skip_the_weekend() -> None:
    spans, _ = window_spans(_interval("WEEKDAYS", "7DAY"), MON, MON + 7 * D)
    assert [s.weekday() for s, _ in spans] == [0, 1, 2, 3, 4]


def test_named_days() -> None:
    spans, _ = window_spans(_interval("MON WED FRI", "7DAY"), MON, MON + 7 * D)
    assert [s.weekday() for s, _ in spans] == [0, 2, 4]


def test_weekly_and_query_window_far_ahead() -> None:
    spans, _ = window_spans(_interval("WEEKLY", "UFN"), MON + 70 * D, MON + 78 * D)
    assert spans == [(MON + 70 * D, MON + 70 * D + H), (MON + 77 * D, MON + 77 * D + H)]


def test_unknown_frequency_is_conservative_and_noted() -> None:
    spans, note = window_spans(_interval("MONTHLY BY WEEKDAY", "14DAY"), MON, MON + 30 * D)
    assert spans == [(MON, MON + 14 * D)]
    assert note is not None and "not expanded" in note


def test_no_periods_means_always_active_and_merge() -> None:
    a = Airspace(name="X", acm_type="ROZ")
    assert active_spans(a, MON, MON + H) == ([(MON, MON + H)], [])
    a.periods = [
        TimeWindow(start=MON, end=MON + 2 * H),
        TimeWindow(start=MON + H, end=MON + 3 * H),
        TimeWindow(start=MON + 5 * H, end=None),
    ]
    spans, _ = active_spans(a, None, None)
    assert spans == [(MON, MON + 3 * H), (MON + 5 * H, None)]


@given(
    st.integers(min_value=0, max_value=60 * 24 * 20),
    st.integers(min_value=1, max_value=600),
    st.sampled_from(["DAILY", "WEEKDAYS", "WEEKLY", "EVERY OTHER DAY", "TUE THUR"]),
)
def test_spans_lie_inside_the_query(offset_min: int, length_min: int, freq: str) -> None:
    lo = MON + timedelta(minutes=offset_min)
    hi = lo + timedelta(minutes=length_min)
    spans, _ = window_spans(_interval(freq, "14DAY"), lo, hi)
    for s, e in spans:
        assert s is not None and e is not None
        assert lo <= s <= e <= hi
