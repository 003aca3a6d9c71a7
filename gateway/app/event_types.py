"""The types of the event feed: each type's name (``plan.approved``; the CloudEvents ``type``
is ``gateway.plan.approved``), the JSON Schema of its data and what it means.

A module of its own, without the outbox and its ORM session hooks
(:mod:`gateway.app.events`): ``gateway events list --type T`` checks the types it is given
without loading the ORM (start-up time, issue 12 §6).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

TYPE_PREFIX = "gateway."

_INT = {"type": "integer"}
_STR = {"type": "string"}
_OSTR = {"type": ["string", "null"]}
_OINT = {"type": ["integer", "null"]}
_NUM = {"type": "number"}
_ONUM = {"type": ["number", "null"]}


def _obj(required: dict[str, Any], optional: dict[str, Any] | None = None) -> dict[str, Any]:
    props = {**required, **(optional or {})}
    return {
        "type": "object",
        "properties": props,
        "required": sorted(required),
        "additionalProperties": False,
    }


_MESSAGE = _obj(
    {"message_id": _INT, "identifier": _OSTR, "originator": _OSTR, "serial": _OSTR},
    {
        "qualifier": _OSTR,
        "affected_message_id": _OINT,
        "missions": _INT,
        "airspaces": _INT,
        "source": _OSTR,
        "sha256": _OSTR,
    },
)
_REJECTED = _obj(
    {"rejection_id": _INT, "identifier": _OSTR, "originator": _OSTR, "errors": _INT},
    {"first_error": _OSTR, "source": _OSTR, "sha256": _OSTR},
)
_AIRSPACE = _obj(
    {"name": _STR, "acm_type": _STR, "message_id": _INT},
    {"usages": {"type": "array", "items": _STR}, "lower": _OSTR, "upper": _OSTR},
)
_PLAN = _obj(
    {"plan_id": _INT, "version": _INT, "status": _STR, "content_sha256": _STR},
    {"by": _OSTR, "reason": _OSTR, "source_format": _OSTR, "name": _OSTR},
)
_JOB = _obj(
    {"job_id": _INT, "kind": _STR, "state": _STR},
    {
        "progress": _ONUM,
        "note": _OSTR,
        "plan_id": _OINT,
        "owner": _OSTR,
        "error": _OSTR,
    },
)
_POSITION = _obj(
    {"vehicle": _STR, "lat": _NUM, "lon": _NUM},
    {
        "alt_m": _ONUM,
        "alt_ref": _OSTR,
        "course_deg": _ONUM,
        "speed_mps": _ONUM,
        "at": _OSTR,
    },
)
_SPI = _obj(
    {"vehicle": _STR, "lat": _NUM, "lon": _NUM},
    {"alt_m": _ONUM, "range_m": _ONUM, "at": _OSTR},
)


@dataclass(frozen=True, slots=True)
class EventType:
    name: str  # plan.approved
    schema: dict[str, Any]
    description: str

    @property
    def ce_type(self) -> str:
        return TYPE_PREFIX + self.name


TYPES: dict[str, EventType] = {
    t.name: t
    for t in (
        EventType("message.stored", _MESSAGE, "an ADatP-3 message was stored"),
        EventType("message.amended", _MESSAGE, "a message amended or corrected an earlier one"),
        EventType("message.cancelled", _MESSAGE, "a message cancelled an earlier one"),
        EventType("message.rejected", _REJECTED, "a received message was not taken"),
        EventType("airspace.added", _AIRSPACE, "an ACO added an airspace"),
        EventType("airspace.changed", _AIRSPACE, "an ACO changed an airspace"),
        EventType("airspace.deleted", _AIRSPACE, "an ACO deleted an airspace"),
        EventType("plan.version.created", _PLAN, "a draft plan version was stored"),
        EventType("plan.submitted", _PLAN, "a plan version was submitted for approval"),
        EventType("plan.approved", _PLAN, "a plan version was approved"),
        EventType("plan.rejected", _PLAN, "a plan version was rejected"),
        EventType("upload.started", _JOB, "a DLI mission upload was queued"),
        EventType("upload.progress", _JOB, "a DLI mission upload progressed (rate-limited)"),
        EventType("upload.verified", _JOB, "a DLI mission upload finished and was read back"),
        EventType("upload.failed", _JOB, "a DLI mission upload failed or was cancelled"),
        EventType("video.job", _JOB, "a video job (klv-insert, publish) changed state"),
        EventType("vehicle.position", _POSITION, "the vehicle's position from DLI telemetry"),
        EventType("sensor.spi", _SPI, "the sensor point of interest from DLI telemetry"),
    )
}


def short_type(t: str) -> str:
    """``plan.approved`` for ``gateway.plan.approved`` or ``plan.approved``."""
    return t[len(TYPE_PREFIX) :] if t.startswith(TYPE_PREFIX) else t
