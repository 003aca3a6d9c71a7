"""Received messages as ORM classes, mapped onto the Core tables of
:mod:`gateway.store.message_tables`: every message as received, rejections, references, raw
sets.

Nothing received is dropped: a message that was taken is a :class:`MessageRow` (raw text, its
SHA-256, the MSGID fields, markings, status and warnings); a message that was not is a
:class:`RejectionRow` holding the raw text and the errors. References between messages (an
ATO's REF to its ACO) are :class:`MessageReferenceRow`; every set the database does not model
as columns is kept verbatim as a :class:`RawSetRow`.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy import Index, func
from sqlalchemy.orm import Mapped, relationship

from .base import Base
from .message_tables import (
    CURRENT_STATUSES,
    MESSAGE_STATUSES,
    MessageKind,
    MessageStatus,
    message_reference_table,
    message_rejection_table,
    message_table,
    raw_set_table,
)

if TYPE_CHECKING:
    from .airspaces import AirspaceRow
    from .tasking import MissionRow, TaskingUnitRow


class MessageRow(Base):
    """One received message that was taken, as received plus its MSGID and markings."""

    __table__ = message_table

    id: Mapped[int]
    sha256: Mapped[str]
    source: Mapped[str | None]
    start_line: Mapped[int | None]
    raw_text: Mapped[str]
    size_bytes: Mapped[int]
    kind: Mapped[str]
    identifier: Mapped[str]
    originator: Mapped[str]
    serial: Mapped[str | None]
    month: Mapped[str | None]
    qualifier: Mapped[str | None]
    qualifier_serial: Mapped[int | None]
    exercise: Mapped[str | None]
    operation: Mapped[str | None]
    classification_marking: Mapped[str | None]
    classification_level: Mapped[str | None]
    classification: Mapped[dict[str, Any] | None]
    acknowledge: Mapped[bool]
    period_start: Mapped[datetime | None]
    period_end: Mapped[datetime | None]
    as_of: Mapped[datetime | None]
    area: Mapped[str | None]
    area_serial: Mapped[str | None]
    datum: Mapped[str | None]
    general_text: Mapped[list[Any] | None]
    received_at: Mapped[datetime]
    status: Mapped[str]
    status_changed_at: Mapped[datetime | None]
    warnings: Mapped[list[Any]]
    supersedes_id: Mapped[int | None]
    superseded_by_id: Mapped[int | None]
    corrects_id: Mapped[int | None]

    references: Mapped[list[MessageReferenceRow]] = relationship(
        back_populates="message",
        cascade="all, delete-orphan",
        order_by="MessageReferenceRow.seq",
        foreign_keys="MessageReferenceRow.message_id",
    )

    raw_sets: Mapped[list[RawSetRow]] = relationship(
        primaryjoin="and_(RawSetRow.message_id == MessageRow.id, RawSetRow.mission_id.is_(None),"
        " RawSetRow.airspace_id.is_(None))",
        order_by="RawSetRow.seq",
        viewonly=True,
    )

    units: Mapped[list[TaskingUnitRow]] = relationship(
        back_populates="message", cascade="all, delete-orphan", order_by="TaskingUnitRow.seq"
    )

    missions: Mapped[list[MissionRow]] = relationship(
        back_populates="message", cascade="all, delete-orphan", order_by="MissionRow.seq"
    )

    airspaces: Mapped[list[AirspaceRow]] = relationship(
        back_populates="message", cascade="all, delete-orphan", order_by="AirspaceRow.seq"
    )

    @property
    def is_current(self) -> bool:
        return self.status in CURRENT_STATUSES


class RejectionRow(Base):
    """Input that was not taken, with the raw text and the errors: nothing received is lost."""

    __table__ = message_rejection_table

    id: Mapped[int]
    received_at: Mapped[datetime]
    source: Mapped[str | None]
    start_line: Mapped[int | None]
    sha256: Mapped[str]
    raw_text: Mapped[str]
    truncated: Mapped[bool]
    size_bytes: Mapped[int]
    identifier: Mapped[str | None]
    originator: Mapped[str | None]
    serial: Mapped[str | None]
    errors: Mapped[list[Any]]


class MessageReferenceRow(Base):
    """A REF set of a message, resolved to the referenced message when it is in the database."""

    __table__ = message_reference_table

    id: Mapped[int]
    message_id: Mapped[int]
    seq: Mapped[int]
    serial_letter: Mapped[str | None]
    message_type: Mapped[str | None]
    originator: Mapped[str | None]
    dtg: Mapped[str | None]
    serial: Mapped[str | None]
    special_notation: Mapped[str | None]
    raw: Mapped[str]
    referenced_message_id: Mapped[int | None]

    message: Mapped[MessageRow] = relationship(
        back_populates="references", foreign_keys="MessageReferenceRow.message_id"
    )


class RawSetRow(Base):
    """One set kept verbatim, owned by its message and, when inside one, a mission or airspace."""

    __table__ = raw_set_table

    id: Mapped[int]
    message_id: Mapped[int]
    mission_id: Mapped[int | None]
    airspace_id: Mapped[int | None]
    seq: Mapped[int]
    set_id: Mapped[str]
    fields: Mapped[list[str]]
    text: Mapped[str]
    line: Mapped[int | None]


# The dangling REFs a new message may resolve (see lifecycle.resolve_references): looked up by
# the referenced type (any case), originator and serial among the REFs not yet resolved. A
# partial expression index keeps the look-up independent of how many REFs stay dangling
# (REFs to messages never received accumulate). Declared here, with the ORM classes, not
# in gateway.store.message_tables: its PostgreSQL option loads SQLAlchemy's PostgreSQL dialect
# (about 0.05 s), which a read-only command on SQLite does not need (issue 12 §6).
_ref = message_reference_table.c
Index(
    "ix_message_reference_dangling",
    func.upper(_ref.message_type),
    _ref.originator,
    _ref.serial,
    sqlite_where=_ref.referenced_message_id.is_(None),
    postgresql_where=_ref.referenced_message_id.is_(None),
)

# The tables MessageRow's relationships name by string: importing this module (or either of
# them, which import it) loads all three, so that the mappers configure without the package
# importing everything (gateway.store loads its names lazily).
from . import airspaces, tasking  # noqa: E402, F401

__all__ = [
    "CURRENT_STATUSES",
    "MESSAGE_STATUSES",
    "MessageKind",
    "MessageReferenceRow",
    "MessageRow",
    "MessageStatus",
    "RawSetRow",
    "RejectionRow",
]
