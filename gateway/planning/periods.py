"""When an airspace is active: its APERIOD windows expanded over a query interval.

ADatP-3 APERIOD (docs/planning.md, ../shared/notes/adatp3.md "APERIOD"): f1 time mode
``DISCRETE`` | ``INTERVAL``; f2 start DTG; f3 stop DTG or a stop qualifier (UFN ...); f4 the
interval frequency (INTERVAL only); f5 the interval duration (``7DAY``, ``4WK``, ``UFN`` ...).

The gateway's reading:

* DISCRETE: active from start to stop; no stop (UFN, UNK) = until further notice.
* INTERVAL: the window [start, stop] is one occurrence, repeated at the frequency for the
  duration counted from ``start`` (``UFN`` or absent = without end). Frequencies: DAILY,
  WEEKDAYS (Mon-Fri), WEEKENDS, WEEKLY, BIWEEKLY (every 14 days), EVERY OTHER DAY, MONTHLY BY
  DATE, YEARLY, day names (``MON WED FRI``, ``TUE THUR``, ``SUN`` ... ``SAT``). A frequency the
  gateway cannot expand (MONTHLY BY WEEKDAY, free text) is taken as active throughout from the
  first start to the end of the duration: conservative, and noted.
* An airspace with no APERIOD at all is active whenever the ACO is (always, for the check).
"""

from __future__ import annotations

import re
from datetime import datetime, timedelta

from gateway.model import Airspace, TimeWindow
from gateway.model.time import utc

Span = tuple[datetime | None, datetime | None]

_DAYS = {
    "MON": 0,
    "TUE": 1,
    "TUES": 1,
    "WED": 2,
    "THU": 3,
    "THUR": 3,
    "THURS": 3,
    "FRI": 4,
    "SAT": 5,
    "SUN": 6,
}
_DUR = re.compile(r"^\s*(\d+)\s*(MIN|HRS?|H|DAYS?|D|WKS?|W|MONS?|MO|YRS?|Y)\s*$", re.I)
_MAX_OCCURRENCES = 10_000


def parse_duration(text: str | None) -> timedelta | None:
    """``7DAY`` -> 7 days, ``4WK`` -> 28 days, ``12HR`` ... ; UFN, empty or unknown -> None."""
    if not text:
        return None
    m = _DUR.match(text)
    if not m:
        return None
    n = int(m.group(1))
    unit = m.group(2).upper()
    if unit.startswith("MIN"):
        return timedelta(minutes=n)
    if unit.startswith("H"):
        return timedelta(hours=n)
    if unit.startswith("D"):
        return timedelta(days=n)
    if unit.startswith("W"):
        return timedelta(weeks=n)
    if unit.startswith("MO"):
        return timedelta(days=30 * n)
    return timedelta(days=365 * n)


def _overlap(a0: datetime | None, a1: datetime | None, b0: datetime | None, b1: datetime | None):
    s = a0 if b0 is None else (b0 if a0 is None else max(a0, b0))
    e = a1 if b1 is None else (b1 if a1 is None else min(a1, b1))
    if s is not None and e is not None and e < s:
        return None
    return (s, e)


def _add_months(dt: datetime, n: int) -> datetime | None:
    y, m = divmod(dt.month - 1 + n, 12)
    try:
        return dt.replace(year=dt.year + y, month=m + 1)
    except ValueError:  # 31st in a shorter month: that month has no occurrence
        return None


def window_spans(
    tw: TimeWindow, lo: datetime | None, hi: datetime | None
) -> tuple[list[Span], str | None]:
    """The active spans of one APERIOD window that overlap [lo, hi] (None = open), and a note
    when the expansion had to be conservative."""
    start, end = tw.start, tw.end
    if (tw.mode or "DISCRETE").upper() != "INTERVAL" or end is None or not tw.interval:
        ov = _overlap(start, end, lo, hi)
        return ([ov] if ov else []), None
    length = end - start
    dur = parse_duration(tw.duration)
    until = start + dur if dur is not None else None
    if tw.stop_qualifier and tw.stop_qualifier.upper() == "UFN":
        until = None
    freq = " ".join(tw.interval.upper().split())
    step: timedelta | None = None
    days: set[int] | None = None
    months = 0
    if freq == "DAILY":
        step = timedelta(days=1)
    elif freq == "WEEKLY":
        step = timedelta(weeks=1)
    elif freq == "BIWEEKLY":
        step = timedelta(weeks=2)
    elif freq == "EVERY OTHER DAY":
        step = timedelta(days=2)
    elif freq == "WEEKDAYS":
        step, days = timedelta(days=1), {0, 1, 2, 3, 4}
    elif freq == "WEEKENDS":
        step, days = timedelta(days=1), {5, 6}
    elif freq == "MONTHLY BY DATE":
        months = 1
    elif freq == "YEARLY":
        months = 12
    else:
        words = freq.split()
        if words and all(w in _DAYS for w in words):
            step, days = timedelta(days=1), {_DAYS[w] for w in words}
    if step is None and not months:
        ov = _overlap(start, until, lo, hi)
        note = f"APERIOD interval {tw.interval!r} not expanded: taken as active throughout"
        return ([ov] if ov else []), note
    if hi is None and until is None:
        ov = _overlap(start, None, lo, hi)
        return ([ov] if ov else []), "open-ended repeating APERIOD over an untimed plan"
    spans: list[Span] = []
    k = 0
    if step is not None and lo is not None and lo - length > start:
        k = max(0, int((lo - length - start) / step) - 1)  # skip occurrences before lo
    while len(spans) < _MAX_OCCURRENCES:
        if months:
            occ = _add_months(start, months * k)
            k += 1
            if occ is None:
                continue
        else:
            assert step is not None
            occ = start + step * k
            k += 1
        if (hi is not None and occ > hi) or (until is not None and occ >= until):
            break
        if days is not None and occ.weekday() not in days:
            continue
        occ_end = occ + length
        if until is not None:
            occ_end = min(occ_end, until)
        ov = _overlap(occ, occ_end, lo, hi)
        if ov:
            spans.append(ov)
    return spans, None


def active_spans(
    airspace: Airspace, lo: datetime | None, hi: datetime | None
) -> tuple[list[Span], list[str]]:
    """Where ``airspace`` is active within [lo, hi]: merged, sorted spans, and notes."""
    lo = utc(lo) if lo is not None else None
    hi = utc(hi) if hi is not None else None
    if not airspace.periods:
        return [(lo, hi)], []
    spans: list[Span] = []
    notes: list[str] = []
    for tw in airspace.periods:
        got, note = window_spans(tw, lo, hi)
        spans.extend(got)
        if note and note not in notes:
            notes.append(note)
    return _merge(spans), notes


def _merge(spans: list[Span]) -> list[Span]:
    if len(spans) <= 1:
        return spans

    def key(s: Span) -> tuple[float, float]:
        a = s[0].timestamp() if s[0] is not None else float("-inf")
        b = s[1].timestamp() if s[1] is not None else float("inf")
        return (a, b)

    ordered = sorted(spans, key=key)
    out: list[Span] = [ordered[0]]
    for s, e in ordered[1:]:
        ps, pe = out[-1]
        if pe is None or (s is not None and s <= pe) or s is None:
            if pe is None or e is None:
                out[-1] = (ps, None)
            else:
                out[-1] = (ps, max(pe, e))
        else:
            out.append((s, e))
    return out
