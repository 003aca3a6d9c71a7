"""The TAK output: CoT events from live DLI telemetry, an approved plan and the ACO.

Telemetry is taken as ``gateway klv live`` takes it (:class:`gateway.klv.telemetry.
DliUdpListener`), mapped to ST 0601 items and completed with the frame geometry the KLV path
computes (:func:`gateway.klv.dli_mapping.complete_geometry`), so the vehicle, its sensor cone,
the SPI and the footprint TAK draws are the ones the KLV stream carries. The planned route of
an approved plan and the active airspaces of the ACO in force are sent as shapes, again every
``shapes_every_s``.

Nothing above ``max_level`` (the highest marking the output may carry) is sent: each event
has the level of what it shows (the telemetry's marking; the plan's product classification;
the ACO's marking), and an event above it is counted in ``withheld`` instead.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from gateway.model.classification import Classification, Level
from gateway.tak import cot
from gateway.tak.transport import CotSender


@dataclass
class TakReport:
    telemetry: str
    to: list[str]
    sent: int = 0
    withheld: int = 0
    vehicle_events: int = 0
    spi_events: int = 0
    footprint_events: int = 0
    shape_events: int = 0
    no_telemetry_ticks: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    stopped_by: str = ""
    errors: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def marking_text(c: Classification | None) -> str:
    if c is None:
        return "UNCLASSIFIED"
    return c.marking or c.level.name.replace("_", " ")


class _MemoGeoid:
    """The geoid of a TAK output with the last few points remembered: one tick asks N at
    the vehicle three times (height, frame geometry, SPI) and the answer is the same."""

    __slots__ = ("_geoid", "_memo", "approximate")

    def __init__(self, geoid: Any) -> None:
        self._geoid = geoid
        self._memo: dict[tuple[float, float], float] = {}
        self.approximate = bool(getattr(geoid, "approximate", False))

    def undulation(self, lat: float, lon: float) -> float:
        key = (lat, lon)
        n = self._memo.get(key)
        if n is None:
            if len(self._memo) >= 8:
                self._memo.clear()
            n = self._memo[key] = float(self._geoid.undulation(lat, lon))
        return n


#: keys of :func:`cot_items` beside the ST 0601 tags (ST 0601 has no ground track): the
#: course over ground (degrees true) and, when #3009 gives no ground speed (tag 56), the speed
#: of #4000's inertial velocity (m/s)
COG = 10_001
SOG = 10_002
#: below this ground speed (m/s) the course is undefined (a hover): the heading stands for it
MIN_COURSE_SPEED = 0.5


def cot_items(state: Any, options: Any) -> dict[int, Any]:
    """The ST 0601 items a CoT event needs, and only those, from DLI telemetry ``state``:
    position 13-15, heading 5, pitch / roll 6-7 (or 90-91), ground speed 56, call sign 59 /
    tail number 4, sensor 16-20, a reported image centre 23-25 and range 21; converted as
    :func:`gateway.klv.dli_mapping.items_from_state` converts them (same rules, same stale
    filter, same altitude reference), without the other ~40 items of the KLV mapping. The
    frame geometry is then :func:`gateway.klv.dli_mapping.complete_geometry`'s."""
    from gateway.klv.dli_mapping import (
        AIR_GROUND,
        EO_IR,
        ERROR,
        INERTIAL,
        VEHICLE_CONFIG,
        VEHICLE_ID,
        sensor_msl,
    )

    msgs = state.messages
    if options.max_age_s is not None:
        ages, lim = state.ages, options.max_age_s
        msgs = {
            t: m
            for t, m in msgs.items()
            if t in (VEHICLE_ID, VEHICLE_CONFIG) or ages.get(t, 0.0) <= lim
        }
    ins = msgs.get(INERTIAL, {})
    air = msgs.get(AIR_GROUND, {})
    vid = msgs.get(VEHICLE_ID, {})
    eo = msgs.get(EO_IR, {})
    deg = math.degrees
    out: dict[int, Any] = {}
    if vid.get("tail_number"):
        out[4] = vid["tail_number"]
    if vid.get("atc_call_sign"):
        out[59] = vid["atc_call_sign"]
    if ins.get("latitude") is not None:
        out[13] = deg(ins["latitude"])
    if ins.get("longitude") is not None:
        out[14] = (deg(ins["longitude"]) + 180.0) % 360.0 - 180.0
    alt = ins.get("altitude")
    if alt is not None:
        msl = sensor_msl(
            alt, ins.get("altitude_type"), air, out.get(13, 0.0), out.get(14, 0.0), options
        )
        if msl is not None:
            out[15] = msl
    if ins.get("psi") is not None:
        out[5] = deg(ins["psi"]) % 360.0
    for tag, full, key, lim in ((6, 90, "theta", 20.0), (7, 91, "phi", 50.0)):
        if ins.get(key) is not None:
            v = deg(ins[key])
            if -lim <= v <= lim:
                out[tag] = v
            else:
                out[tag] = ERROR
                out[full] = v
    # the ground velocity: #3009 U/V_Ground (seed L7687-7706), else #4000's inertial U/V_Speed
    # (seed L7759-7763), both along true north / east; its speed is tag 56 (from #3009, as the
    # KLV mapping has it) or SOG, its direction the course over ground (not the heading: they
    # differ by the drift in a cross wind)
    speed_key, ug, vg = 56, air.get("u_ground"), air.get("v_ground")
    if ug is None or vg is None:
        speed_key, ug, vg = SOG, ins.get("u_speed"), ins.get("v_speed")
    if ug is not None and vg is not None:
        out[speed_key] = speed = math.hypot(ug, vg)
        if speed >= MIN_COURSE_SPEED:
            out[COG] = deg(math.atan2(vg, ug)) % 360.0
    for tag, key, wrap in (
        (16, "actual_horizontal_field_of_view", False),
        (17, "actual_vertical_field_of_view", False),
        (18, "actual_centreline_azimuth_angle", True),
        (19, "actual_centreline_elevation_angle", False),
        (20, "actual_sensor_rotation_angle", True),
    ):
        if eo.get(key) is not None:
            out[tag] = deg(eo[key]) % 360.0 if wrap else deg(eo[key])
    if options.use_reported_image_position and eo.get("image_position") == 1:
        if eo.get("latitude_of_image_centre") is not None:
            out[23] = deg(eo["latitude_of_image_centre"])
        if eo.get("longitude_of_image_centre") is not None:
            out[24] = (deg(eo["longitude_of_image_centre"]) + 180.0) % 360.0 - 180.0
        if eo.get("altitude") is not None:
            out[25] = eo["altitude"]
    rr = eo.get("reported_range")
    if options.use_reported_range and rr:
        out[21] = float(rr)
    return out


