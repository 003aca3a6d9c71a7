"""The mission-plan workflow, shared by the command line and the HTTP service.

    import / from-mission  ->  draft version (CRD text + SHA-256)
    check                  ->  4-D deconfliction against the ACO airspaces in force
    submit                 ->  the version is frozen (hash re-checked on every later step)
    approve | reject       ->  who and when; the approver is not the author (configurable)
    export                 ->  CRD (approved versions only, the stored bytes), KML, GeoJSON, PNG

Every function opens its own transaction on the engine it is given. Users are named by the
caller (``--user`` on the command line), else ``$GATEWAY_USER``, else the login name.
Self-approval is refused unless ``allow_self_approval`` is true or
``$GATEWAY_ALLOW_SELF_APPROVAL`` is ``1``/``true``/``yes``.
"""

from __future__ import annotations

import getpass
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from gateway.errors import StoreError, ValidationError
from gateway.model import Airspace, Conflict, MissionPlan
from gateway.planning.deconflict import DeconflictionReport, deconflict
from gateway.planning.from_tasking import PlanningDefaults, draft_from_mission
from gateway.planning.geometry import VerticalFrame
from gateway.store import plans as store

if TYPE_CHECKING:
    from gateway.crd import Limits

EXPORT_FORMATS = ("crd", "kml", "geojson", "png")
_TRUE = {"1", "true", "yes", "on"}


def current_user(explicit: str | None = None) -> str:
    """``explicit``, else ``$GATEWAY_USER``, else the login name."""
    if explicit:
        return explicit
    env = os.environ.get("GATEWAY_USER")
    if env:
        return env
    try:
        return getpass.getuser()
    except Exception:  # pragma: no cover - no login name in some containers
        return "unknown"


def self_approval_allowed(explicit: bool | None = None) -> bool:
    if explicit is not None:
        return explicit
    return os.environ.get("GATEWAY_ALLOW_SELF_APPROVAL", "").strip().lower() in _TRUE


@dataclass(slots=True)
class VersionRef:
    """Where a workflow step left a plan."""

    plan_id: int
    version: int
    status: str
    content_sha256: str
    notes: list[str] = field(default_factory=list)


def _ref(row: store.PlanVersionRow, notes: Iterable[str] = ()) -> VersionRef:
    return VersionRef(row.plan_id, row.version, row.status, row.content_sha256, list(notes))


def _dump(plan: MissionPlan) -> str:
    from gateway.crd import dump_string

    return dump_string(plan)


def _load(content: str, *, source: str) -> MissionPlan:
    from gateway.crd import load_string

    return load_string(content, source=source)


# --------------------------------------------------------------------------- creating versions


def store_plan(
    engine: Engine,
    plan: MissionPlan,
    *,
    user: str | None = None,
    source_format: str = "crd",
    notes: Iterable[str] = (),
    plan_id: int | None = None,
) -> VersionRef:
    """Store ``plan`` as a new draft version: of plan ``plan_id``, or of a new plan."""
    author = current_user(user)
    content = _dump(plan)
    with Session(engine) as s, s.begin():
        if plan_id is None:
            row = store.create_plan(
                s,
                plan_key=plan.plan_id,
                name=plan.name,
                mission_number=plan.tasking.mission_number if plan.tasking else None,
                author=author,
            )
        else:
            row = store.require_plan(s, plan_id)
        v = store.add_version(
            s, row, content=content, author=author, source_format=source_format, notes=list(notes)
        )
        return _ref(v, notes)


