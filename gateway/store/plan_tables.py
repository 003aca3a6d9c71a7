"""The tables of mission plans in SQLAlchemy Core, and the listing query on them.

The ORM classes of :mod:`gateway.store.plans` (``PlanRow``, ``PlanVersionRow``,
``PlanCheckRow``) are mapped onto these tables; this module imports no ``sqlalchemy.orm``, so
``gateway plan list`` reads the plans without loading the ORM (start-up time, issue 12 §6).
The listing query is this module's :func:`plan_listing`, whichever side calls it: the command
line through a plain connection, the HTTP service through its session's connection. So are
the reads of one plan (:func:`read_plan`, :func:`plan_versions`, :func:`version_select`, used
by ``gateway plan show``) and the row rules that need no session (:func:`verify_content`,
:func:`version_summary`): they take a Core row or an ORM object alike.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    JSON,
    CheckConstraint,
    Column,
    ForeignKey,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
    select,
)
from sqlalchemy.engine import Connection, Row
from sqlalchemy.sql import Select

from gateway.errors import StoreError

from .schema import METADATA, UtcDateTime


class PlanStatus(StrEnum):
    """Workflow status of a plan version (column ``plan_version.status``): a ``draft`` is
    edited, then ``submitted``, then ``approved`` (sealed) or ``rejected``."""

    DRAFT = "draft"
    SUBMITTED = "submitted"
    APPROVED = "approved"
    REJECTED = "rejected"


PLAN_STATUSES: tuple[PlanStatus, ...] = tuple(PlanStatus)
_STATUS_SQL = ", ".join(f"'{s}'" for s in PLAN_STATUSES)


def content_hash(content: str) -> str:
    """SHA-256 (hex) of the UTF-8 bytes of a version's content."""
    return hashlib.sha256(content.encode("utf-8")).hexdigest()


plan_table = Table(
    "plan",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column("plan_key", String, nullable=False, comment="the plan's own id (CRD plan id)"),
    Column("name", String, comment="plan name"),
    Column(
        "mission_number",
        String,
        comment="ATO mission number the plan answers, when built from tasking",
    ),
    Column("created_at", UtcDateTime, nullable=False, comment="when the plan was created"),
    Column("created_by", String, nullable=False, comment="who created the plan"),
    Index("ix_plan_mission_number", "mission_number"),
    comment="Mission plans; their content lives in plan_version.",
)

plan_version_table = Table(
    "plan_version",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "plan_id",
        Integer,
        ForeignKey("plan.id", ondelete="CASCADE"),
        nullable=False,
        index=True,
        comment="owning plan",
    ),
    Column("version", Integer, nullable=False, comment="1, 2, ... within the plan"),
    Column("status", String(16), nullable=False, comment="draft, submitted, approved or rejected"),
    Column("content", Text, nullable=False, comment="the plan as CRD XML text"),
    Column(
        "content_sha256",
        String(64),
        nullable=False,
        comment="SHA-256 (hex) of content's UTF-8 bytes",
    ),
    Column(
        "source_format",
        String,
        nullable=False,
        comment="where the content came from: crd, qgc-plan, mp-waypoints, tasking",
    ),
    Column("notes", JSON, comment="planner's notes (assumptions, items left out)"),
    Column("check_result", JSON, comment="summary of the last deconfliction check of this version"),
    Column("checked_at", UtcDateTime, comment="when this version was last checked"),
    Column("author", String, nullable=False, comment="who made this version"),
    Column("created_at", UtcDateTime, nullable=False, comment="when it was made"),
    Column("submitted_by", String, comment="who submitted it"),
    Column("submitted_at", UtcDateTime, comment="when"),
    Column("approved_by", String, comment="who approved it"),
    Column("approved_at", UtcDateTime, comment="when"),
    Column("rejected_by", String, comment="who rejected it"),
    Column("rejected_at", UtcDateTime, comment="when"),
    Column("reason", Text, comment="reason given on approval/rejection"),
    Column(
        "classification",
        JSON,
        comment="the version's marking: the highest of its content's, its source message's and "
        "every earlier version's (NULL: stored before markings were kept)",
    ),
    Column(
        "authors",
        JSON,
        comment="everyone who created or revised this content (a revision keeps them)",
    ),
    Column(
        "approval_seal",
        String(64),
        comment="HMAC-SHA256 of the approval (gateway/app/seal.py); NULL: not approved, or "
        "approved before seals existed (legacy, refused until approved again)",
    ),
    Column(
        "import_losses",
        JSON,
        comment="items of the imported file the plan does not hold (index, command, why)",
    ),
    Column(
        "source_sha256",
        String(64),
        comment="SHA-256 (hex) of the imported file's text, NULL when not imported",
    ),
    UniqueConstraint("plan_id", "version", name="uq_plan_version_plan_id"),
    CheckConstraint(f"status IN ({_STATUS_SQL})", name="status"),
    Index("ix_plan_version_status", "status"),
    Index("ix_plan_version_source_sha256", "source_sha256"),
    comment="Versions of mission plans (CRD text), with their approval trail.",
)

