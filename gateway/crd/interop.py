"""Import of the plans planners already have: QGroundControl ``.plan`` (JSON) and Mission
Planner / QGC WPL 110 ``.waypoints`` (text), into a :class:`MissionPlan`.

MAVLink mission items map as follows (``MAV_CMD`` numbers):

* 16 NAV_WAYPOINT -> waypoint (param 1 hold time > 0 -> a HOVER loiter of that duration);
* 17 LOITER_UNLIM, 18 LOITER_TURNS, 19 LOITER_TIME -> waypoint with a loiter (param 3 radius,
  sign = direction: positive clockwise; 18 param 1 = loops, 19 param 1 = seconds; radius 0 =
  hover);
* 22 TAKEOFF -> waypoint of a LAUNCH route; 21 LAND -> waypoint of an APPROACH route;
* 178 DO_CHANGE_SPEED -> speed (and speed type) of the following waypoints;
* any other command is skipped with a warning (survey and other complex items too).

Frames: 0/5 GLOBAL (MSL) -> BARO, 3/6 GLOBAL_RELATIVE_ALT (above home) -> AGL (with a
warning: above home, not above terrain), 10/11 GLOBAL_TERRAIN_ALT -> AGL.

Both readers return ``(plan, warnings)``; malformed input raises
:class:`gateway.errors.ParseError` / :class:`~gateway.errors.ValidationError` with the line.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gateway.errors import LimitError, ParseError, ValidationError
from gateway.model.geo import GeoPoint
from gateway.model.plan import (
    AltitudeType,
    Loiter,
    LoiterDirection,
    LoiterType,
    MissionPlan,
    Route,
    RouteType,
    SpeedType,
    Waypoint,
)

MAX_BYTES = 64 * 1024 * 1024
MAX_ITEMS = 65535

NAV_WAYPOINT = 16
LOITER_UNLIM = 17
LOITER_TURNS = 18
LOITER_TIME = 19
LAND = 21
TAKEOFF = 22
DO_CHANGE_SPEED = 178

_FRAMES: dict[int, AltitudeType] = {
    0: AltitudeType.BARO,
    5: AltitudeType.BARO,
    3: AltitudeType.AGL,
    6: AltitudeType.AGL,
    10: AltitudeType.AGL,
    11: AltitudeType.AGL,
}
_RELATIVE_FRAMES = (3, 6)


@dataclass(slots=True)
class _Item:
    index: int
    line: int | None
    command: int
    frame: int
    params: list[float]
    where: str


@dataclass(slots=True)
class _Builder:
    source: str | None
    plan_id: str
    warnings: list[str] = field(default_factory=list)
    cruise: float | None = None
    speed_type: SpeedType = SpeedType.TRUE_AIRSPEED
    home: tuple[float, float, float] | None = None
    relative_warned: bool = False

    def err(self, msg: str, item: _Item, fld: str, got: Any = None) -> ValidationError:
        return ValidationError(
            msg,
            source=self.source,
            line=item.line,
            field=f"{item.where}.{fld}",
            rule="mavlink-mission",
            got=got,
        )

    def build(self, items: list[_Item], name: str | None) -> MissionPlan:
        routes: dict[RouteType, Route] = {}
        number = 0
        for it in items:
            cmd = it.command
            p = it.params
            if cmd == DO_CHANGE_SPEED:
                speed = p[1]
                if speed > 0:
                    self.cruise = speed
                self.speed_type = {0: SpeedType.INDICATED_AIRSPEED, 1: SpeedType.GROUNDSPEED}.get(
                    int(p[0]), self.speed_type
                )
                continue
            if cmd not in (NAV_WAYPOINT, LOITER_UNLIM, LOITER_TURNS, LOITER_TIME, LAND, TAKEOFF):
                self.warnings.append(f"{it.where}: MAV_CMD {cmd} has no CRD equivalent; skipped")
                continue
            alt_type = _FRAMES.get(it.frame)
            if alt_type is None:
                raise self.err("unsupported MAV_FRAME", it, "frame", it.frame)
            if it.frame in _RELATIVE_FRAMES and not self.relative_warned:
                self.warnings.append(
                    f"{it.where}: altitudes relative to home taken as AGL (above the home point, "
                    "not above terrain)"
                )
                self.relative_warned = True
            lat, lon, alt = p[4], p[5], p[6]
            if cmd in (TAKEOFF, LAND) and lat == 0 and lon == 0:
                if self.home is None:
                    raise self.err("position 0,0 and no home position to use", it, "params")
                lat, lon = self.home[0], self.home[1]
            for v, nm in ((lat, "latitude"), (lon, "longitude"), (alt, "altitude")):
                if not math.isfinite(v):
                    raise self.err(f"{nm} is not a finite number", it, "params", v)
            try:
                pos = GeoPoint(lat=lat, lon=lon)
            except ValueError as exc:
                raise self.err(str(exc), it, "params", (lat, lon)) from None
            number += 1
            wp = Waypoint(
                number=number,
                position=pos,
                altitude_m=alt,
                altitude_type=alt_type,
                speed_mps=self.cruise,
                speed_type=self.speed_type,
            )
            if cmd in (LOITER_UNLIM, LOITER_TURNS, LOITER_TIME):
                radius = p[2]
                wp.loiter = Loiter(
                    type=LoiterType.HOVER if radius == 0 else LoiterType.CIRCULAR,
                    radius_m=abs(radius) if radius else None,
                    direction=LoiterDirection.CLOCKWISE
                    if radius > 0
                    else LoiterDirection.COUNTER_CLOCKWISE
                    if radius < 0
                    else LoiterDirection.VEHICLE_DEPENDENT,
                )
                if cmd == LOITER_TURNS:
                    if p[0] < 0 or p[0] != int(p[0]):
                        raise self.err(
                            "loiter turns must be a whole number >= 0", it, "params[0]", p[0]
                        )
                    wp.loiter.loops = int(p[0]) or None
                elif cmd == LOITER_TIME:
                    if p[0] < 0:
                        raise self.err("loiter time must be >= 0", it, "params[0]", p[0])
                    wp.loiter.duration_s = p[0]
            elif cmd == NAV_WAYPOINT and p[0] > 0:
                wp.loiter = Loiter(type=LoiterType.HOVER, duration_s=p[0])
            rtype = {TAKEOFF: RouteType.LAUNCH, LAND: RouteType.APPROACH}.get(cmd, RouteType.FLIGHT)
            route = routes.get(rtype)
            if route is None:
                route = routes[rtype] = Route(route_id=rtype.name.lower(), type=rtype)
            route.waypoints.append(wp)
            if number > MAX_ITEMS:
                raise LimitError("too many mission items", source=self.source, got=number)
        ordered = [routes[t] for t in sorted(routes)]
        return MissionPlan(plan_id=self.plan_id, name=name, routes=ordered)


def _num(v: Any) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError
    return float(v)


def _item_lines(text: str) -> list[int]:
    """Line numbers of the elements of ``mission.items`` (best effort, [] if not found)."""
    dec = json.JSONDecoder()
    at = text.find('"items"', max(text.find('"mission"'), 0))
    if at < 0:
        return []
    pos = text.find("[", at)
    if pos < 0:
        return []
    pos += 1
    lines: list[int] = []
    n = len(text)
    while pos < n:
        while pos < n and text[pos] in " \t\r\n,":
            pos += 1
        if pos >= n or text[pos] == "]":
            break
        lines.append(text.count("\n", 0, pos) + 1)
        try:
            _, pos = dec.raw_decode(text, pos)
        except json.JSONDecodeError:
            return []
    return lines


def load_qgc_plan(
    text: str | bytes, *, source: str | None = None, plan_id: str | None = None
) -> tuple[MissionPlan, list[str]]:
    """A QGroundControl ``.plan`` file (JSON, ``"fileType": "Plan"``) as a MissionPlan."""
    if len(text) > MAX_BYTES:
        raise LimitError("plan file over the size limit", source=source, got=len(text))
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ParseError("not UTF-8 text", source=source, offset=exc.start) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParseError(
            f"malformed JSON: {exc.msg}",
            source=source,
            line=exc.lineno,
            column=exc.colno,
            rule="json",
        ) from None
    except RecursionError:
        raise LimitError("JSON nested too deeply", source=source, rule="json-depth") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise ValidationError(
            'not a QGroundControl plan (no "fileType": "Plan")',
            source=source,
            line=1,
            field="fileType",
            rule="qgc-plan",
            got=doc.get("fileType") if isinstance(doc, dict) else type(doc).__name__,
        )
    mission = doc.get("mission")
    if not isinstance(mission, dict) or not isinstance(mission.get("items"), list):
        raise ValidationError(
            "plan has no mission.items list", source=source, field="mission.items", rule="qgc-plan"
        )
    b = _Builder(source=source, plan_id=plan_id or Path(source or "qgc-plan").stem)
    cruise = mission.get("cruiseSpeed")
    if isinstance(cruise, int | float) and not isinstance(cruise, bool) and cruise > 0:
        b.cruise = float(cruise)
    home = mission.get("plannedHomePosition")
    if isinstance(home, list) and len(home) >= 3:
        try:
            b.home = (_num(home[0]), _num(home[1]), _num(home[2]))
        except TypeError:
            b.home = None
    lines = _item_lines(text)
    items: list[_Item] = []
    for i, raw in enumerate(mission["items"]):
        where = f"mission.items[{i}]"
        line = lines[i] if i < len(lines) else None
        if not isinstance(raw, dict):
            raise ValidationError(
                "mission item is not an object", source=source, line=line, field=where
            )
        if raw.get("type") == "ComplexItem":
            b.warnings.append(f"{where}: complex item {raw.get('complexItemType')!r} skipped")
            continue
        try:
            cmd = int(raw["command"])
            frame = int(raw.get("frame", 3))
            params = [_num(v) for v in raw["params"]]
        except KeyError as exc:
            raise ValidationError(
                f"mission item lacks {exc.args[0]!r}",
                source=source,
                line=line,
                field=where,
                rule="qgc-plan",
            ) from None
        except (TypeError, ValueError):
            raise ValidationError(
                "command, frame and params must be numbers",
                source=source,
                line=line,
                field=where,
                rule="qgc-plan",
            ) from None
        if len(params) != 7:
            raise ValidationError(
                "params must hold 7 values",
                source=source,
                line=line,
                field=f"{where}.params",
                rule="qgc-plan",
                got=len(params),
            )
        if cmd in (NAV_WAYPOINT, LOITER_UNLIM, LOITER_TURNS, LOITER_TIME):
            params = [0.0 if math.isnan(v) and j < 4 else v for j, v in enumerate(params)]
        items.append(_Item(i, line, cmd, frame, params, where))
    return b.build(items, doc.get("name") if isinstance(doc.get("name"), str) else None), b.warnings


def load_waypoints(
    text: str | bytes, *, source: str | None = None, plan_id: str | None = None
) -> tuple[MissionPlan, list[str]]:
    """A Mission Planner / QGC WPL 110 ``.waypoints`` file as a MissionPlan. Item 0 is the home
    position (ArduPilot convention) and becomes no waypoint."""
    if len(text) > MAX_BYTES:
        raise LimitError("waypoints file over the size limit", source=source, got=len(text))
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ParseError("not UTF-8 text", source=source, offset=exc.start) from None
    lines = text.splitlines()
    if not lines or not lines[0].strip().startswith("QGC WPL"):
        raise ParseError(
            'not a waypoints file: the first line must be "QGC WPL 110"',
            source=source,
            line=1,
            rule="qgc-wpl",
            got=lines[0][:40] if lines else "",
        )
    version = lines[0].split()[-1]
    if version != "110":
        raise ParseError(
            "unsupported QGC WPL version",
            source=source,
            line=1,
            rule="qgc-wpl",
            expected="110",
            got=version,
        )
    b = _Builder(source=source, plan_id=plan_id or Path(source or "waypoints").stem)
    items: list[_Item] = []
    for ln, row in enumerate(lines[1:], start=2):
        if not row.strip():
            continue
        cols = row.split("\t") if "\t" in row else row.split()
        cols = [c.strip() for c in cols if c.strip() != ""]
        if len(cols) != 12:
            raise ParseError(
                "a waypoint line has 12 columns: INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE",
                source=source,
                line=ln,
                rule="qgc-wpl",
                expected=12,
                got=len(cols),
            )
        try:
            index, _current, frame, cmd = (int(c) for c in cols[:4])
            nums = [float(c) for c in cols[4:11]]
        except ValueError:
            raise ParseError(
                "non-numeric column", source=source, line=ln, rule="qgc-wpl", got=row[:60]
            ) from None
        if index == 0:
            b.home = (nums[4], nums[5], nums[6])
            continue
        items.append(_Item(index, ln, cmd, frame, nums, f"line {ln}"))
        if len(items) > MAX_ITEMS:
            raise LimitError("too many mission items", source=source, line=ln)
    return b.build(items, None), b.warnings


def load_path(
    path: str | Path,
    *,
    plan_id: str | None = None,
    flatten_transitions: bool = False,
    limits: Any = None,
) -> tuple[MissionPlan, list[str]]:
    """Import any plan file by suffix: ``.plan`` (QGroundControl), ``.waypoints``/``.txt``
    (WPL 110) or ``.crd``/``.xml`` (CRD). ``plan_id`` overrides the imported id."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".crd", ".xml"):
        from ._xml import DEFAULT_LIMITS
        from .reader import load_file

        plan = load_file(
            p, flatten_transitions=flatten_transitions, limits=limits or DEFAULT_LIMITS
        )
        if plan_id:
            plan.plan_id = plan_id
        return plan, []
    max_bytes = limits.max_bytes if limits is not None else MAX_BYTES
    if p.stat().st_size > max_bytes:
        raise LimitError("plan file over the size limit", source=str(p), rule="max-bytes")
    data = p.read_bytes()
    if suffix == ".plan":
        return load_qgc_plan(data, source=str(p), plan_id=plan_id)
    if suffix in (".waypoints", ".txt", ".wpl"):
        return load_waypoints(data, source=str(p), plan_id=plan_id)
    raise ValidationError(
        "unknown plan file type (expected .crd, .xml, .plan, .waypoints or .txt)",
        source=str(p),
        rule="file-type",
        got=p.suffix,
    )


__all__ = ["load_path", "load_qgc_plan", "load_waypoints"]
