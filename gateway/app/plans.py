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
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from gateway.app import events
from gateway.app.plan_list import list_plans as list_plans  # the listing, without the ORM
from gateway.app.plan_show import checked_content, parse_content
from gateway.app.plan_show import show_plan as show_plan  # one plan, without the ORM
from gateway.app.plan_show import version_content as version_content
from gateway.errors import StoreError, ValidationError
from gateway.model import Airspace, Classification, Conflict, MissionPlan
from gateway.store import plans as store
from gateway.store.base import StoreSession
from gateway.store.plan_tables import PlanStatus, plan_listing, plan_summary

if TYPE_CHECKING:  # the planning modules (shapely, pyproj) load when a command needs them
    from gateway.planning.deconflict import DeconflictionReport
    from gateway.planning.from_tasking import PlanningDefaults
    from gateway.planning.geometry import VerticalFrame

#: Defaults of ``plan check`` and the exports (the same values as
#: gateway.planning.deconflict.MAX_LEG_M and NEAR_M; a test keeps them equal).
MAX_LEG_M = 500_000.0
NEAR_M = 100_000.0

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
    except (OSError, KeyError):  # pragma: no cover - no login name in some containers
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


# --------------------------------------------------------------------------- creating versions


#: Who else acts in the content made in this context: the issuer of the API token a planner
#: works with, when someone else (an admin reset) minted it. Set by the service around the
#: calls that create or revise content (:func:`issued_by`); they count the issuer among the
#: authors, so an admin cannot write a plan through a planner's token and approve it.
_ISSUERS: ContextVar[tuple[str, ...]] = ContextVar("gateway_plan_issuers", default=())


@contextmanager
def issued_by(issuer: str | None) -> Iterator[None]:
    """Content created or revised inside counts ``issuer`` among its authors too."""
    token = _ISSUERS.set((issuer,) if issuer else ())
    try:
        yield
    finally:
        _ISSUERS.reset(token)


def store_plan(
    engine: Engine,
    plan: MissionPlan,
    *,
    user: str | None = None,
    source_format: str = "crd",
    notes: Iterable[str] = (),
    plan_id: int | None = None,
    import_losses: list[dict[str, Any]] | None = None,
    source_sha256: str | None = None,
    force: bool = False,
) -> VersionRef:
    """Store ``plan`` as a new draft version: of plan ``plan_id``, or of a new plan.

    The version is marked at least as its sources are (its source message and, for a new
    version, every earlier version of the plan): a file re-marked lower, or whose
    SOURCE_MESSAGE_ID was dropped or changed, is stored with its marking raised to that (in
    its content and in ``plan_version.classification``), with a note saying so.

    With ``source_sha256`` (an imported file), a file imported before is refused (naming the
    plan and version it became), and so is a version of plan ``plan_id`` from a file of
    another mission (another plan id), unless ``force``."""
    from gateway.app.dissemination import classification_json, raise_to_sources

    author = current_user(user)
    notes = list(notes)
    with StoreSession(engine) as s, s.begin():
        if plan_id is not None:
            store.require_plan(s, plan_id)  # "no plan N" before anything else
        if source_sha256 is not None and not force:
            _refuse_reimport(s, plan, source_sha256, plan_id)
        marking, raised = raise_to_sources(s, plan, plan_id)
        if raised is not None:
            notes.append(raised)
        content = _dump(plan)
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
            s,
            row,
            content=content,
            author=author,
            source_format=source_format,
            notes=list(notes),
            classification=classification_json(marking),
            authors=list(_ISSUERS.get()),
            import_losses=import_losses,
            source_sha256=source_sha256,
        )
        events.emit_plan(s, "plan.version.created", v, plan=plan, by=author)
        return _ref(v, notes)


def _refuse_reimport(
    s: Session, plan: MissionPlan, source_sha256: str, plan_id: int | None
) -> None:
    seen = store.find_source(s, source_sha256)
    if seen is not None and seen.plan_id != plan_id:
        raise StoreError(
            f"this file was imported before: it is plan {seen.plan_id} version {seen.version} "
            f"(--plan {seen.plan_id} adds it as a new version; --force imports it again)",
            field="file",
            rule="import a file once",
            got=source_sha256[:16],
        )
    if plan_id is not None:
        row = store.require_plan(s, plan_id)
        if row.plan_key != plan.plan_id:
            raise StoreError(
                f"the file is mission {plan.plan_id!r}, plan {plan_id} is {row.plan_key!r}: "
                "use --force to add it as a version of that plan anyway",
                field="plan_id",
                rule="a version belongs to the same mission",
                expected=row.plan_key,
                got=plan.plan_id,
            )