plan_check_table = Table(
    "plan_check",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "plan_version_id",
        Integer,
        ForeignKey("plan_version.id", ondelete="CASCADE"),
        nullable=False,
        index=True,
        comment="checked version",
    ),
    Column("status", String(16), nullable=False, comment="the version's status when checked"),
    Column("result", JSON, comment="check summary"),
    Column("checked_at", UtcDateTime, nullable=False, comment="when"),
    Column("checked_by", String, comment="who asked"),
    comment="Every deconfliction check of a plan version.",
)


def plan_listing(conn: Connection) -> list[tuple[Row[Any], list[Row[Any]]]]:
    """Every plan (its ``plan`` columns) in order of id, each with its versions in order of
    number: their ``id``, ``version``, ``status`` and ``classification`` (no content), read
    in two queries (not one per plan)."""
    p, v = plan_table, plan_version_table
    plans = conn.execute(select(p).order_by(p.c.id)).all()
    versions: dict[int, list[Row[Any]]] = {r.id: [] for r in plans}
    stmt = select(v.c.plan_id, v.c.id, v.c.version, v.c.status, v.c.classification).order_by(
        v.c.plan_id, v.c.version
    )
    for r in conn.execute(stmt):
        found = versions.get(r.plan_id)
        if found is not None:  # versions of a plan added after the first query are left out
            found.append(r)
    return [(r, versions[r.id]) for r in plans]


def plan_summary(plan: Any, versions: Sequence[Any]) -> dict[str, Any]:
    """A plan as plain JSON-able values: its columns and its newest and newest approved
    version numbers. ``plan`` and ``versions`` (in order of number) are rows with the columns'
    names as attributes: those of :func:`plan_listing` or the ORM's ``PlanRow`` and its
    ``versions``."""
    last = versions[-1] if versions else None
    approved = [x.version for x in versions if x.status == PlanStatus.APPROVED]
    return {
        "plan_id": plan.id,
        "plan_key": plan.plan_key,
        "name": plan.name,
        "mission_number": plan.mission_number,
        "created_at": plan.created_at,
        "created_by": plan.created_by,
        "latest_version": last.version if last else None,
        "latest_status": last.status if last else None,
        "approved_version": approved[-1] if approved else None,
    }


def no_plan(plan_id: int) -> StoreError:
    """The error for a plan id that is not in the database."""
    return StoreError(f"no plan {plan_id}", field="plan_id", rule="plan exists", got=plan_id)


def read_plan(conn: Connection, plan_id: int) -> Row[Any]:
    """The ``plan`` columns of plan ``plan_id``; :class:`StoreError` when there is none."""
    row = conn.execute(select(plan_table).where(plan_table.c.id == plan_id)).first()
    if row is None:
        raise no_plan(plan_id)
    return row


