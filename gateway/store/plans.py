"""Mission plans and their versions as ORM classes (mapped onto the Core tables of
:mod:`gateway.store.plan_tables`), and the rules that guard them.

A *plan* is one mission plan as it evolves; each change is a new *version* whose content is the
CRD XML text (the format STANAG 4586 uses for every transfer of a mission plan, seed
L16944-L16954) with its SHA-256. A version's status moves

    draft -> submitted -> approved | rejected

and never back. Once a version is submitted its content is frozen: the ORM refuses any change
to ``content``/``content_sha256`` of a version that is not a draft, and every read of a
submitted or approved version re-checks the hash (:func:`verify_content`). Rows are never
deleted by the gateway: the database keeps every version.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import event, inspect, select
from sqlalchemy.orm import Mapped, Session, relationship

from gateway.errors import StoreError

from .base import Base
from .plan_tables import (
    PlanStatus,
    content_hash,
    merged_authors,
    no_plan,
    no_version,
    plan_check_table,
    plan_table,
    plan_version_table,
    verify_content,
    version_authors,
    version_select,
)
from .plan_tables import version_summary as version_summary  # the rules on rows live there


class PlanRow(Base):
    """One mission plan: its identity and where it came from (table
    :data:`~gateway.store.plan_tables.plan_table`)."""

    __table__ = plan_table

    id: Mapped[int]
    plan_key: Mapped[str]
    name: Mapped[str | None]
    mission_number: Mapped[str | None]
    created_at: Mapped[datetime]
    created_by: Mapped[str]

    versions: Mapped[list[PlanVersionRow]] = relationship(
        back_populates="plan", order_by="PlanVersionRow.version", cascade="all, delete-orphan"
    )


class PlanVersionRow(Base):
    """One version of a plan: CRD content, its hash, and the approval trail (table
    :data:`~gateway.store.plan_tables.plan_version_table`)."""

    __table__ = plan_version_table

    id: Mapped[int]
    plan_id: Mapped[int]
    version: Mapped[int]
    status: Mapped[str]
    content: Mapped[str]
    content_sha256: Mapped[str]
    source_format: Mapped[str]
    notes: Mapped[list[str] | None]
    check_result: Mapped[dict[str, Any] | None]
    checked_at: Mapped[datetime | None]
    author: Mapped[str]
    created_at: Mapped[datetime]
    submitted_by: Mapped[str | None]
    submitted_at: Mapped[datetime | None]
    approved_by: Mapped[str | None]
    approved_at: Mapped[datetime | None]
    rejected_by: Mapped[str | None]
    rejected_at: Mapped[datetime | None]
    reason: Mapped[str | None]
    classification: Mapped[dict[str, Any] | None]
    authors: Mapped[list[str] | None]
    approval_seal: Mapped[str | None]
    import_losses: Mapped[list[dict[str, Any]] | None]
    source_sha256: Mapped[str | None]

    plan: Mapped[PlanRow] = relationship(back_populates="versions")


class PlanCheckRow(Base):
    """One deconfliction check of a version. A check of a submitted or approved version is
    stored here beside the version's frozen ``check_result``, never over it (table
    :data:`~gateway.store.plan_tables.plan_check_table`)."""

    __table__ = plan_check_table

    id: Mapped[int]
    plan_version_id: Mapped[int]
    status: Mapped[str]
    result: Mapped[dict[str, Any] | None]
    checked_at: Mapped[datetime]
    checked_by: Mapped[str | None]


@event.listens_for(PlanVersionRow, "before_update")
def _frozen_content(mapper: Any, connection: Any, target: PlanVersionRow) -> None:
    """A version that is not a draft keeps its content: refuse any change to it."""
    state = inspect(target)
    changed = [
        name for name in ("content", "content_sha256") if state.attrs[name].history.has_changes()
    ]
    status_hist = state.attrs["status"].history
    was = status_hist.deleted[0] if status_hist.deleted else target.status
    if was != PlanStatus.DRAFT and any(
        state.attrs[n].history.has_changes() for n in ("check_result", "checked_at", "authors")
    ):
        raise StoreError(
            f"plan {target.plan_id} version {target.version} is {was}: its check result and "
            "authors are frozen (a new check is stored beside it)",
            field="check_result",
            rule="a submitted version is immutable",
        )
    if not changed:
        return
    old_status = was
    if old_status != PlanStatus.DRAFT or target.status != PlanStatus.DRAFT:
        raise StoreError(
            f"plan {target.plan_id} version {target.version} is {old_status}: its content is "
            "immutable",
            field=changed[0],
            rule="a submitted version is immutable",
        )
    if content_hash(target.content) != target.content_sha256:
        raise StoreError(
            "content and content_sha256 disagree",
            field="content_sha256",
            rule="content hash",
        )


def now_utc() -> datetime:
    return datetime.now(UTC)


# --------------------------------------------------------------------------- repositories


def create_plan(
    session: Session,
    *,
    plan_key: str,
    author: str,
    name: str | None = None,
    mission_number: str | None = None,
    now: datetime | None = None,
) -> PlanRow:
    row = PlanRow(
        plan_key=plan_key,
        name=name,
        mission_number=mission_number,
        created_at=now or now_utc(),
        created_by=author,
    )
    session.add(row)
    session.flush()
    return row


def add_version(
    session: Session,
    plan: PlanRow,
    *,
    content: str,
    author: str,
    source_format: str,
    notes: list[str] | None = None,
    now: datetime | None = None,
    classification: dict[str, Any] | None = None,
    authors: list[str] | None = None,
    import_losses: list[dict[str, Any]] | None = None,
    source_sha256: str | None = None,
) -> PlanVersionRow:
    """A new draft version of ``plan`` (number = highest + 1), marked ``classification``
    (its effective marking, as :func:`gateway.app.dissemination.classification_json`).
    ``authors``: earlier authors of the content (a revision keeps them); ``author`` is added
    to them."""
    last = session.scalar(
        select(PlanVersionRow.version)
        .where(PlanVersionRow.plan_id == plan.id)
        .order_by(PlanVersionRow.version.desc())
        .limit(1)
    )
    row = PlanVersionRow(
        plan_id=plan.id,
        version=(last or 0) + 1,
        status=PlanStatus.DRAFT,
        content=content,
        content_sha256=content_hash(content),
        source_format=source_format,
        notes=list(notes) if notes else None,
        author=author,
        authors=merged_authors(authors, author),
        created_at=now or now_utc(),
        classification=classification,
        import_losses=import_losses,
        source_sha256=source_sha256,
    )
    session.add(row)
    session.flush()
    return row


def get_plan(session: Session, plan_id: int) -> PlanRow | None:
    return session.get(PlanRow, plan_id)


def require_plan(session: Session, plan_id: int) -> PlanRow:
    row = get_plan(session, plan_id)
    if row is None:
        raise no_plan(plan_id)
    return row


def find_source(session: Session, source_sha256: str) -> PlanVersionRow | None:
    """The first version imported from a file with this SHA-256, if any."""
    return session.scalars(
        select(PlanVersionRow)
        .where(PlanVersionRow.source_sha256 == source_sha256)
        .order_by(PlanVersionRow.id)
        .limit(1)
    ).first()


def get_version(
    session: Session, plan_id: int, version: int | None = None, *, status: str | None = None
) -> PlanVersionRow:
    """Version ``version`` of a plan, or its newest (with ``status``, when given)."""
    require_plan(session, plan_id)
    row = session.scalars(version_select(PlanVersionRow, plan_id, version, status=status)).first()
    if row is None:
        raise no_version(plan_id, version, status)
    return row


def _transition(row: PlanVersionRow, allowed: tuple[str, ...], to: str) -> None:
    if row.status not in allowed:
        raise StoreError(
            f"plan {row.plan_id} version {row.version} is already {to}"
            if row.status == to
            else f"plan {row.plan_id} version {row.version} is {row.status}: cannot become {to}",
            field="status",
            rule="draft -> submitted -> approved | rejected",
            expected=" or ".join(allowed),
            got=row.status,
        )


def submit_version(
    session: Session, row: PlanVersionRow, *, user: str, now: datetime | None = None
) -> PlanVersionRow:
    _transition(row, (PlanStatus.DRAFT,), PlanStatus.SUBMITTED)
    verify_content(row)
    row.status = PlanStatus.SUBMITTED
    row.submitted_by = user
    row.submitted_at = now or now_utc()
    session.flush()
    return row


def approve_version(
    session: Session,
    row: PlanVersionRow,
    *,
    user: str,
    allow_self_approval: bool = False,
    reason: str | None = None,
    now: datetime | None = None,
    issuers: tuple[str, ...] = (),
) -> PlanVersionRow:
    """Approve ``row``: refused when ``user`` (or whoever issued the token they act with,
    ``issuers``) is among the version's authors. The caller seals the approval.

    An approved version without a seal (approved before seals existed, or whose status was
    set in the database) can be approved again, by someone other than its authors naming
    its version and hash as for any approval: that approval is sealed."""
    legacy = row.status == PlanStatus.APPROVED and not row.approval_seal
    _transition(
        row,
        (PlanStatus.SUBMITTED, PlanStatus.APPROVED) if legacy else (PlanStatus.SUBMITTED,),
        PlanStatus.APPROVED,
    )
    verify_content(row)
    authors = version_authors(row)
    acting = [user] + [i for i in (issuers or ()) if i and i != user]
    among = [a for a in acting if a in authors]
    if not allow_self_approval and among:
        who = user if among[0] == user else f"{user} (token issued by {among[0]})"
        raise StoreError(
            f"{who} is among the authors of plan {row.plan_id} version {row.version} "
            f"({', '.join(authors)}) and cannot approve it",
            field="approved_by",
            rule="the approver must not be the author",
            expected=f"someone other than {', '.join(authors)}",
            got=user,
        )
    row.status = PlanStatus.APPROVED
    row.approved_by = user
    row.approved_at = now or now_utc()
    row.reason = reason
    session.flush()
    return row


def reject_version(
    session: Session,
    row: PlanVersionRow,
    *,
    user: str,
    reason: str | None = None,
    now: datetime | None = None,
) -> PlanVersionRow:
    _transition(row, (PlanStatus.SUBMITTED,), PlanStatus.REJECTED)
    verify_content(row)
    row.status = PlanStatus.REJECTED
    row.rejected_by = user
    row.rejected_at = now or now_utc()
    row.reason = reason
    session.flush()
    return row