class LossError(ValidationError):
    """An import would leave items of the file out: refused unless accepted."""

    def __init__(self, message: str, *, losses: list[dict[str, Any]], **kw: Any) -> None:
        super().__init__(message, **kw)
        self.losses = losses

    def to_dict(self) -> dict[str, Any]:
        return super().to_dict() | {"losses": self.losses}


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
    accept_loss: bool = False,
    force: bool = False,
) -> VersionRef:
    """Read a plan file (:func:`read_plan_file`) and store it as a draft version; nothing is
    stored when the file is refused.

    QGroundControl and Mission Planner files: an import that leaves items out is a
    :class:`LossError` (listing them) unless ``accept_loss``; the losses are stored with the
    version either way. A file imported before, or a file of another mission as a version of
    plan ``plan_id``, is refused unless ``force``."""
    p = Path(path)
    if p.is_dir():
        raise ValidationError("this is a folder, not a plan file", source=str(p), rule="file")
    if p.suffix.lower() in (".plan", ".waypoints", ".txt", ".wpl"):
        if not p.is_file():
            raise ValidationError(f"no such file: {p}", source=str(p), rule="file exists")
        from gateway.crd.interop import read_path

        imp = read_path(p, limits=limits)
        losses = [x.to_dict() for x in imp.losses]
        if losses and not accept_loss:
            raise LossError(
                f"{imp.summary}: {len(losses)} not imported (--accept-loss stores it anyway)",
                losses=losses,
                source=str(p),
                rule="lossless import",
                got=len(losses),
            )
        return store_plan(
            engine,
            imp.plan,
            user=user,
            source_format="qgc-plan" if p.suffix.lower() == ".plan" else "mp-waypoints",
            notes=imp.notes(),
            plan_id=plan_id,
            import_losses=losses,
            source_sha256=imp.source_sha256,
            force=force,
        )
    plan, fmt, warnings = read_plan_file(
        path, validate=validate, flatten_transitions=flatten_transitions, limits=limits
    )
    import hashlib

    # the same file read another way (nested transitions flattened) is another import
    sha = hashlib.sha256(
        p.read_bytes() + (b"\0flatten-transitions" if flatten_transitions else b"")
    ).hexdigest()
    return store_plan(
        engine,
        plan,
        user=user,
        source_format=fmt,
        notes=warnings,
        plan_id=plan_id,
        source_sha256=sha,
        force=force,
    )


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

    with StoreSession(engine) as s:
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
    from gateway.planning.from_tasking import PlanningDefaults, draft_from_mission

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
    from gateway.app.dissemination import classification_json, raise_to_sources

    author = current_user(user)
    with StoreSession(engine) as s, s.begin():
        last = store.get_version(s, plan_id)
        store.verify_content(last)
        notes = [f"revision of version {last.version}"]
        content = last.content
        plan = parse_content(last)
        marking, raised = raise_to_sources(s, plan, plan_id)
        if raised is not None:  # the newest version was stored lower than its sources
            notes.append(raised)
            content = _dump(plan)
        v = store.add_version(
            s,
            last.plan,
            content=content,
            author=author,
            source_format=last.source_format,
            notes=notes,
            classification=classification_json(marking),
            authors=store.version_authors(last) + list(_ISSUERS.get()),
        )
        events.emit_plan(s, "plan.version.created", v, by=author)
        return _ref(v, v.notes or [])


# --------------------------------------------------------------------------- reading


def load_version(
    session: Session, plan_id: int, version: int | None = None
) -> tuple[store.PlanVersionRow, MissionPlan]:
    row = store.get_version(session, plan_id, version)
    return row, checked_content(row)