def plan_versions(conn: Connection, plan_id: int) -> list[Row[Any]]:
    """Every version of a plan in order of number, each column but ``content``."""
    v = plan_version_table
    cols = [c for c in v.c if c.key != "content"]
    return list(conn.execute(select(*cols).where(v.c.plan_id == plan_id).order_by(v.c.version)))


def version_select(
    what: Any, plan_id: int, version: int | None = None, *, status: str | None = None
) -> Select[Any]:
    """The query of version ``version`` of a plan, or of its newest (with ``status``, when
    given): a select of ``what``, the table :data:`plan_version_table` (Core rows) or the ORM
    class mapped onto it (objects)."""
    v = plan_version_table.c
    q = select(what).where(v.plan_id == plan_id)
    if version is not None:
        q = q.where(v.version == version)
    if status is not None:
        q = q.where(v.status == status)
    return q.order_by(v.version.desc()).limit(1)


def no_version(plan_id: int, version: int | None, status: str | None = None) -> StoreError:
    """The error when :func:`version_select` finds no row."""
    what = f"version {version}" if version is not None else "version"
    if status:
        what = f"{status} {what}"
    return StoreError(
        f"plan {plan_id} has no {what}", field="version", rule="version exists", got=version
    )


def read_version(
    conn: Connection, plan_id: int, version: int | None = None, *, status: str | None = None
) -> Row[Any]:
    """Version ``version`` of a plan (every column), or its newest (with ``status``); a
    :class:`StoreError` names the missing plan, else the missing version."""
    read_plan(conn, plan_id)
    row = conn.execute(version_select(plan_version_table, plan_id, version, status=status)).first()
    if row is None:
        raise no_version(plan_id, version, status)
    return row


def verify_content(row: Any) -> None:
    """Refuse a version (a row with ``content``, ``content_sha256``, ``plan_id`` and
    ``version``) whose content no longer matches its recorded hash."""
    got = content_hash(row.content)
    if got != row.content_sha256:
        raise StoreError(
            f"plan {row.plan_id} version {row.version}: content does not match its recorded "
            "SHA-256 (changed outside the gateway?)",
            field="content_sha256",
            rule="a submitted version is immutable",
            expected=row.content_sha256,
            got=got,
        )


def merged_authors(earlier: Sequence[str] | None, author: str) -> list[str]:
    """``earlier`` authors (empty names dropped) and ``author``, once."""
    out = [a for a in (earlier or []) if a]
    if author not in out:
        out.append(author)
    return out


def version_authors(row: Any) -> list[str]:
    """Everyone who created or revised the version's content (at least its author)."""
    return merged_authors(row.authors, row.author)


def version_summary(row: Any) -> dict[str, Any]:
    """A version as plain JSON-able values (content left out): a row of
    :func:`plan_versions` or the ORM's ``PlanVersionRow``."""
    return {
        "version": row.version,
        "status": row.status,
        "content_sha256": row.content_sha256,
        "source_format": row.source_format,
        "author": row.author,
        "authors": version_authors(row),
        "created_at": row.created_at,
        "submitted_by": row.submitted_by,
        "submitted_at": row.submitted_at,
        "approved_by": row.approved_by,
        "approved_at": row.approved_at,
        "rejected_by": row.rejected_by,
        "rejected_at": row.rejected_at,
        "reason": row.reason,
        "notes": row.notes or [],
        "check": row.check_result,
        "checked_at": row.checked_at,
        "sealed": row.approval_seal is not None,
        "import_losses": row.import_losses or [],
        "source_sha256": row.source_sha256,
    }


__all__ = [
    "PLAN_STATUSES",
    "PlanStatus",
    "content_hash",
    "merged_authors",
    "no_plan",
    "no_version",
    "plan_check_table",
    "plan_listing",
    "plan_summary",
    "plan_table",
    "plan_version_table",
    "plan_versions",
    "read_plan",
    "read_version",
    "verify_content",
    "version_authors",
    "version_select",
    "version_summary",
]
