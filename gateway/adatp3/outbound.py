"""Messages a UCS sends back: MISREP for a mission, ACMREQ for an airspace, SYS.RRM/RESPONSE.

STANAG 4586 Ed. 3 names them (seed L17618-L17623: "The CUCS shall be capable of processing the
ADatP-3 message F031, Mission Report (MISREP) ... the MISREP shall include an AMPN message set to
report data not included in the standard MISREP message sets"; F012 ACMREQ, seed L17453 and
L18456; SYS.RRM "used to transmit a reply to a received message", seed L18417; F043 RESPONSE,
seed L18474) but not their set layouts, and no NATO text of them is public (notes/adatp3.md §4).

Set order follows the USMTF catalogue (notes/adatp3_data/usmtf_message_sets.csv); field layouts
inside the sets are [INF] choices documented in docs/adatp3_semantics.md ("Outbound"):

* MISREP: EXER, OPER, MSGID, AMPN(classification), REF(the ATO), ATOID, MISNINFO, MSNDTAIL per
  aircraft group, MSNLOC per mission location, TGTPOS per target, RESULT,
  GENTEXT/MISSION RESULTS, GENTEXT/WEATHER, GENTEXT/ISR, AMPN (remarks) - the USMTF positions
  1, 2, 3, 4, 5, 6, 8, 11, 12, 13, 20, 22, 26 in that order.
* ACMREQ: EXER, OPER, MSGID, AMPN, REF, ACMSTAT, ACMID, GEODATUM, shape, EFFLEVEL, APERIOD*,
  CNTRLPT*, GENTEXT/PURPOSE - the USMTF ACMREQ order with the Build 11 / ICC set names the ACO
  uses (ACMSTAT/ACMID/APERIOD rather than CMSTAT/CMID/PERIOD; ``generation="usmtf"`` writes the
  newer names).
* SYS.RRM and RESPONSE: EXER, OPER, MSGID, REF(the received message), REPLY/<code>,
  GENTEXT/PERTINENT REMARKS. Reply codes ACK COM NON EMD VER WIL (USMTF distA 1046/1).

Every message built here passes ``parse(format_message(msg), strict=True)`` and the strict
validation of ``gateway.adatp3.validate`` (tests/adatp3/test_outbound.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from datetime import UTC, datetime

from gateway.errors import EncodeError
from gateway.model import (
    Airspace,
    Circle,
    Classification,
    MessageHeader,
    Mission,
    MissionLocation,
    Orbit,
    Polygon,
    Shape,
    TimeWindow,
    VerticalLimit,
)
from gateway.model.geo import AltitudeReference, LengthUnit

from . import fields as F
from ._syntax import Message, Set
from .aco import airspace_sets, period_sets_of
from .encode import fld, free, linear, ref_set

REPLY_CODES = ("ACK", "COM", "NON", "EMD", "VER", "WIL")
RESULT_CODES = ("SUCCESSFUL", "PARTIAL", "UNSUCCESSFUL", "CANCELLED", "NOT FLOWN")
MONTH = F.MONTHS


def _head(
    identifier: str,
    originator: str,
    serial: str | int,
    month: str | None,
    *,
    exercise: str | None,
    operation: str | None,
    classification: Classification | str | None,
    when: datetime | None,
) -> list[Set]:
    if month is None:
        month = MONTH[(when or datetime.now(UTC)).month - 1]
    sets: list[Set] = []
    if exercise:
        sets.append(linear("EXER", [fld(exercise)]))
    if operation:
        sets.append(linear("OPER", [fld(operation)]))
    sets.append(linear("MSGID", [fld(identifier), fld(originator), fld(str(serial)), fld(month)]))
    marking = (
        classification.marking if isinstance(classification, Classification) else classification
    )
    if marking:
        sets.append(free("AMPN", f"CLASSIFICATION:{marking}"))
    return sets


def _ref_to(h: MessageHeader, letter: str = "A", dtg: str | None = None) -> Set:
    from gateway.model import MessageReference

    return ref_set(
        MessageReference(
            serial_letter=letter,
            message_type=h.identifier,
            originator=h.originator,
            # the referenced message's own DTG when the caller knows it (envelope); else its
            # ASOF or period start, which identify the ATO/ACO day [INF]
            dtg=dtg or _ref_dtg(h),
            serial=h.serial,
        )
    )


def _ref_dtg(h: MessageHeader) -> str | None:
    t = h.as_of or h.period_start
    return F.format_dtg(t) if t is not None else None


def _dtg(t: datetime | None) -> str | None:
    return None if t is None else F.format_dtg(t, form="DDHHMMZMONYYYY")


def misrep(
    mission: Mission,
    *,
    originator: str,
    serial: str | int,
    month: str | None = None,
    result: str = "SUCCESSFUL",
    results: str | None = None,
    flown: bool = True,
    weather: str | None = None,
    isr: str | None = None,
    remarks: Sequence[str] = (),
    ato: MessageHeader | None = None,
    classification: Classification | str | None = None,
    exercise: str | None = None,
    operation: str | None = None,
    when: datetime | None = None,
) -> Message:
    """A MISREP (F031) reporting ``mission``.

    ``ato`` is the header of the ATO that tasked the mission (REF and ATOID point to it);
    ``result`` a RESULT code (:data:`RESULT_CODES`), ``results``/``weather``/``isr`` the texts of
    the GENTEXT sections and ``remarks`` AMPN texts (the seed's "AMPN message set to report data
    not included in the standard MISREP message sets"). ``classification`` defaults to the
    mission's."""
    if result not in RESULT_CODES:
        raise EncodeError(f"unknown MISREP result {result!r}", set_id="RESULT", rule="ADATP3-OUT-RESULT",
                          expected="/".join(RESULT_CODES), got=result)  # fmt: skip
    cls = classification if classification is not None else mission.classification
    if ato is not None:
        cls = cls if cls is not None else ato.classification
        exercise = exercise or ato.exercise
        operation = operation or ato.operation
    sets = _head("MISREP", originator, serial, month, exercise=exercise, operation=operation,
                 classification=cls, when=when)  # fmt: skip
    if ato is not None:
        sets.append(_ref_to(ato))
        sets.append(linear("ATOID", [fld(ato.originator), fld(ato.serial)]))
    sets.append(
        linear(
            "MISNINFO",
            [
                fld(mission.mission_number),
                fld(mission.amc_mission_number),
                fld(mission.package_id),
                fld(mission.primary_mission_type),
                fld("YES" if flown else "NO"),
            ],
        )
    )
    for ac in mission.aircraft:
        sets.append(
            linear(
                "MSNDTAIL",
                [
                    fld(ac.count),
                    fld(ac.type, ac.type_descriptor or "ACTYP"),
                    fld(F.format_callsign(ac.callsign) if ac.callsign else None),
                ],
            )
        )
    for loc in mission.locations:
        flds = [fld(_dtg(loc.start)), fld(_dtg(loc.stop)), fld(loc.name)]
        for p in loc.points:
            d, v = F.format_position(p)
            flds.append(fld(v, d))
        sets.append(linear("MSNLOC", flds))
    for t in mission.targets:
        dm = None
        if t.dmpi is not None:
            d, v = F.format_position(t.dmpi, descriptor="DMPIS")
            dm = fld(v, d)
        sets.append(
            linear("TGTPOS", [fld(t.id), fld(t.name), dm or fld(), fld(_dtg(t.tot), "TOT")])
        )
    sets.append(linear("RESULT", [fld(result)]))
    if results:
        sets.append(free("GENTEXT", results, "MISSION RESULTS"))
    if weather:
        sets.append(free("GENTEXT", weather, "WEATHER"))
    if isr:
        sets.append(free("GENTEXT", isr, "ISR"))
    for r in remarks:
        sets.append(free("AMPN", r))
    return Message(sets=sets)


def roz_around(
    location: MissionLocation,
    *,
    name: str,
    margin_m: float = 2 * 1852.0,
    vertical_margin_ft: float = 1000.0,
    usages: Sequence[str] = ("UAV",),
    acm_type: str = "ROZ",
) -> Airspace:
    """A ROZ that contains a planned AMSNLOC: an AORBIT over a two-point orbit (width twice
    the orbit radius plus ``margin_m``), a CIRCLE around a one-point location (its radius plus
    the margin), a POLYGON over an area; from the altitude minus/plus ``vertical_margin_ft``
    (MSL), active from the location's start to its stop."""
    pts = location.points
    radius = location.radius_m or 0.0
    if len(pts) == 2:
        geom: Orbit | Circle | Polygon = Orbit(
            start=pts[0], end=pts[1], width_m=2 * (radius + margin_m), alignment="C"
        )
        shape = Shape.ORBIT
    elif len(pts) == 1:
        geom = Circle(centre=pts[0], radius_m=radius + margin_m)
        shape = Shape.CIRCLE
    elif len(pts) >= 3:
        geom = Polygon(points=list(pts))
        shape = Shape.POLYGON
    else:
        raise EncodeError(
            f"mission location {location.name!r} has no points", rule="ADATP3-OUT-ROZ"
        )
    lower = upper = None
    if location.altitude_ft is not None:
        lo_ft = max(0.0, location.altitude_ft - vertical_margin_ft)
        hi_ft = (location.upper_altitude_ft or location.altitude_ft) + vertical_margin_ft
        # relative altitudes are written in hundreds of feet: round outwards
        lower = VerticalLimit(
            value=math.floor(lo_ft / 100) * 100.0,
            unit=LengthUnit.FT,
            reference=AltitudeReference.MSL,
        )
        upper = VerticalLimit(
            value=math.ceil(hi_ft / 100) * 100.0,
            unit=LengthUnit.FT,
            reference=AltitudeReference.MSL,
        )
        if lower.value == 0.0:
            lower = VerticalLimit.surface()
    periods = []
    if location.start is not None:
        periods.append(TimeWindow(start=location.start, end=location.stop))
    return Airspace(
        name=name,
        acm_type=acm_type,
        usages=list(usages),
        shape=shape,
        geometry=geom,
        lower=lower,
        upper=upper,
        periods=periods,
        datum="W84",
    )


def acmreq(
    airspace: Airspace,
    *,
    originator: str,
    serial: str | int,
    month: str | None = None,
    status: str = "ADD",
    purpose: str | None = None,
    reference: MessageHeader | None = None,
    classification: Classification | str | None = None,
    exercise: str | None = None,
    operation: str | None = None,
    generation: str = "build11",
    when: datetime | None = None,
) -> Message:
    """An ACMREQ (F012) asking for ``airspace`` in a future ACO (e.g. :func:`roz_around` a
    planned orbit). ``status`` is ADD, CHANGE or DELETE; ``reference`` the ACO or ATO it refers
    to; ``generation`` ``build11`` (ACMSTAT/ACMID/APERIOD) or ``usmtf`` (CMSTAT/CMID/PERIOD)."""
    if status not in ("ADD", "CHANGE", "DELETE"):
        raise EncodeError(
            f"unknown ACM status {status!r}", set_id="ACMSTAT", rule="ADATP3-OUT-STATUS", got=status
        )
    if (
        airspace.lower is None
        or airspace.upper is None
        or airspace.geometry is None
        or not airspace.periods
    ):
        raise EncodeError(
            f"airspace {airspace.name!r} needs geometry, vertical limits and a period for an ACMREQ",
            set_id="ACMID",
            rule="ADATP3-OUT-ACMREQ",
        )
    new = generation == "usmtf"
    sets = _head("ACMREQ", originator, serial, month, exercise=exercise, operation=operation,
                 classification=classification, when=when)  # fmt: skip
    if reference is not None:
        sets.append(_ref_to(reference))
    sets.append(linear("CMSTAT" if new else "ACMSTAT", [fld(status)]))
    ref_t = None  # an ACMREQ has no message period: every DTG is written in full
    body = airspace_sets(_without_raw(airspace), ref_t)
    if new:
        periods = iter(airspace.periods)
        body = [
            period_sets_of(next(periods), ref_t, "PERIOD") if s.set_id == "APERIOD" else s
            for s in body
        ]
        for s in body:
            if s.set_id == "ACMID":
                s.set_id = "CMID"
    sets.extend(body)
    if purpose:
        sets.append(free("GENTEXT", purpose, "PURPOSE"))
    return Message(sets=sets)


def _without_raw(a: Airspace) -> Airspace:
    from dataclasses import replace

    return replace(a, raw_sets=[], remarks=[], status=None)


def reply(
    received: MessageHeader,
    *,
    originator: str,
    serial: str | int,
    kind: str = "SYS.RRM",
    code: str = "ACK",
    remarks: str | None = None,
    month: str | None = None,
    received_dtg: str | None = None,
    classification: Classification | str | None = None,
    when: datetime | None = None,
) -> Message:
    """The reply to a received message that asks for one (AKNLDG/YES): ``SYS.RRM`` (A072,
    seed L18417) or ``RESPONSE`` (F043). ``code`` is a USMTF message reply code
    (:data:`REPLY_CODES`: ACK acknowledge, WIL will comply, ...). The exercise/operation
    of the received message is repeated."""
    if kind not in ("SYS.RRM", "RESPONSE"):
        raise EncodeError(
            f"reply kind {kind!r} is not SYS.RRM or RESPONSE", rule="ADATP3-OUT-REPLY", got=kind
        )
    if code not in REPLY_CODES:
        raise EncodeError(f"unknown reply code {code!r}", set_id="REPLY", rule="ADATP3-OUT-REPLY",
                          expected="/".join(REPLY_CODES), got=code)  # fmt: skip
    cls = classification if classification is not None else received.classification
    sets = _head(kind, originator, serial, month, exercise=received.exercise, operation=received.operation,
                 classification=cls, when=when)  # fmt: skip
    sets.append(_ref_to(received, dtg=received_dtg))
    sets.append(linear("REPLY", [fld(code)]))
    if remarks:
        sets.append(free("GENTEXT", remarks, "PERTINENT REMARKS"))
    return Message(sets=sets)


def validate_strict(msg: Message) -> list[object]:
    """Run the catalogue's strict validation (``gateway.adatp3.validate``) on ``msg`` when that
    module is present; its errors propagate. Returns what it reports (empty when it is absent)."""
    try:
        from . import validate as _v  # type: ignore[attr-defined]
    except ImportError:
        return []
    fn = getattr(_v, "validate", None)
    if fn is None:
        return []
    import inspect

    params = inspect.signature(fn).parameters
    out = fn(msg, strict=True) if "strict" in params else fn(msg)
    return list(out) if isinstance(out, list | tuple) else []


def needs_reply(header: MessageHeader) -> bool:
    """True when the received message asks for an operator acknowledgement (AKNLDG/YES)."""
    return header.acknowledge


__all__ = [
    "REPLY_CODES",
    "RESULT_CODES",
    "acmreq",
    "misrep",
    "needs_reply",
    "reply",
    "roz_around",
    "validate_strict",
]