def vehicle_events(
    items: dict[int, Any],
    *,
    uid: str,
    callsign: str | None,
    when: datetime,
    video_url: str | None = None,
    marking: str | None = None,
    level: int = 0,
    geoid_offset_m: float = 0.0,
    spi_geoid_offset_m: float | None = None,
    stale_s: float = 10.0,
) -> list[cot.CotEvent]:
    """The vehicle, SPI and footprint events of one set of ST 0601 items (13-15 position,
    5 heading, 56 ground speed, 18-19 sensor angles, 16-17 FOV, 21 slant range, 23-25 frame
    centre, 26-33 / 82-89 corners). Empty when the items hold no position.

    ``geoid_offset_m`` is N at the vehicle, ``spi_geoid_offset_m`` N at the frame centre (the
    SPI's MSL height 25 becomes HAE there; the vehicle's N when not given)."""
    if items.get(13) is None or items.get(14) is None:
        return []
    name = callsign or items.get(59) or items.get(4) or uid
    lat, lon = float(items[13]), float(items[14])
    msl = items.get(15)
    hae = float(msl) + geoid_offset_m if isinstance(msl, (int, float)) else None
    heading = items.get(5)
    course = items.get(COG, heading)
    speed = items.get(56, items.get(SOG))
    az_rel = items.get(18)
    az = (float(heading or 0.0) + float(az_rel)) % 360.0 if az_rel is not None else None
    out = [
        cot.vehicle_event(
            uid=uid,
            callsign=str(name),
            lat=lat,
            lon=lon,
            hae=hae,
            time=when,
            course_deg=float(course) if course is not None else None,
            speed_mps=float(speed) if speed is not None else None,
            alt_msl_m=float(msl) if isinstance(msl, (int, float)) else None,
            sensor_azimuth_deg=az,
            sensor_elevation_deg=_f(items.get(19)),
            sensor_hfov_deg=_f(items.get(16)),
            sensor_vfov_deg=_f(items.get(17)),
            sensor_range_m=_f(items.get(21)),
            sensor_roll_deg=_f(items.get(20)),
            video_url=video_url,
            marking=marking,
            level=level,
            stale_s=stale_s,
        )
    ]
    if items.get(23) is not None and items.get(24) is not None:
        ch = _f(items.get(25))
        out.append(
            cot.spi_event(
                vehicle_uid=uid,
                callsign=str(name),
                lat=float(items[23]),
                lon=float(items[24]),
                hae=(
                    ch + (geoid_offset_m if spi_geoid_offset_m is None else spi_geoid_offset_m)
                    if ch is not None
                    else None
                ),
                time=when,
                marking=marking,
                level=level,
                stale_s=stale_s,
            )
        )
        corners = _corners(items)
        if corners:
            out.append(
                cot.footprint_event(
                    vehicle_uid=uid,
                    callsign=str(name),
                    corners=corners,
                    time=when,
                    marking=marking,
                    level=level,
                    stale_s=stale_s,
                )
            )
    return out


