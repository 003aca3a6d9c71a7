"""Classification-aware dissemination of products (plans and their exports, video).

* A stored item keeps the classification of its source: a message row its ADatP-3 marking, a
  plan version its CRD ACTM metadata (and, for a plan drafted from an ATO mission, that
  mission's and message's marking).
* A derived product carries the highest classification of its sources
  (:func:`gateway.model.highest`) and marks it in its own format: CRD in its ACTM metadata
  (written by the CRD writer), GeoJSON as a top-level ``classification`` member, KML as a
  leading XML comment and a document ``<Snippet>``, PNG as ``tEXt`` chunks; over HTTP also the
  ``X-Classification`` header.
* A consumer is registered with a clearance level and releasability (nations or
  organisations). A product goes to it only when the clearance is at or above the product's
  level and, when the product is releasable to a limited set, the consumer belongs to that set.
  A refusal raises :class:`DisseminationRefused` and is audited (``outcome=refused``).
"""

from __future__ import annotations

import re
import struct
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from gateway.app import audit, plans
from gateway.app.users import get_consumer
from gateway.errors import ValidationError
from gateway.model import MissionPlan
from gateway.model.classification import Classification, Level, highest
from gateway.store.convert import classification_from_json
from gateway.store.messages import MessageRow

CONTENT_TYPES = {
    "crd": "application/xml",
    "kml": "application/vnd.google-earth.kml+xml",
    "geojson": "application/geo+json",
    "png": "image/png",
}


class DisseminationRefused(ValidationError):
    """A product may not go to a consumer cleared below it."""


def banner(c: Classification) -> str:
    """``SECRET//REL TO GBR, USA`` style one-line marking."""
    text = c.level.name.replace("_", " ")
    if c.releasable_to:
        text += "//REL TO " + ", ".join(c.releasable_to)
    for cv in c.caveats:
        text += f"//{cv}"
    return text


def classification_json(c: Classification) -> dict[str, Any]:
    return {
        "level": c.level.name,
        "marking": c.marking,
        "banner": banner(c),
        "releasable_to": list(c.releasable_to),
        "caveats": list(c.caveats),
    }


def message_classification(engine: Engine, message_id: int | None) -> Classification | None:
    if message_id is None:
        return None
    with Session(engine) as s:
        row = s.get(MessageRow, message_id)
        if row is None:
            return None
        c = classification_from_json(row.classification)
        if c is None and row.classification_level:
            try:
                c = Classification(
                    level=Level[row.classification_level], marking=row.classification_marking or ""
                )
            except KeyError:
                c = None
        return c


def plan_classification(engine: Engine, plan: MissionPlan) -> Classification:
    """The highest of the plan's own marking, its tasking trace and its source message."""
    sources: list[Classification | None] = [plan.classification]
    if plan.tasking is not None:
        sources.append(plan.tasking.classification)
        sources.append(message_classification(engine, plan.tasking.source_message_id))
    return highest(*sources)


def version_classification(
    engine: Engine, plan_id: int, version: int | None = None
) -> Classification:
    with Session(engine) as s:
        _, plan = plans.load_version(s, plan_id, version)
    return plan_classification(engine, plan)


def releasable(product: Classification, clearance: Classification) -> tuple[bool, str]:
    """May a holder of ``clearance`` receive ``product``? (decision, reason)."""
    if clearance.level < product.level:
        return False, (f"cleared {clearance.level.name}, the product is {product.level.name}")
    if product.releasable_to:
        mine = set(clearance.releasable_to)
        if not mine & set(product.releasable_to):
            return False, (
                f"the product is releasable to {', '.join(product.releasable_to)} only; the "
                f"consumer belongs to {', '.join(sorted(mine)) or 'none of them'}"
            )
    return True, "cleared"


def check_release(
    engine: Engine,
    product: Classification,
    consumer: str,
    *,
    actor: str,
    action: str,
    target: str,
) -> dict[str, Any]:
    """Refuse (and audit) a release to a consumer cleared below ``product``; returns the
    consumer. The caller audits the release itself once it is done."""
    info, clearance = get_consumer(engine, consumer)
    ok, reason = releasable(product, clearance)
    if not ok:
        audit.append(
            engine,
            actor,
            action,
            target=target,
            outcome="refused",
            details={
                "consumer": consumer,
                "reason": reason,
                "product": classification_json(product),
            },
        )
        raise DisseminationRefused(
            f"{target} ({banner(product)}) may not go to consumer {consumer}: {reason}",
            field="consumer",
            rule="a product goes only to consumers cleared at or above it (and REL TO them)",
            expected=f">= {banner(product)}",
            got=f"{clearance.level.name} {','.join(clearance.releasable_to)}".strip(),
        )
    return info


# --------------------------------------------------------------------------- marking


def _png_text_chunk(key: str, value: str) -> bytes:
    data = key.encode("latin-1") + b"\0" + value.encode("latin-1", "replace")
    return (
        struct.pack(">I", len(data))
        + b"tEXt"
        + data
        + struct.pack(">I", zlib.crc32(b"tEXt" + data) & 0xFFFFFFFF)
    )