def get_approved_plan(session: Session, plan_id: int, *, key: bytes | None = None) -> MissionPlan:
    """The newest approved version of a plan as a MissionPlan (hash and seal verified): what
    may be exported as the official CRD or uploaded. :class:`StoreError` when there is none."""
    row = get_approved_version(session, plan_id, key=key)
    return parse_content(row)


def get_approved_version(
    session: Session, plan_id: int, version: int | None = None, *, key: bytes | None = None
) -> store.PlanVersionRow:
    """Version ``version`` (newest approved by default) when it is approved, its content
    matches its hash and its approval seal holds; else :class:`StoreError` (409 over HTTP).
    The newest row marked approved is taken as it is: a draft whose status was set to
    ``approved`` in the database is refused, not skipped."""
    from gateway.app import seal

    try:
        row = store.get_version(session, plan_id, version, status=None if version else "approved")
    except StoreError as exc:
        if version is not None:
            raise
        raise StoreError(
            f"plan {plan_id} has no approved version",
            field="status",
            rule="only an approved version can be exported as CRD or uploaded",
            expected="approved",
        ) from exc
    if row.status != PlanStatus.APPROVED:
        raise StoreError(
            f"plan {plan_id} version {row.version} is {row.status}, not approved",
            field="status",
            rule="only an approved version can be exported as CRD or uploaded",
            expected="approved",
            got=row.status,
        )
    store.verify_content(row)
    # no key file: no approval can hold (refused with the key's path), none is made up here
    seal.require_sealed(key if key is not None else seal.load_key(create=False), row)
    return row


def approved_release(
    session: Session, plan_id: int, version: int | None = None, *, key: bytes | None = None
) -> tuple[store.PlanVersionRow, MissionPlan, bytes]:
    """One read of what leaves: the approved, sealed version, its plan parsed from the very
    bytes returned, and those bytes (the stored CRD text)."""
    row = get_approved_version(session, plan_id, version, key=key)
    data = row.content.encode("utf-8")
    return row, parse_content(row), data


def _row_marking(s: Session, row: store.PlanVersionRow) -> Classification:
    """A version's stored marking (computed from its content and its earlier versions when it
    was stored before markings were kept)."""
    from gateway.app.dissemination import version_marking
    from gateway.store.convert import classification_from_json

    c = classification_from_json(row.classification)
    return c if c is not None else version_marking(s, row, parse_content(row))


def list_plans_marked(engine: Engine) -> tuple[list[dict[str, Any]], list[Classification]]:
    """:func:`list_plans`, each plan with the ``classification`` of its newest version."""
    from gateway.app.dissemination import classification_json
    from gateway.store.convert import classification_from_json

    items: list[dict[str, Any]] = []
    marks: list[Classification] = []
    with StoreSession(engine) as s:
        for p, vs in plan_listing(s.connection()):
            d = plan_summary(p, vs)
            c = classification_from_json(vs[-1].classification) if vs else None
            if vs and c is None:  # stored before markings were kept: computed from the row
                c = _row_marking(s, s.get_one(store.PlanVersionRow, vs[-1].id))
            d["classification"] = classification_json(c) if c is not None else None
            if c is not None:
                marks.append(c)
            items.append(d)
    return items, marks


def versions_marked(
    engine: Engine, plan_id: int
) -> tuple[list[dict[str, Any]], list[Classification]]:
    """Each version's summary with its ``classification``."""
    from gateway.app.dissemination import classification_json

    items: list[dict[str, Any]] = []
    marks: list[Classification] = []
    with StoreSession(engine) as s:
        row = store.require_plan(s, plan_id)
        for v in row.versions:
            c = _row_marking(s, v)
            marks.append(c)
            items.append(store.version_summary(v) | {"classification": classification_json(c)})
    return items, marks


# --------------------------------------------------------------------------- checking


def conflict_json(c: Conflict) -> dict[str, Any]:
    from gateway.values import to_jsonable

    d = to_jsonable(c)
    d["leg_label"] = str(c.leg)
    d["blocking"] = c.blocking
    return d


def report_json(rep: DeconflictionReport) -> dict[str, Any]:
    from gateway.values import to_jsonable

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
        "geofences": rep.geofences,
        "left_out": rep.left_out,
    }


def left_out_line(n: int, near_m: float | None) -> str | None:
    """The one line that says how many airspaces were left out as too far (None if none)."""
    if not n or near_m is None:
        return None
    return f"{n} other airspace(s) farther than {near_m / 1000:g} km from the plan left out"