def _f(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(float(v)) else None


def _corners(items: dict[int, Any]) -> list[tuple[float, float]] | None:
    if all(isinstance(items.get(t), (int, float)) for t in range(82, 90)):
        return [(float(items[82 + 2 * i]), float(items[83 + 2 * i])) for i in range(4)]
    if all(isinstance(items.get(t), (int, float)) for t in range(26, 34)):
        clat, clon = float(items[23]), float(items[24])
        return [
            (clat + float(items[26 + 2 * i]), clon + float(items[27 + 2 * i])) for i in range(4)
        ]
    return None


def plan_route_event(
    plan: Any, plan_id: int, classification: Classification, when: datetime
) -> cot.CotEvent | None:
    """The planned route(s) of ``plan`` as one ``b-m-r`` route (waypoints in order)."""
    wps = plan.waypoints()
    if not wps:
        return None
    return cot.route_event(
        uid=f"gateway.plan.{plan_id}.route",
        name=plan.name or f"plan {plan_id}",
        waypoints=[(w.position.lat, w.position.lon, float(w.altitude_m)) for w in wps],
        time=when,
        marking=marking_text(classification),
        level=int(classification.level),
    )


def airspace_events(
    spaces: list[Any], classification: Classification, when: datetime
) -> list[cot.CotEvent]:
    """The airspaces active at ``when`` as CoT shapes (their outline, as the store draws it)."""
    from gateway.model.airspace import Circle
    from gateway.planning.periods import active_spans
    from gateway.store.convert import geometry_geojson

    out = []
    for a in spaces:
        spans, _ = active_spans(a, when, when)
        if not spans:
            continue
        lower = _limit(a.lower)
        upper = _limit(a.upper)
        uid = f"gateway.airspace.{a.name}"
        g = a.geometry
        if isinstance(g, Circle):
            out.append(
                cot.airspace_event(
                    uid=uid,
                    name=a.name,
                    outline=None,
                    circle=(g.centre.lat, g.centre.lon, g.radius_m),
                    time=when,
                    lower=lower,
                    upper=upper,
                    acm_type=a.acm_type,
                    marking=marking_text(classification),
                    level=int(classification.level),
                )
            )
            continue
        gj = geometry_geojson(g)
        ring = _outline(gj)
        if not ring:
            continue
        out.append(
            cot.airspace_event(
                uid=uid,
                name=a.name,
                outline=ring,
                time=when,
                lower=lower,
                upper=upper,
                acm_type=a.acm_type,
                marking=marking_text(classification),
                level=int(classification.level),
            )
        )
    return out


def _limit(v: Any) -> str | None:
    if v is None:
        return None
    parts = [str(getattr(v, a)) for a in ("value", "unit", "reference") if getattr(v, a, None)]
    return " ".join(parts) if parts else str(v)


def _outline(gj: dict[str, Any] | None) -> list[tuple[float, float]] | None:
    if not gj:
        return None
    c = gj.get("coordinates")
    t = gj.get("type")
    if t == "Polygon" and c:
        return [(p[1], p[0]) for p in c[0]]
    if t == "LineString" and c:
        return [(p[1], p[0]) for p in c]
    if t == "MultiPolygon" and c:
        return [(p[1], p[0]) for p in c[0][0]]
    return None


def tak_items(state: Any, options: Any) -> dict[int, Any]:
    """:func:`cot_items` completed with the KLV path's frame geometry (without the ground
    range, tag 57, which CoT does not draw)."""
    from gateway.klv.dli_mapping import complete_geometry

    return complete_geometry(cot_items(state, options), options, ground_range=False)


def observe_items(tevents: Any, items: dict[int, Any], when: datetime) -> int:
    """Hand the vehicle's position (ST 0601 items 13-15), course (COG, else the heading 5),
    speed (56, else SOG) and the SPI (23-25) to a :class:`gateway.app.events.TelemetryEvents`, which writes what is due."""
    if items.get(13) is None or items.get(14) is None:
        return 0
    spi = None
    if items.get(23) is not None and items.get(24) is not None:
        spi = (float(items[23]), float(items[24]), _f(items.get(25)))
    return int(
        tevents.observe(
            lat=float(items[13]),
            lon=float(items[14]),
            alt_m=_f(items.get(15)),
            alt_ref="MSL",
            course_deg=_f(items.get(COG, items.get(5))),
            speed_mps=_f(items.get(56, items.get(SOG))),
            spi=spi,
            at=when,
        )
    )


class TelemetryEventPump:
    """``vehicle.position`` / ``sensor.spi`` feed events from a live telemetry series that
    something else reads (``gateway klv live``): a thread of its own looks at the newest state
    every ``tevents.min_interval_s`` and, when it is new, maps it as the TAK output does
    (:func:`cot_items` and the KLV path's frame geometry) and hands it to ``tevents``. The
    reader's own work is not touched."""

    def __init__(self, series: Any, tevents: Any, options: Any = None) -> None:
        from gateway.klv.dli_mapping import MappingOptions

        self.series = series
        self.tevents = tevents
        self.options = options or MappingOptions()
        self._stop = threading.Event()
        self._version = -1
        self.errors: list[str] = []
        self._thread = threading.Thread(target=self._run, name="telemetry-events", daemon=True)

    def start(self) -> TelemetryEventPump:
        self._thread.start()
        return self

    def poll(self) -> int:
        """Map and hand over the newest state if it is new; the number of events written."""
        if not len(self.series):
            return 0
        version = self.series.version
        if version == self._version:
            return 0
        self._version = version
        state = self.series.latest()
        items = tak_items(state, self.options)
        return observe_items(self.tevents, items, datetime.fromtimestamp(state.time, UTC))

    def _poll_kept(self) -> None:
        """:meth:`poll`, with a database failure recorded in ``errors`` (the video goes on)."""
        from sqlalchemy.exc import SQLAlchemyError

        try:
            self.poll()
        except SQLAlchemyError as exc:
            msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
            if msg not in self.errors:
                self.errors.append(msg)

    def _run(self) -> None:
        period = max(0.05, float(self.tevents.min_interval_s))
        while not self._stop.wait(period):
            self._poll_kept()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self._poll_kept()  # the last state


@dataclass
class TakSettings:
    """What one TAK output is: where its telemetry comes from and its CoT goes, what it adds
    (video link, plan route, airspaces) and the highest marking it may carry. The command line
    (``gateway tak``) and the service's ``tak`` job both build their output from one of these
    with :func:`build_output`."""

    telemetry: str
    to: list[str]
    uid: str = "gateway.uav.1"
    callsign: str | None = None
    video_url: str | None = None
    plan_id: int | None = None
    airspaces: bool = False
    classification: Classification | None = None
    max_level: Level = Level.UNCLASSIFIED
    rate_hz: float = 1.0
    shapes_every_s: float = 30.0
    events_every_s: float = 0.0
    geoid_offset_m: float = 0.0
    terrain_m: float = 0.0
    certfile: str | None = None
    keyfile: str | None = None
    cafile: str | None = None


def shape_events(
    engine: Any, plan_id: int | None, airspaces: bool, when: datetime
) -> list[cot.CotEvent]:
    """The route of plan ``plan_id`` (its newest approved version; StoreError when there is
    none) and, with ``airspaces``, the active airspaces of the ACO in force, as CoT shapes."""
    shapes: list[cot.CotEvent] = []
    if plan_id is not None:
        from gateway.app import plans
        from gateway.app.events import classification_of_plan
        from gateway.store.base import StoreSession

        with StoreSession(engine) as s:
            plan = plans.get_approved_plan(s, plan_id)
            pc = classification_of_plan(s, plan)
        ev = plan_route_event(plan, plan_id, pc, when)
        if ev is not None:
            shapes.append(ev)
    if airspaces:
        shapes += airspace_events(*aco_in_force(engine), when)
    return shapes


def aco_in_force(engine: Any) -> tuple[list[Any], Classification]:
    """The airspaces in force and the highest marking of the ACO messages in force."""
    from sqlalchemy import select

    from gateway.model.classification import highest
    from gateway.store import CURRENT_STATUSES, list_airspaces
    from gateway.store.base import StoreSession
    from gateway.store.convert import classification_from_json
    from gateway.store.messages import MessageRow

    with StoreSession(engine) as s:
        spaces = list_airspaces(s)
        marks = []
        for cj, lv in s.execute(
            select(MessageRow.classification, MessageRow.classification_level).where(
                MessageRow.identifier == "ACO", MessageRow.status.in_(CURRENT_STATUSES)
            )
        ):
            c = classification_from_json(cj)
            if c is None and lv in Level.__members__:
                c = Classification(level=Level[lv])
            marks.append(c)
    return spaces, highest(*marks)


def build_output(settings: TakSettings, engine: Any = None) -> TakOutput:
    """The TAK output ``settings`` describe (``engine``: the mission database, needed for a
    plan, the airspaces or feed events)."""
    from gateway.errors import ValidationError
    from gateway.klv.dli_mapping import MappingOptions
    from gateway.tak.transport import parse_target

    if not settings.rate_hz > 0:
        raise ValidationError(
            "the rate must be positive", field="rate (--rate)", got=settings.rate_hz
        )
    shapes: list[cot.CotEvent] = []
    if settings.plan_id is not None or settings.airspaces:
        shapes = shape_events(engine, settings.plan_id, settings.airspaces, datetime.now(UTC))
    tevents = None
    if settings.events_every_s > 0:
        from gateway.app.events import TelemetryEvents

        tevents = TelemetryEvents(
            engine,
            vehicle=settings.callsign or settings.uid,
            min_interval_s=settings.events_every_s,
            classification=settings.classification,
        )
    senders = [
        CotSender(
            parse_target(u),
            certfile=settings.certfile,
            keyfile=settings.keyfile,
            cafile=settings.cafile,
        )
        for u in settings.to
    ]
    return TakOutput(
        settings.telemetry,
        senders,
        uid=settings.uid,
        callsign=settings.callsign,
        video_url=settings.video_url,
        classification=settings.classification,
        max_level=settings.max_level,
        rate_hz=settings.rate_hz,
        shapes=shapes,
        shapes_every_s=settings.shapes_every_s,
        telemetry_events=tevents,
        options=MappingOptions(
            terrain_m=settings.terrain_m,
            geoid_offset_m=settings.geoid_offset_m,
            classification=settings.classification,
        ),
    )


class TakOutput:
    """Reads live DLI telemetry and sends CoT to one or more senders (see the module
    docstring). ``run()`` works until ``duration`` or ``stop``."""

    def __init__(
        self,
        telemetry: str,
        senders: list[CotSender],
        *,
        uid: str = "gateway.uav.1",
        callsign: str | None = None,
        video_url: str | None = None,
        classification: Classification | None = None,
        max_level: Level = Level.UNCLASSIFIED,
        rate_hz: float = 1.0,
        shapes: list[cot.CotEvent] | None = None,
        shapes_every_s: float = 30.0,
        options: Any = None,
        stale_s: float | None = None,
        telemetry_events: Any = None,
    ) -> None:
        from gateway.klv.dli_mapping import MappingOptions
        from gateway.klv.telemetry import DliUdpListener

        self.listener = DliUdpListener(telemetry, clock="receipt")
        self.telemetry_port = self.listener.port
        self.telemetry_url = telemetry
        self.senders = senders
        self.uid = uid
        self.callsign = callsign
        self.video_url = video_url
        self.classification = classification
        self.max_level = max_level
        self.period = 1.0 / rate_hz
        self.shapes = shapes or []
        self.shapes_every_s = shapes_every_s
        opts = options or MappingOptions(classification=classification)
        if opts.geoid_offset_m is None:
            # the geoid model is loaded now, not at the first tick (a second or more), and
            # asked once per point of a tick
            opts.undulation(0.0, 0.0)
            opts = dataclasses.replace(opts, geoid=_MemoGeoid(opts.geoid))
        self.options = opts
        self._level = int(classification.level) if classification else 0
        self._marking = marking_text(classification)
        self.stale_s = stale_s if stale_s is not None else max(10.0, 5 * self.period)
        #: a :class:`gateway.app.events.TelemetryEvents` (vehicle.position / sensor.spi), or None
        self.telemetry_events = telemetry_events
        self._version = -1  # the telemetry series' version the events below were built at
        #: the time, items, events and their XML of that version
        self._events: tuple[datetime, dict[int, Any], list[tuple[cot.CotEvent, bytes]]] | None = (
            None
        )
        self.report = TakReport(
            telemetry, [f"{s.target.scheme}://{s.target.host}:{s.target.port}" for s in senders]
        )

    def send(self, ev: cot.CotEvent, data: bytes | None = None) -> bool:
        """Send ``ev`` (its XML ``data`` when already made) unless it is above ``max_level``."""
        if ev.level > int(self.max_level):
            self.report.withheld += 1
            return False
        if data is None:
            data = ev.xml()
        for s in self.senders:
            try:
                s.send(data)
            except OSError as exc:
                msg = f"{s.target.scheme}://{s.target.host}:{s.target.port}: {exc}"
                if msg not in self.report.errors:
                    self.report.errors.append(msg)
        self.report.sent += 1
        return True

    def tick(self) -> int:
        """Send the events of the newest telemetry; returns how many were sent. Nothing new
        since the last tick: the same events again (built once: the newest state has not
        changed, so neither have they)."""
        series = self.listener.series
        if not len(series):
            self.report.no_telemetry_ticks += 1
            return 0
        version = series.version  # read before the state: a sample added meanwhile is new
        if version != self._version or self._events is None:
            when, items, built = self._build(series.latest())
            self._events = when, items, [(ev, ev.xml()) for ev in built]
            self._version = version
        when, items, evs = self._events
        if not evs:
            self.report.no_telemetry_ticks += 1
        elif self.telemetry_events is not None:
            observe_items(self.telemetry_events, items, when)
        n = 0
        for ev, data in evs:
            if self.send(ev, data):
                n += 1
                if ev.type == cot.UAV_TYPE:
                    self.report.vehicle_events += 1
                elif ev.type == cot.SPI_TYPE:
                    self.report.spi_events += 1
                else:
                    self.report.footprint_events += 1
        return n

    def _build(self, state: Any) -> tuple[datetime, dict[int, Any], list[cot.CotEvent]]:
        """The time, the ST 0601 items (with the frame geometry) and the events of ``state``."""
        items = tak_items(state, self.options)
        lat, lon = items.get(13), items.get(14)
        # N (geoid undulation) at the vehicle: the mapping's constant or its geoid model
        n = (
            self.options.undulation(float(lat), float(lon))
            if lat is not None and lon is not None
            else 0.0
        )
        # and at the frame centre, where the SPI's MSL height (tag 25) is
        clat, clon = items.get(23), items.get(24)
        n_spi = (
            self.options.undulation(float(clat), float(clon))
            if clat is not None and clon is not None
            else n
        )
        when = datetime.fromtimestamp(state.time, UTC)
        evs = vehicle_events(
            items,
            uid=self.uid,
            callsign=self.callsign,
            when=when,
            video_url=self.video_url,
            marking=self._marking,
            level=self._level,
            geoid_offset_m=n,
            spi_geoid_offset_m=n_spi,
            stale_s=self.stale_s,
        )
        return when, items, evs

    def send_shapes(self) -> None:
        for ev in self.shapes:
            if self.send(ev):
                self.report.shape_events += 1

    def run(
        self, *, duration: float | None = None, stop: threading.Event | None = None
    ) -> TakReport:
        """Work until ``duration`` s have passed or ``stop`` is set (see :func:`run_outputs`)."""
        return run_outputs([self], duration=duration, stop=stop)[0]


def run_outputs(
    outputs: list[TakOutput],
    *,
    duration: float | None = None,
    stop: threading.Event | None = None,
) -> list[TakReport]:
    """Run TAK outputs (one per vehicle) on the calling thread: one more thread takes the
    telemetry of all their listeners (:class:`gateway.klv.telemetry.ListenerGroup`), and this
    one ticks every output at its rate and sends its shapes when they are due, sleeping until
    the next thing to do (a ``stop`` ends the sleep at once). Two threads for N vehicles
    instead of 2 N: fewer wake-ups (the datagrams that come together are taken in one), no
    N-way contention for the interpreter, and the N ticks of a period run back to back. Each
    report's ``cpu_s`` is the process's CPU time over the run (all outputs together)."""
    from gateway.klv.telemetry import ListenerGroup

    group = ListenerGroup([o.listener for o in outputs]).start()
    t0 = time.monotonic()
    c0 = time.process_time()
    next_tick = [t0] * len(outputs)
    next_shapes = [t0] * len(outputs)
    why = ""
    try:
        while True:
            now = time.monotonic()
            if duration is not None and now - t0 >= duration:
                why = "duration"
                break
            if stop is not None and stop.is_set():
                why = "stop"
                break
            for i, o in enumerate(outputs):
                if o.shapes and now >= next_shapes[i]:
                    o.send_shapes()
                    next_shapes[i] = now + o.shapes_every_s
                if now >= next_tick[i]:
                    o.tick()
                    next_tick[i] += o.period
                    if next_tick[i] < now:
                        next_tick[i] = now + o.period
            until = min(next_tick)
            for i, o in enumerate(outputs):
                if o.shapes:
                    until = min(until, next_shapes[i])
            if duration is not None:
                until = min(until, t0 + duration)
            wait = until - time.monotonic()
            if wait > 0:
                if stop is not None:
                    stop.wait(wait)
                else:
                    time.sleep(wait)
    finally:
        group.stop()
        for o in outputs:
            o.listener.stop()
            for s in o.senders:
                s.close()
    wall = round(time.monotonic() - t0, 3)
    cpu = round(time.process_time() - c0, 3)
    for o in outputs:
        o.report.stopped_by = why
        o.report.wall_s = wall
        o.report.cpu_s = cpu
    return [o.report for o in outputs]
