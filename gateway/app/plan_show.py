"""One mission plan as ``gateway plan show`` and ``GET /plans/{id}`` show it: the plan, its
versions and one version's content parsed from its CRD text.

It reads the plan tables with SQLAlchemy Core (:mod:`gateway.store.plan_tables`) and imports
neither the ORM nor the rest of the plan workflow (start-up time, issue 12 §6); the service
calls the same :func:`plan_view` on its session's connection.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sqlalchemy.engine import Connection, Engine

from gateway.store.plan_tables import (
    PlanStatus,
    plan_summary,
    plan_versions,
    read_plan,
    read_version,
    verify_content,
    version_summary,
)

if TYPE_CHECKING:
    from gateway.model import MissionPlan


def parse_content(row: Any) -> MissionPlan:
    """A stored version's content (a row with ``content``, ``plan_id`` and ``version``: Core
    or ORM) as a MissionPlan, as stored: the hash is not checked."""
    from gateway.crd import load_string

    return load_string(row.content, source=f"plan {row.plan_id} v{row.version}")


def checked_content(row: Any) -> MissionPlan:
    """:func:`parse_content`, with the hash of a version that is not a draft checked first
    (a submitted version is immutable)."""
    if row.status != PlanStatus.DRAFT:
        verify_content(row)
    return parse_content(row)


def plan_view(
    conn: Connection, plan_id: int, version: int | None = None
) -> tuple[dict[str, Any], Any, MissionPlan]:
    """The plan's summary with every version's (``versions``), the shown version's number
    (``shown_version``, newest by default) and its plan (``plan``, JSON-able); beside it the
    shown version's row and its plan. A version that is not a draft has its hash checked."""
    from gateway.values import to_jsonable

    p = read_plan(conn, plan_id)
    vs = plan_versions(conn, plan_id)
    d = plan_summary(p, vs)
    d["versions"] = [version_summary(v) for v in vs]
    row = read_version(conn, plan_id, version)
    plan = checked_content(row)
    d["shown_version"] = row.version
    d["plan"] = to_jsonable(plan)
    return d, row, plan


def show_plan(
    engine: Engine,
    plan_id: int,
    *,
    version: int | None = None,
    terrain: Any = None,
    clearance_m: float = 150.0,
) -> dict[str, Any]:
    """:func:`plan_view`; with a ``terrain`` source, the ground height and clearance per
    waypoint (``ground``) and the clearance asked (``clearance_m``)."""
    with engine.connect() as conn:
        d, _, plan = plan_view(conn, plan_id, version)
    if terrain is not None:
        from gateway.planning.terrain_check import waypoint_ground

        d["ground"] = waypoint_ground(plan, terrain, clearance_m=clearance_m)
        d["clearance_m"] = clearance_m
    return d


def version_content(engine: Engine, plan_id: int, version: int | None = None) -> str:
    """The CRD text of a version (newest by default) as stored."""
    with engine.connect() as conn:
        return str(read_version(conn, plan_id, version).content)
