"""The event feed's ORM classes (the transactional outbox and the users' clearances for it),
mapped onto the Core tables of :mod:`gateway.store.outbox_tables` (migration
``db/versions/0009_outbox.py``).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy.orm import Mapped

from .base import Base
from .outbox_tables import outbox_table, user_clearance_table


class OutboxRow(Base):
    __table__ = outbox_table

    seq: Mapped[int]
    event_id: Mapped[str]
    type: Mapped[str]
    subject: Mapped[str | None]
    level: Mapped[int]
    nats_subject: Mapped[str]
    at: Mapped[datetime]
    event: Mapped[dict[str, Any]]
    published_at: Mapped[datetime | None]


class UserClearanceRow(Base):
    __table__ = user_clearance_table

    user_name: Mapped[str]
    level: Mapped[int]
    releasable_to: Mapped[list[str] | None]
    set_at: Mapped[datetime]
    set_by: Mapped[str | None]
