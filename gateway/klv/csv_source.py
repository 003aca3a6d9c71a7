"""Telemetry from a CSV file, interpolated to video frames and encoded as ST 0601 packets.

One row per telemetry sample, a header row naming the columns (case-insensitive, any order,
empty cells allowed: that column is interpolated from the other rows). ``time`` is required;
every other column is optional.

=================  ====  ====================================================================
column             tag   meaning (units)
=================  ====  ====================================================================
time               2     ISO-8601 UTC (``2026-12-13T01:02:03.5Z``) or POSIX seconds (float)
lat, lon           13/14 sensor (platform) latitude / longitude, WGS-84 degrees
alt                15    sensor true altitude, metres above MSL
heading            5     platform true heading, degrees
pitch, roll        6/7   platform pitch / roll, degrees
sensor_az          18    sensor relative azimuth, degrees (0..360, wraps)
sensor_el          19    sensor relative elevation, degrees
sensor_roll        20    sensor relative roll, degrees
hfov, vfov         16/17 sensor horizontal / vertical field of view, degrees
slant_range        21    metres
target_width       22    metres
frame_lat          23    frame-centre latitude, degrees
frame_lon          24    frame-centre longitude, degrees
frame_elev         25    frame-centre elevation, metres
airspeed           8     true airspeed, m/s
ias                9     indicated airspeed, m/s
groundspeed        56    m/s
mag_heading        64    platform magnetic heading, degrees
mission            3     mission id (text; the value of the latest row is used)
tail               4     platform tail number (text)
platform           10    platform designation (text)
sensor             11    image source sensor (text)
call_sign          59    platform call sign (text)
=================  ====  ====================================================================

Any ST 0601 item key of the codec's table (``sensor_latitude``, ``wind_direction``...) is
accepted as a column name too. Angles that wrap (heading, azimuth, roll) are interpolated the
short way round. Tag 12 (image coordinate system) is written as "Geodetic WGS84" and tag 65 as
the codec's version.

A frame at video time ``t`` (seconds since the first frame) gets the telemetry at
``start + t`` where ``start`` is the first row's time unless given; frames outside the
recording get the first / last row (no extrapolation).
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from gateway.errors import EncodeError, ParseError, ValidationError

ALIASES: dict[str, int] = {
    "lat": 13,
    "lon": 14,
    "alt": 15,
    "heading": 5,
    "pitch": 6,
    "roll": 7,
    "sensor_az": 18,
    "sensor_el": 19,
    "sensor_roll": 20,
    "hfov": 16,
    "vfov": 17,
    "slant_range": 21,
    "target_width": 22,
    "frame_lat": 23,
    "frame_lon": 24,
    "frame_elev": 25,
    "airspeed": 8,
    "ias": 9,
    "groundspeed": 56,
    "mag_heading": 64,
    "mission": 3,
    "tail": 4,
    "platform": 10,
    "sensor": 11,
    "call_sign": 59,
}
#: angles interpolated modulo 360
WRAPPING = frozenset({5, 18, 20, 64, 35, 71})
TEXT_TAGS = frozenset({3, 4, 10, 11, 12, 59, 70, 106, 107, 108, 129, 135})


def _tag_for(column: str) -> int | None:
    from .st0601 import TAG_BY_KEY

    c = column.strip().lower()
    if c in ALIASES:
        return ALIASES[c]
    if c in TAG_BY_KEY:
        return int(TAG_BY_KEY[c])
    return None


def parse_time(text: str) -> float:
    """POSIX seconds from an ISO-8601 UTC time or a number of seconds."""
    s = text.strip()
    try:
        return float(s)
    except ValueError:
        pass
    if s.endswith(("Z", "z")):
        s = s[:-1] + "+00:00"
    dt = datetime.fromisoformat(s)
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    return dt.timestamp()


@dataclass(slots=True)
class TelemetryTable:
    """Columns of telemetry: ``times`` (POSIX s, increasing), numeric ``columns`` by tag and
    text columns (step-wise) by tag."""

    times: np.ndarray
    columns: dict[int, np.ndarray] = field(default_factory=dict)
    text: dict[int, list[str]] = field(default_factory=dict)
    source: str | None = None

    _grid: Any = None  # the columns by time row, see _prepare

    def _prepare(self) -> Any:
        """Every column filled onto the common time grid once (NaN gaps interpolated, angles
        unwrapped, texts forward-filled) and laid out by time row: for each row the values of
        every numeric column and their steps to the next row, so that :meth:`at` is one
        bisection and one lerp over a row."""
        times = self.times
        tags: list[int] = []
        grid: list[np.ndarray] = []
        wraps: list[int] = []
        for tag, col in self.columns.items():
            ok = ~np.isnan(col)
            if not ok.any():
                continue
            tt, vv = times[ok], col[ok]
            if tag in WRAPPING:
                vv = np.unwrap(np.radians(vv))
                wraps.append(tag)
            tags.append(tag)
            grid.append(np.interp(times, tt, vv))
        n = len(times)
        if grid:
            g = np.array(grid).T  # (rows, columns)
            rows = [tuple(r) for r in g.tolist()]
            # (the step to the next row: the same double subtraction as at the lerp)
            steps = [tuple(r) for r in np.diff(g, axis=0).tolist()] + [tuple([0.0] * len(tags))]
        else:
            rows = steps = [()] * n
        text_tags: list[int] = []
        text_cols: list[list[str]] = []
        for tag, vals in self.text.items():
            first = next((x for x in vals if x), None)
            if first is None:
                continue
            filled, cur = [], first
            for x in vals:
                cur = x or cur
                filled.append(cur)
            text_tags.append(tag)
            text_cols.append(filled)
        text_rows = list(zip(*text_cols, strict=True)) if text_cols else [()] * n
        self._grid = (times.tolist(), tags, rows, steps, wraps, text_tags, text_rows)
        return self._grid

    def at(self, t: float) -> dict[int, Any]:
        """Items (tag -> physical value) at POSIX time ``t`` (clamped to the recording)."""
        grid = self._grid or self._prepare()
        times, tags, rows, steps, wraps, text_tags, text_rows = grid
        n = len(times)
        i = bisect_right(times, t) - 1
        if i < 0:
            i, w = 0, 0.0
        elif i >= n - 1:
            i, w = n - 1, 0.0
        else:
            w = (t - times[i]) / (times[i + 1] - times[i])
        if w == 0.0:
            out = dict(zip(tags, rows[i], strict=True))
        else:
            out = dict(
                zip(tags, [v + d * w for v, d in zip(rows[i], steps[i], strict=True)], strict=True)
            )
        for tag in wraps:
            out[tag] = math.degrees(out[tag]) % 360.0
        out.update(zip(text_tags, text_rows[i], strict=True))
        return out


def read_telemetry_csv(path: str | os.PathLike[str]) -> TelemetryTable:
    """Read a telemetry CSV (see the module docstring); ParseError/ValidationError with the
    line and column on bad input."""
    from .st0601 import TAGS, Family

    src = os.fspath(path)
    with open(src, newline="", encoding="utf-8-sig") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ParseError("empty CSV file", source=src, line=1, rule="telemetry CSV: a header row")
    header = [h.strip() for h in rows[0]]
    low = [h.lower() for h in header]
    if "time" not in low:
        raise ValidationError(
            "no 'time' column",
            source=src,
            line=1,
            field="time",
            rule="telemetry CSV columns",
            expected="time",
            got=",".join(header),
        )
    tcol = low.index("time")
    tags: dict[int, int] = {}  # column index -> tag
    for i, h in enumerate(low):
        if i == tcol or not h:
            continue
        tag = _tag_for(h)
        if tag is None:
            raise ValidationError(
                f"unknown column {header[i]!r}",
                source=src,
                line=1,
                column=i + 1,
                field=header[i],
                rule="telemetry CSV columns (see docs/ts.md)",
                expected=", ".join(sorted(ALIASES)),
                got=header[i],
            )
        tags[i] = tag
    body = [(n + 2, r) for n, r in enumerate(rows[1:]) if any(c.strip() for c in r)]
    if not body:
        raise ValidationError(
            "no telemetry rows", source=src, line=2, rule="telemetry CSV: at least one row"
        )
    times = np.empty(len(body))
    numeric: dict[int, np.ndarray] = {}
    text: dict[int, list[str]] = {}
    for tag in tags.values():
        spec = TAGS.get(tag)
        if tag in TEXT_TAGS or (spec is not None and spec.family is Family.UTF8):
            text[tag] = []
        else:
            numeric[tag] = np.full(len(body), np.nan)
    for k, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise ParseError(
                f"row has {len(row)} cells, the header {len(header)}",
                source=src,
                line=line,
                rule="telemetry CSV: one cell per column",
                expected=len(header),
                got=len(row),
            )
        try:
            times[k] = parse_time(row[tcol])
        except ValueError:
            raise ParseError(
                "bad time",
                source=src,
                line=line,
                column=tcol + 1,
                field="time",
                rule="ISO-8601 UTC or POSIX seconds",
                got=row[tcol],
            ) from None
        for ci, tag in tags.items():
            cell = row[ci].strip()
            if tag in text:
                text[tag].append(cell)
                continue
            if not cell:
                continue
            try:
                v = float(cell)
            except ValueError:
                raise ParseError(
                    "not a number",
                    source=src,
                    line=line,
                    column=ci + 1,
                    field=header[ci],
                    rule="telemetry CSV numeric column",
                    got=cell,
                ) from None
            spec = TAGS.get(tag)
            if (
                spec is not None
                and spec.family in (Family.UMAP, Family.SMAP, Family.IMAPB)
                and tag not in WRAPPING
                and not spec.lo <= v <= spec.hi
            ):
                raise ValidationError(
                    f"{header[ci]} out of the ST 0601 range of tag {tag}",
                    source=src,
                    line=line,
                    column=ci + 1,
                    field=header[ci],
                    rule=f"ST 0601 tag {tag} ({spec.name}) range",
                    expected=f"{spec.lo:g}..{spec.hi:g}",
                    got=v,
                )
            numeric[tag][k] = v
    order = np.argsort(times, kind="stable")
    if np.any(np.diff(times[order]) == 0) and len(times) > 1:
        # duplicate times: keep the last row of each time
        _, last_idx = np.unique(times[order][::-1], return_index=True)
        keep = np.sort(len(order) - 1 - last_idx)
        order = order[keep]
    table = TelemetryTable(times[order], {t: c[order] for t, c in numeric.items()}, {}, src)
    table.text = {t: [v[i] for i in order.tolist()] for t, v in text.items()}
    return table


def csv_packet_source(
    table: TelemetryTable,
    *,
    start: float | None = None,
    extra: dict[int, Any] | None = None,
    classification: Any = None,
) -> Callable[[int, int], bytes]:
    """A ``packet_for_frame`` that encodes the telemetry at each frame's time.

    Frame time = ``start`` (default: the first row's time) + (PTS - first PTS) / 90 kHz.
    Tag 48 (ST 0102 security) gets ``classification`` (default: the model's UNCLASSIFIED),
    since ST 0902 requires it in the minimum set.
    """
    from gateway.model import UNCLASSIFIED

    from .st0601 import Raw, encode_packet, encode_value
    from .ts import PTS_CLOCK, pts_diff

    t0 = float(table.times[0]) if start is None else float(start)
    first: list[int] = []
    fixed: dict[int, Any] = {
        12: "Geodetic WGS84",
        48: UNCLASSIFIED if classification is None else classification,
    }
    if extra:
        fixed.update(extra)
    # the fixed sets (tag 48's ST 0102 set) are the same bytes in every packet: encoded once
    # (a value the encoder refuses is left as it is, and the frame's encode gives the error;
    # numbers and text stay values, the generated encoder packs those itself)
    for tag, value in fixed.items():
        if isinstance(value, str | int | float | Raw):
            continue
        with contextlib.suppress(EncodeError, ValidationError):
            fixed[tag] = Raw(encode_value(tag, value, out_of_range="clamp"))

    def for_frame(index: int, pts: int) -> bytes:
        if not first:
            first.append(pts)
        t = t0 + pts_diff(pts, first[0]) / PTS_CLOCK
        items: dict[int, Any] = {2: round(t * 1e6)}
        items.update(table.at(t))
        for k, v in fixed.items():
            items.setdefault(k, v)
        return encode_packet(items, out_of_range="clamp")

    return for_frame


def write_telemetry_csv(path: str | os.PathLike[str], rows: list[dict[str, Any]]) -> None:
    """Write rows (dicts keyed by column name) as a telemetry CSV."""
    if not rows:
        raise ValidationError("no rows to write", field="rows", expected=">= 1", got=0)
    cols = list(rows[0])
    with open(os.fspath(path), "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])


__all__ = [
    "ALIASES",
    "TelemetryTable",
    "csv_packet_source",
    "parse_time",
    "read_telemetry_csv",
    "write_telemetry_csv",
]