def airspaces_in_force(engine: Engine) -> list[Airspace]:
    from gateway.store import list_airspaces

    with StoreSession(engine) as s:
        return list_airspaces(s)


def _terrain_projection(frame: Any, plan: MissionPlan) -> None:
    """A TerrainFrame samples the ground under airspaces in a projection near the plan."""
    if getattr(frame, "terrain", None) is not None and getattr(frame, "proj", 1) is None:
        from gateway.planning.geometry import LocalProjection

        wps = plan.waypoints()
        if wps:
            frame.proj = LocalProjection.around([w.position for w in wps])


def terrain_frame(frame: VerticalFrame | None, terrain: Any, plan: MissionPlan) -> Any:
    """The vertical frame of a check with ``terrain``: a TerrainFrame (AGL waypoints and
    AGL/SFC airspace limits over the real ground) keeping ``frame``'s assumed ground, N and
    margin; ``frame`` itself without terrain or when it already is one."""
    if terrain is None or getattr(frame, "terrain", None) is not None:
        if frame is not None:
            _terrain_projection(frame, plan)
        return frame
    from gateway.planning.terrain_check import TerrainFrame

    kw = {}
    if frame is not None:
        kw = {"terrain_m": frame.terrain_m, "margin_m": frame.margin_m,
              "geoid_undulation_m": frame.geoid_undulation_m}  # fmt: skip
    tf = TerrainFrame(terrain=terrain, **kw)
    _terrain_projection(tf, plan)
    return tf


def check(
    engine: Engine,
    plan_id: int,
    *,
    version: int | None = None,
    uav_usage: str = "UAV",
    frame: VerticalFrame | None = None,
    buffer_m: float = 0.0,
    airspaces: list[Airspace] | None = None,
    user: str | None = None,
    max_leg_m: float | None = MAX_LEG_M,
    near_m: float | None = NEAR_M,
    terrain: Any = None,
    clearance_m: float = 150.0,
) -> tuple[VersionRef, DeconflictionReport]:
    """Deconflict a version (newest by default) against the airspaces in force within
    ``near_m`` of it (None: all) and, with a ``terrain`` source, the terrain clearance. A leg
    longer than ``max_leg_m`` (None: no limit) is refused, naming the leg, and nothing is
    recorded. Every check is stored (``plan_check``, see :func:`list_checks`); a draft's
    summary is also recorded on the version, while a submitted or approved version's own
    result stays frozen (what the approver decided on) and the new check is only stored beside
    it."""
    from gateway.planning.deconflict import deconflict

    spaces = airspaces if airspaces is not None else airspaces_in_force(engine)
    with StoreSession(engine) as s, s.begin():
        row, plan = load_version(s, plan_id, version)
        frame = terrain_frame(frame, terrain, plan)
        rep = deconflict(
            plan,
            spaces,
            uav_usage=uav_usage,
            frame=frame,
            buffer_m=buffer_m,
            max_leg_m=max_leg_m,
            near_m=near_m,
        )
        if terrain is not None:
            from gateway.planning.terrain_check import terrain_conflicts

            rep.conflicts.extend(
                terrain_conflicts(plan, terrain, clearance_m=clearance_m, frame=frame)
            )
        summary = report_json(rep)
        result = {
            k: summary[k] for k in ("legs", "airspaces", "blocking", "admitted", "advisory")
        } | {
            "conflicts": len(rep.conflicts),
            "blocking_airspaces": sorted({c.airspace_name for c in rep.blocking}),
            "uav_usage": uav_usage,
            "left_out": rep.left_out,
        }
        now = datetime.now(UTC)
        # every check is kept; the version's own result is frozen once it is submitted
        s.add(
            store.PlanCheckRow(
                plan_version_id=row.id,
                status=row.status,
                result=result,
                checked_at=now,
                checked_by=user,
            )
        )
        notes = []
        if row.status == PlanStatus.DRAFT:
            row.check_result = result
            row.checked_at = now
        else:
            notes.append(
                f"version {row.version} is {row.status}: its check result is frozen; this "
                "check is stored beside it"
            )
        s.flush()
        return _ref(row, notes), rep


