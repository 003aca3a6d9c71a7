"""The gateway service's ORM classes: users and API tokens, console sessions, the audit trail,
consumers, background jobs, inbox receipts, stored files, products and vehicle links, mapped
onto the Core tables of :mod:`gateway.store.service_tables` (which says what each holds).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy.orm import Mapped

from .base import Base
from .service_tables import (
    ACTIVE_JOB_STATES,
    JOB_STATES,
    ROLES,
    JobState,
    audit_head_table,
    audit_table,
    consumer_endpoint_table,
    consumer_table,
    inbox_receipt_table,
    job_table,
    product_table,
    session_table,
    stored_file_table,
    token_table,
    user_table,
    vehicle_link_table,
)


class UserRow(Base):
    __table__ = user_table

    id: Mapped[int]
    name: Mapped[str]
    role: Mapped[str]
    active: Mapped[bool]
    created_at: Mapped[datetime]
    created_by: Mapped[str | None]


class TokenRow(Base):
    __table__ = token_table

    id: Mapped[int]
    user_id: Mapped[int]
    token_sha256: Mapped[str]
    prefix: Mapped[str]
    created_at: Mapped[datetime]
    revoked_at: Mapped[datetime | None]
    issued_by: Mapped[str | None]


class SessionRow(Base):
    """A sign-in session of the web console (migration ``db/versions/0010_sessions.py``)."""

    __table__ = session_table

    id: Mapped[int]
    session_sha256: Mapped[str]
    user_id: Mapped[int]
    token_id: Mapped[int]
    created_at: Mapped[datetime]
    last_seen_at: Mapped[datetime]
    expires_at: Mapped[datetime]
    ended_at: Mapped[datetime | None]
    ended_reason: Mapped[str | None]


class AuditHeadRow(Base):
    __table__ = audit_head_table

    id: Mapped[int]
    seq: Mapped[int]
    hash: Mapped[str]


class AuditRow(Base):
    __table__ = audit_table

    id: Mapped[int]
    seq: Mapped[int]
    at: Mapped[datetime]
    actor: Mapped[str]
    action: Mapped[str]
    target: Mapped[str | None]
    outcome: Mapped[str]
    details: Mapped[dict[str, Any] | None]
    prev_hash: Mapped[str]
    hash: Mapped[str]


class ConsumerRow(Base):
    __table__ = consumer_table

    id: Mapped[int]
    name: Mapped[str]
    clearance: Mapped[str]
    releasability: Mapped[list[str] | None]
    endpoint: Mapped[str | None]
    created_at: Mapped[datetime]


class JobRow(Base):
    __table__ = job_table

    id: Mapped[int]
    kind: Mapped[str]
    state: Mapped[str]
    params: Mapped[dict[str, Any] | None]
    exclusive_key: Mapped[str | None]
    progress: Mapped[float]
    message: Mapped[str | None]
    result: Mapped[dict[str, Any] | None]
    error: Mapped[dict[str, Any] | None]
    cancel_requested: Mapped[bool]
    owner: Mapped[str]
    instance: Mapped[str | None]
    created_at: Mapped[datetime]
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]


class InboxReceiptRow(Base):
    __table__ = inbox_receipt_table

    id: Mapped[int]
    file_name: Mapped[str]
    sha256: Mapped[str]
    size_bytes: Mapped[int]
    outcome: Mapped[str]
    moved_to: Mapped[str]
    results: Mapped[list[dict[str, Any]] | None]
    received_at: Mapped[datetime]


class ConsumerEndpointRow(Base):
    __table__ = consumer_endpoint_table

    id: Mapped[int]
    consumer_id: Mapped[int]
    url: Mapped[str]


class StoredFileRow(Base):
    __table__ = stored_file_table

    id: Mapped[int]
    name: Mapped[str]
    sha256: Mapped[str]
    size_bytes: Mapped[int]
    declared: Mapped[dict[str, Any] | None]
    embedded: Mapped[dict[str, Any] | None]
    known: Mapped[dict[str, Any] | None]
    classification: Mapped[dict[str, Any] | None]
    stored_at: Mapped[datetime]
    stored_by: Mapped[str | None]


class ProductRow(Base):
    __table__ = product_table

    id: Mapped[int]
    sha256: Mapped[str]
    kind: Mapped[str]
    origin: Mapped[str]
    classification: Mapped[dict[str, Any]]
    created_at: Mapped[datetime]


class VehicleLinkRow(Base):
    """A registered vehicle link: where an upload goes, by name (gateway/app/vehicles.py)."""

    __table__ = vehicle_link_table

    id: Mapped[int]
    name: Mapped[str]
    vsm: Mapped[str]
    vsm_id: Mapped[int | None]
    cucs_id: Mapped[int | None]
    description: Mapped[str | None]
    enabled: Mapped[bool]
    created_at: Mapped[datetime]
    created_by: Mapped[str]
    disabled_at: Mapped[datetime | None]
    disabled_by: Mapped[str | None]


__all__ = [
    "ACTIVE_JOB_STATES",
    "JOB_STATES",
    "ROLES",
    "AuditHeadRow",
    "AuditRow",
    "ConsumerEndpointRow",
    "ConsumerRow",
    "InboxReceiptRow",
    "JobRow",
    "JobState",
    "ProductRow",
    "SessionRow",
    "StoredFileRow",
    "TokenRow",
    "UserRow",
    "VehicleLinkRow",
]