def mark(fmt: str, data: bytes, c: Classification) -> bytes:
    """Mark ``data`` (an export in ``fmt``) with ``c`` in the format's own way."""
    b = banner(c)
    if fmt == "geojson":
        import json

        doc = json.loads(data)
        doc["classification"] = classification_json(c)
        return json.dumps(doc, ensure_ascii=False).encode("utf-8")
    if fmt == "kml":
        text = data.decode("utf-8")
        comment = f"<!-- CLASSIFICATION: {b} -->"
        m = re.match(r"\s*<\?xml[^>]*\?>", text)
        pos = m.end() if m else 0
        text = text[:pos] + "\n" + comment + text[pos:]
        text = re.sub(
            r"(<Document[^>]*>)",
            lambda mm: mm.group(1) + f"<Snippet>{b}</Snippet>",
            text,
            count=1,
        )
        return text.encode("utf-8")
    if fmt == "png":
        if data[:8] != b"\x89PNG\r\n\x1a\n":
            return data
        ihdr_end = 8 + 12 + struct.unpack(">I", data[8:12])[0]
        return (
            data[:ihdr_end]
            + _png_text_chunk("Classification", b)
            + _png_text_chunk("Releasability", ", ".join(c.releasable_to) or "-")
            + data[ihdr_end:]
        )
    return data  # crd: marked in its ACTM metadata by the CRD writer


@dataclass(slots=True)
class Product:
    data: bytes
    fmt: str
    classification: Classification
    content_type: str
    filename: str


def export_product(
    engine: Engine,
    plan_id: int,
    fmt: str,
    *,
    version: int | None = None,
    actor: str,
    consumer: str | None = None,
) -> Product:
    """A plan export as marked bytes; with ``consumer`` only if it is cleared for it. Audited
    (``plan.exported`` or ``plan.disseminated``)."""
    fmt = fmt.lower()
    if fmt not in plans.EXPORT_FORMATS:
        raise ValidationError(
            f"unknown export format {fmt!r}",
            field="format",
            expected="|".join(plans.EXPORT_FORMATS),
            got=fmt,
        )
    if fmt == "crd" and version is None:
        with Session(engine) as s:
            v = plans.get_approved_version(s, plan_id).version
    else:
        v = version
    c = version_classification(engine, plan_id, v)
    target = f"plan:{plan_id}"
    action = "plan.disseminated" if consumer else "plan.exported"
    if consumer:
        check_release(engine, c, consumer, actor=actor, action=action, target=target)
    with tempfile.TemporaryDirectory(prefix="gw-export-") as tmp:
        out = Path(tmp) / f"plan.{fmt}"
        plans.export(engine, plan_id, fmt, out, version=version)
        data = mark(fmt, out.read_bytes(), c)
    audit.append(
        engine,
        actor,
        action,
        target=target,
        details={
            "format": fmt,
            "version": v,
            "consumer": consumer,
            "classification": banner(c),
            "bytes": len(data),
        },
    )
    return Product(
        data=data,
        fmt=fmt,
        classification=c,
        content_type=CONTENT_TYPES[fmt],
        filename=f"plan_{plan_id}{'_v' + str(v) if v else ''}.{fmt}",
    )


def from_mission_marked(
    engine: Engine,
    mission_number: str,
    *,
    user: str | None = None,
    defaults: Any = None,
    plan_id: int | None = None,
) -> plans.VersionRef:
    """As :func:`gateway.app.plans.from_mission`, with the draft marked (CRD ACTM metadata)
    with the highest classification of its sources: the mission and the ATO message that
    holds it, so that the approved CRD carries its marking in its own bytes."""
    from datetime import UTC, datetime

    from gateway.errors import StoreError
    from gateway.planning.from_tasking import PlanningDefaults, draft_from_mission
    from gateway.store import get_mission_record, list_airspaces

    with Session(engine) as s:
        rec = get_mission_record(s, mission_number)
        if rec is None:
            raise StoreError(
                f"no mission {mission_number} in force in the database",
                field="mission_number",
                rule="mission exists (gateway ingest an ATO first)",
                got=mission_number,
            )
        spaces = list_airspaces(s)
    d = defaults or PlanningDefaults()
    if d.created is None:
        d.created = datetime.now(UTC).replace(microsecond=0)
    draft = draft_from_mission(rec.mission, airspaces=spaces, defaults=d)
    plan = draft.plan
    if plan.tasking is not None:
        plan.tasking.source_message_id = rec.message_id
    c = highest(
        plan.classification,
        rec.mission.classification,
        message_classification(engine, rec.message_id),
    )
    plan.classification = c
    if plan.tasking is not None and plan.tasking.classification is None:
        plan.tasking.classification = c
    return plans.store_plan(
        engine, plan, user=user, source_format="tasking", notes=draft.notes, plan_id=plan_id
    )