def read_plan_file(
    path: str | Path,
    *,
    validate: bool = False,
    flatten_transitions: bool = False,
    limits: Limits | None = None,
) -> tuple[MissionPlan, str, list[str]]:
    """A plan file by its suffix: CRD XML (``.xml``/``.crd``), QGroundControl ``.plan`` or
    Mission Planner ``.waypoints``/``.txt``; returns (plan, source format, warnings).

    For CRD input, ``validate=True`` first checks the document against the core reconstruction
    and the UAS custom-tag schemas (a :class:`ValidationError` with line and schema path for
    the first problem); ``flatten_transitions=True`` turns nested TRANSITION paths into
    waypoints. Neither applies to the QGroundControl and Mission Planner formats. ``limits``
    (size, depth, element count; :data:`gateway.crd.DEFAULT_LIMITS` by default) bound every
    format: a file over them is a :class:`~gateway.errors.LimitError`."""
    p = Path(path)
    if not p.is_file():
        raise ValidationError(f"no such file: {p}", source=str(p), rule="file exists")
    suffix = p.suffix.lower()
    if suffix in (".plan", ".waypoints", ".txt", ".wpl"):
        from gateway.crd.interop import load_path

        plan, warnings = load_path(p, limits=limits)
        return plan, ("qgc-plan" if suffix == ".plan" else "mp-waypoints"), list(warnings)
    from gateway.crd import DEFAULT_LIMITS, load_file

    plan = load_file(
        p,
        validate=validate,
        flatten_transitions=flatten_transitions,
        limits=limits or DEFAULT_LIMITS,
    )
    return plan, "crd", []


def import_file(
    engine: Engine,
    path: str | Path,
    *,
    user: str | None = None,
    plan_id: int | None = None,
    validate: bool = False,
    flatten_transitions: bool = False,
    limits: Limits | None = None,
) -> VersionRef:
    """Read a plan file (:func:`read_plan_file`) and store it as a draft version; nothing is
    stored when the file is refused."""
    plan, fmt, warnings = read_plan_file(
        path, validate=validate, flatten_transitions=flatten_transitions, limits=limits
    )
    return store_plan(engine, plan, user=user, source_format=fmt, notes=warnings, plan_id=plan_id)


def from_mission(
    engine: Engine,
    mission_number: str,
    *,
    user: str | None = None,
    defaults: PlanningDefaults | None = None,
    plan_id: int | None = None,
) -> VersionRef:
    """A draft plan for an ATO mission of the database (see gateway.planning.from_tasking).

    A mission without a marking of its own carries its ATO's (the store keeps a mission's
    classification only where it differs from the message's), so the plan and its ACTM tasking
    trace are marked; the trace's originator is the ATO's."""
    from gateway.store import get_message, get_mission_record, list_airspaces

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
        msg = get_message(s, rec.message_id, with_text=False)
    header = msg.header if msg is not None else None
    if rec.mission.classification is None and header is not None:
        rec.mission.classification = header.classification
    d = defaults or PlanningDefaults()
    if d.created is None:
        d.created = datetime.now(UTC).replace(microsecond=0)
    draft = draft_from_mission(rec.mission, airspaces=spaces, defaults=d)
    if draft.plan.tasking is not None:
        draft.plan.tasking.source_message_id = rec.message_id
        if draft.plan.tasking.originator is None and header is not None:
            draft.plan.tasking.originator = header.originator
    return store_plan(
        engine, draft.plan, user=user, source_format="tasking", notes=draft.notes, plan_id=plan_id
    )


def revise(engine: Engine, plan_id: int, *, user: str | None = None) -> VersionRef:
    """A new draft with the content of the newest version (to rework a rejected plan)."""
    author = current_user(user)
    with Session(engine) as s, s.begin():
        last = store.get_version(s, plan_id)
        store.verify_content(last)
        v = store.add_version(
            s,
            last.plan,
            content=last.content,
            author=author,
            source_format=last.source_format,
            notes=[f"revision of version {last.version}"],
        )
        return _ref(v, v.notes or [])


# --------------------------------------------------------------------------- reading


def load_version(
    session: Session, plan_id: int, version: int | None = None
) -> tuple[store.PlanVersionRow, MissionPlan]:
    row = store.get_version(session, plan_id, version)
    if row.status != "draft":
        store.verify_content(row)
    return row, _load(row.content, source=f"plan {plan_id} v{row.version}")


def get_approved_plan(session: Session, plan_id: int) -> MissionPlan:
    """The newest approved version of a plan as a MissionPlan (hash verified): what may be
    exported as the official CRD or uploaded. :class:`StoreError` when there is none."""
    row = get_approved_version(session, plan_id)
    return _load(row.content, source=f"plan {plan_id} v{row.version}")