def list_checks(engine: Engine, plan_id: int, version: int) -> list[dict[str, Any]]:
    """Every check of a version, oldest first."""
    with StoreSession(engine) as s:
        row = store.get_version(s, plan_id, version)
        return [
            {
                "status": c.status,
                "result": c.result,
                "checked_at": c.checked_at,
                "checked_by": c.checked_by,
            }
            for c in s.scalars(
                select(store.PlanCheckRow)
                .where(store.PlanCheckRow.plan_version_id == row.id)
                .order_by(store.PlanCheckRow.id)
            )
        ]


# --------------------------------------------------------------------------- approval


def submit(
    engine: Engine, plan_id: int, *, user: str | None = None, version: int | None = None
) -> VersionRef:
    with StoreSession(engine) as s, s.begin():
        row = store.get_version(s, plan_id, version)
        if row.status == PlanStatus.DRAFT:
            _require_valid_crd(row)
        store.submit_version(s, row, user=current_user(user))
        events.emit_plan(s, "plan.submitted", row, by=current_user(user))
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


def _reviewed(s: Session, plan_id: int, version: int, sha256: str) -> store.PlanVersionRow:
    """The version the decision names, refused (409) when ``sha256`` is not its content's."""
    row = store.get_version(s, plan_id, version)
    if (sha256 or "").strip().lower() != row.content_sha256:
        err = StoreError(
            f"plan {plan_id} version {version} has content sha256 {row.content_sha256}, not "
            f"{sha256}: the decision must name the content reviewed",
            field="sha256",
            rule="the decision names the reviewed version and its sha256",
            expected=row.content_sha256,
            got=sha256,
        )
        err.http_status = 409  # type: ignore[attr-defined]
        raise err
    return row


def approve(
    engine: Engine,
    plan_id: int,
    *,
    version: int,
    sha256: str,
    user: str | None = None,
    reason: str | None = None,
    allow_self_approval: bool | None = None,
    issued_by: str | None = None,
    key: bytes | None = None,
) -> VersionRef:
    """Approve version ``version`` of a plan, whose content must have the SHA-256
    ``sha256`` (the content the approver reviewed), and seal the approval
    (:mod:`gateway.app.seal`). Refused when the approver, or ``issued_by`` (whoever minted
    the token the approver acts with), is among the version's authors."""
    from gateway.app import seal

    k = key if key is not None else seal.load_key()
    with StoreSession(engine) as s, s.begin():
        row = _reviewed(s, plan_id, version, sha256)
        store.approve_version(
            s,
            row,
            user=current_user(user),
            allow_self_approval=self_approval_allowed(allow_self_approval),
            reason=reason,
            issuers=(issued_by,) if issued_by else (),
        )
        s.refresh(row, ["approved_at"])  # as the database gives it back (the seal covers it)
        row.approval_seal = seal.row_seal(k, row)
        s.flush()
        events.emit_plan(s, "plan.approved", row, by=current_user(user), reason=reason)
        return _ref(row)


def reject(
    engine: Engine,
    plan_id: int,
    *,
    version: int,
    sha256: str,
    user: str | None = None,
    reason: str | None = None,
) -> VersionRef:
    with StoreSession(engine) as s, s.begin():
        row = _reviewed(s, plan_id, version, sha256)
        store.reject_version(s, row, user=current_user(user), reason=reason)
        events.emit_plan(s, "plan.rejected", row, by=current_user(user), reason=reason)
        return _ref(row)


# --------------------------------------------------------------------------- exports


@dataclass(slots=True)
class Rendered:
    """One export, from one read of one version: which version, its content hash, the plan
    parsed from that content, and the bytes of the export."""

    plan_id: int
    version: int
    status: str
    content_sha256: str
    plan: MissionPlan
    data: bytes
    marking: Classification  #: the version's marking (dissemination.version_marking), same read


def _check_format(fmt: str) -> str:
    fmt = fmt.lower()
    if fmt not in EXPORT_FORMATS:
        raise ValidationError(
            f"unknown export format {fmt!r}",
            field="format",
            rule="export format",
            expected="|".join(EXPORT_FORMATS),
            got=fmt,
        )
    return fmt