def get_approved_version(session: Session, plan_id: int) -> store.PlanVersionRow:
    try:
        row = store.get_version(session, plan_id, status="approved")
    except StoreError as exc:
        raise StoreError(
            f"plan {plan_id} has no approved version",
            field="status",
            rule="only an approved version can be exported as CRD or uploaded",
            expected="approved",
        ) from exc
    store.verify_content(row)
    return row


def plan_json(session: Session, row: store.PlanRow, *, versions: bool = True) -> dict[str, Any]:
    vs = list(row.versions)
    last = vs[-1] if vs else None
    approved = [v.version for v in vs if v.status == "approved"]
    d: dict[str, Any] = {
        "plan_id": row.id,
        "plan_key": row.plan_key,
        "name": row.name,
        "mission_number": row.mission_number,
        "created_at": row.created_at,
        "created_by": row.created_by,
        "latest_version": last.version if last else None,
        "latest_status": last.status if last else None,
        "approved_version": approved[-1] if approved else None,
    }
    if versions:
        d["versions"] = [store.version_summary(v) for v in vs]
    return d


def list_plans(engine: Engine) -> list[dict[str, Any]]:
    with Session(engine) as s:
        return [plan_json(s, r, versions=False) for r in store.list_plans(s)]


def show_plan(engine: Engine, plan_id: int, *, version: int | None = None) -> dict[str, Any]:
    """The plan, its versions, and one version's plan content (newest by default)."""
    from gateway.commands._util import to_jsonable

    with Session(engine) as s:
        row = store.require_plan(s, plan_id)
        d = plan_json(s, row)
        v, plan = load_version(s, plan_id, version)
        d["shown_version"] = v.version
        d["plan"] = to_jsonable(plan)
        return d


def version_content(engine: Engine, plan_id: int, version: int | None = None) -> str:
    with Session(engine) as s:
        row = store.get_version(s, plan_id, version)
        return row.content


# --------------------------------------------------------------------------- checking


def conflict_json(c: Conflict) -> dict[str, Any]:
    from gateway.commands._util import to_jsonable

    d = to_jsonable(c)
    d["leg_label"] = str(c.leg)
    d["blocking"] = c.blocking
    return d


def report_json(rep: DeconflictionReport) -> dict[str, Any]:
    from gateway.commands._util import to_jsonable

    return {
        "legs": rep.legs,
        "airspaces": rep.airspaces,
        "plan_start": to_jsonable(rep.plan_start),
        "plan_end": to_jsonable(rep.plan_end),
        "conflicts": [conflict_json(c) for c in rep.conflicts],
        "blocking": len(rep.blocking),
        "admitted": sum(1 for c in rep.conflicts if str(c.severity) == "admitted"),
        "advisory": sum(1 for c in rep.conflicts if str(c.severity) == "advisory"),
        "skipped": [{"airspace": n, "reason": r} for n, r in rep.skipped],
    }


def airspaces_in_force(engine: Engine) -> list[Airspace]:
    from gateway.store import list_airspaces

    with Session(engine) as s:
        return list_airspaces(s)


def check(
    engine: Engine,
    plan_id: int,
    *,
    version: int | None = None,
    uav_usage: str = "UAV",
    frame: VerticalFrame | None = None,
    buffer_m: float = 0.0,
    airspaces: list[Airspace] | None = None,
) -> tuple[VersionRef, DeconflictionReport]:
    """Deconflict a version (newest by default) against the airspaces in force, and record the
    summary on the version."""
    spaces = airspaces if airspaces is not None else airspaces_in_force(engine)
    with Session(engine) as s, s.begin():
        row, plan = load_version(s, plan_id, version)
        rep = deconflict(plan, spaces, uav_usage=uav_usage, frame=frame, buffer_m=buffer_m)
        summary = report_json(rep)
        row.check_result = {
            k: summary[k] for k in ("legs", "airspaces", "blocking", "admitted", "advisory")
        } | {
            "conflicts": len(rep.conflicts),
            "blocking_airspaces": sorted({c.airspace_name for c in rep.blocking}),
            "uav_usage": uav_usage,
        }
        row.checked_at = datetime.now(UTC)
        return _ref(row), rep


# --------------------------------------------------------------------------- approval


def submit(
    engine: Engine, plan_id: int, *, user: str | None = None, version: int | None = None
) -> VersionRef:
    with Session(engine) as s, s.begin():
        row = store.get_version(s, plan_id, version)
        if row.status == "draft":
            _require_valid_crd(row)
        store.submit_version(s, row, user=current_user(user))
        return _ref(row)


def _require_valid_crd(row: store.PlanVersionRow) -> None:
    """Refuse to submit a version whose CRD is not valid against the core reconstruction and
    the UAS custom-tag schemas (a draft imported without ``--validate`` may hold unknown
    elements verbatim): so every approved version, the only one exported as the official CRD
    or uploaded, validates."""
    from gateway.crd.validate import validate_string

    source = f"plan {row.plan_id} version {row.version}"
    errors = validate_string(row.content, source=source)
    if errors:
        e = errors[0]
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise ValidationError(
            f"not a valid CRD, cannot be submitted: {e.message}{more}",
            source=source,
            line=e.line,
            field=e.field,
            rule=e.rule or "CRD schema",
        )


def approve(
    engine: Engine,
    plan_id: int,
    *,
    user: str | None = None,
    version: int | None = None,
    reason: str | None = None,
    allow_self_approval: bool | None = None,
) -> VersionRef:
    with Session(engine) as s, s.begin():
        row = store.get_version(s, plan_id, version, status=None if version else "submitted")
        store.approve_version(
            s,
            row,
            user=current_user(user),
            allow_self_approval=self_approval_allowed(allow_self_approval),
            reason=reason,
        )
        return _ref(row)


def reject(
    engine: Engine,
    plan_id: int,
    *,
    user: str | None = None,
    version: int | None = None,
    reason: str | None = None,
) -> VersionRef:
    with Session(engine) as s, s.begin():
        row = store.get_version(s, plan_id, version, status=None if version else "submitted")
        store.reject_version(s, row, user=current_user(user), reason=reason)
        return _ref(row)


# --------------------------------------------------------------------------- exports


def export(
    engine: Engine,
    plan_id: int,
    fmt: str,
    out: str | Path,
    *,
    version: int | None = None,
    uav_usage: str = "UAV",
    frame: VerticalFrame | None = None,
) -> Path:
    """Write plan ``plan_id`` as ``fmt`` to ``out``.

    ``crd``: the newest approved version's stored text, byte for byte (refused otherwise).
    ``kml``/``geojson``/``png``: the given version (newest by default) over the airspaces in
    force, with the conflicts of a fresh check highlighted.
    """
    fmt = fmt.lower()
    if fmt not in EXPORT_FORMATS:
        raise ValidationError(
            f"unknown export format {fmt!r}",
            field="format",
            rule="export format",
            expected="|".join(EXPORT_FORMATS),
            got=fmt,
        )
    path = Path(out)
    if fmt == "crd":
        with Session(engine) as s:
            if version is not None:
                row = store.get_version(s, plan_id, version)
                if row.status != "approved":
                    raise StoreError(
                        f"plan {plan_id} version {version} is {row.status}, not approved",
                        field="status",
                        rule="only an approved version can be exported as CRD or uploaded",
                        expected="approved",
                        got=row.status,
                    )
                store.verify_content(row)
            else:
                row = get_approved_version(s, plan_id)
            data = row.content.encode("utf-8")
        path.write_bytes(data)
        return path
    spaces = airspaces_in_force(engine)
    with Session(engine) as s:
        _, plan = load_version(s, plan_id, version)
    rep = deconflict(plan, spaces, uav_usage=uav_usage, frame=frame)
    if fmt == "kml":
        from gateway.exports.kml import dump_kml

        path.write_bytes(dump_kml(plan, spaces, rep.conflicts))
    elif fmt == "geojson":
        from gateway.exports.geojson import dump_geojson

        path.write_text(dump_geojson(plan, spaces, rep.conflicts), encoding="utf-8")
    else:
        from gateway.exports.png import render_png

        path.write_bytes(render_png(plan, spaces, rep.conflicts))
    return path