def render(
    engine: Engine,
    plan_id: int,
    fmt: str,
    *,
    version: int | None = None,
    approved_only: bool = False,
    uav_usage: str = "UAV",
    frame: VerticalFrame | None = None,
    key: bytes | None = None,
    near_m: float | None = NEAR_M,
    report: list[DeconflictionReport] | None = None,
    terrain: Any = None,
    clearance_m: float = 150.0,
) -> Rendered:
    """Plan ``plan_id`` as ``fmt`` bytes, read once.

    ``crd`` (and every format when ``approved_only``): the approved, sealed version
    (``version``, else the newest approved), the CRD its stored text byte for byte.
    Otherwise ``kml``/``geojson``/``png`` of the given version (newest by default) over the
    airspaces in force within ``near_m`` of it (None: all), with the plan's geofences and the
    conflicts of a fresh check highlighted; that check's report is appended to ``report``
    when given. With a ``terrain`` source, KML and GeoJSON give the ground height and
    clearance per waypoint and the terrain-clearance conflicts are among the highlighted
    ones."""
    fmt = _check_format(fmt)
    with StoreSession(engine) as s:
        if fmt == "crd" or approved_only:
            row, plan, crd_bytes = approved_release(s, plan_id, version, key=key)
        else:
            row, plan = load_version(s, plan_id, version)
            crd_bytes = row.content.encode("utf-8")
        ident = (row.plan_id, row.version, row.status, row.content_sha256)
        from gateway.app.dissemination import version_marking

        marking = version_marking(s, row, plan)
    if fmt == "crd":
        data = crd_bytes
    else:
        from gateway.planning.deconflict import airspaces_near, deconflict

        spaces, left_out = airspaces_near(plan, airspaces_in_force(engine), near_m)
        frame = terrain_frame(frame, terrain, plan)
        rep = deconflict(plan, spaces, uav_usage=uav_usage, frame=frame)
        rep.left_out = left_out
        ground = None
        if terrain is not None:
            from gateway.planning.terrain_check import terrain_conflicts, waypoint_ground

            rep.conflicts.extend(
                terrain_conflicts(plan, terrain, clearance_m=clearance_m, frame=frame)
            )
            ground = {
                g["waypoint"]: g
                for g in waypoint_ground(plan, terrain, clearance_m=clearance_m, frame=frame)
            }
        if report is not None:
            report.append(rep)
        if fmt == "kml":
            from gateway.exports.kml import dump_kml

            data = dump_kml(plan, spaces, rep.conflicts, ground=ground)
        elif fmt == "geojson":
            from gateway.exports.geojson import dump_geojson

            data = dump_geojson(plan, spaces, rep.conflicts, ground=ground).encode("utf-8")
        else:
            from gateway.exports.png import render_png

            data = render_png(plan, spaces, rep.conflicts)
    return Rendered(*ident, plan=plan, data=data, marking=marking)


def export(
    engine: Engine,
    plan_id: int,
    fmt: str,
    out: str | Path,
    *,
    version: int | None = None,
    uav_usage: str = "UAV",
    frame: VerticalFrame | None = None,
    key: bytes | None = None,
    near_m: float | None = NEAR_M,
    report: list[DeconflictionReport] | None = None,
    terrain: Any = None,
    clearance_m: float = 150.0,
) -> Path:
    """Write plan ``plan_id`` as ``fmt`` to ``out`` (see :func:`render`); the check's report
    is appended to ``report`` when given (its ``left_out`` says how many airspaces were too
    far to draw)."""
    path = Path(out)
    _writable(path)
    r = render(
        engine,
        plan_id,
        fmt,
        version=version,
        uav_usage=uav_usage,
        frame=frame,
        key=key,
        near_m=near_m,
        report=report,
        terrain=terrain,
        clearance_m=clearance_m,
    )
    path.write_bytes(r.data)
    return path


def _writable(path: Path) -> None:
    """Refuse an output path that cannot be written, before any work (one clear error)."""
    if path.is_dir():
        raise ValidationError(
            "the output is a folder: give a file name", source=str(path), rule="output file"
        )
    if not path.parent.is_dir():
        raise ValidationError(
            f"the output folder {path.parent} does not exist",
            source=str(path),
            rule="output file",
        )
