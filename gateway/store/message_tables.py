"""The tables of received messages in SQLAlchemy Core: every message as received, rejections,
references, raw sets.

Nothing received is dropped: a message that was taken is a ``message`` row (raw text, its
SHA-256, the MSGID fields, markings, status and warnings); a message that was not is a
``message_rejection`` row holding the raw text and the errors. References between messages (an
ATO's REF to its ACO) are ``message_reference`` rows; every set the database does not model as
columns is kept verbatim as a ``raw_set`` row.

The ORM classes of :mod:`gateway.store.messages` are mapped onto these tables; this module
imports no ``sqlalchemy.orm``, so ``gateway db messages`` and ``db rejections`` read them without
loading the ORM (start-up time, issue 12 §6).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    Column,
    ForeignKey,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
    func,
    select,
)
from sqlalchemy.engine import Connection, Row

from .schema import METADATA, UtcDateTime

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

#: ids per query of the rows under a list of messages
_CHUNK = 500


class MessageStatus(StrEnum):
    """Status of a stored message. ``stored``: in force; ``amended``: in force and changed
    since first receipt (it replaced an earlier version, or a MSGCORRCANX corrected it);
    ``superseded``: replaced by a later version (kept, still queryable); ``cancelled``:
    cancelled by a MSGCORRCANX; ``rejected``: kept for the record, not in force (ingest puts
    rejected input in ``message_rejection`` instead). The column holds the value text."""

    STORED = "stored"
    AMENDED = "amended"
    SUPERSEDED = "superseded"
    CANCELLED = "cancelled"
    REJECTED = "rejected"


class MessageKind(StrEnum):
    """What a stored message decoded to (column ``message.kind``)."""

    ATO = "ato"
    ACO = "aco"
    AIRTASK = "airtask"
    GENERIC = "generic"


#: Every message status, in the order of :class:`MessageStatus`.
MESSAGE_STATUSES: tuple[MessageStatus, ...] = tuple(MessageStatus)
#: The statuses of a message that is in force.
CURRENT_STATUSES: tuple[MessageStatus, ...] = (MessageStatus.STORED, MessageStatus.AMENDED)


def _in(values: tuple[str, ...]) -> str:
    return ", ".join(f"'{v}'" for v in values)


#: One received message that was taken, as received plus its MSGID and markings.
message_table = Table(
    "message",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "sha256",
        String(64),
        nullable=False,
        comment="SHA-256 (hex) of the raw text as received; one row per text",
    ),
    Column("source", String, comment="where the text came from (file path, peer, upload name)"),
    Column("start_line", Integer, comment="1-based line of the message's first line in its source"),
    Column("raw_text", Text, nullable=False, comment="the message text exactly as received"),
    Column("size_bytes", Integer, nullable=False, comment="UTF-8 size of raw_text"),
    Column(
        "kind", String, nullable=False, comment="what it decoded to: ato, aco, airtask or generic"
    ),
    Column("identifier", String, nullable=False, comment="MSGID f1: ATO, ACO, MISREP ..."),
    Column("originator", String, nullable=False, comment="MSGID f2 originator"),
    Column("serial", String, comment="MSGID f3 message serial"),
    Column("month", String, comment="MSGID f4 month name"),
    Column("qualifier", String, comment="MSGID f5 qualifier: INI, CHG, UPD, AMP ..."),
    Column("qualifier_serial", Integer, comment="MSGID f6 serial number of the qualifier"),
    Column("exercise", String, comment="EXER f1 nickname"),
    Column("operation", String, comment="OPER f1 codeword"),
    Column(
        "classification_marking",
        String,
        comment="classification marking exactly as found in the message",
    ),
    Column(
        "classification_level",
        String,
        comment="parsed level: UNCLASSIFIED, RESTRICTED, CONFIDENTIAL, SECRET ...",
    ),
    Column(
        "classification",
        JSON,
        comment="the whole parsed marking: level, marking, releasable_to, caveats, system",
    ),
    Column(
        "acknowledge",
        Boolean,
        default=False,
        nullable=False,
        comment="AKNLDG/YES: the sender asks for acknowledgement",
    ),
    Column("period_start", UtcDateTime, comment="TIMEFRAM/PERIOD start (UTC)"),
    Column("period_end", UtcDateTime, comment="TIMEFRAM/PERIOD end (UTC)"),
    Column("as_of", UtcDateTime, comment="TIMEFRAM ASOF (UTC)"),
    Column("area", String, comment="ACOID f1 name of the area of validity"),
    Column("area_serial", String, comment="ACOID f2 ACO serial"),
    Column("datum", String, comment="GEODATUM of the message"),
    Column("general_text", JSON, comment="GENTEXT sections as [heading, text] pairs"),
    Column("received_at", UtcDateTime, nullable=False, comment="when it was received"),
    Column(
        "status",
        String,
        default="stored",
        nullable=False,
        comment="stored, amended, superseded, cancelled, rejected",
    ),
    Column("status_changed_at", UtcDateTime, comment="when status last changed after receipt"),
    Column(
        "warnings",
        JSON,
        default=list,
        nullable=False,
        comment="warnings of lenient parsing and of ingest, as objects",
    ),
    Column(
        "supersedes_id",
        Integer,
        ForeignKey("message.id", ondelete="SET NULL"),
        comment="the earlier version this CHG/UPD/AMP message amends or replaces",
    ),
    Column(
        "superseded_by_id",
        Integer,
        ForeignKey("message.id", ondelete="SET NULL"),
        comment="the later version that replaced this one",
    ),
    Column(
        "corrects_id",
        Integer,
        ForeignKey("message.id", ondelete="SET NULL"),
        comment="for MSGCORRCANX: the message it corrects or cancels",
    ),
    UniqueConstraint("sha256", name="uq_message_sha256"),
    CheckConstraint(f"status IN ({_in(MESSAGE_STATUSES)})", name="status"),
    Index("ix_message_key", "identifier", "originator", "serial"),
    Index("ix_message_status", "status"),
    comment="Every message the gateway took, with its raw text and MSGID fields.",
)


#: Input that was not taken, with the raw text and the errors: nothing received is lost.
message_rejection_table = Table(
    "message_rejection",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column("received_at", UtcDateTime, nullable=False, comment="when it was received"),
    Column("source", String, comment="where it came from"),
    Column("start_line", Integer, comment="1-based line of the message's first line in its source"),
    Column("sha256", String(64), nullable=False, comment="SHA-256 (hex) of the full input"),
    Column(
        "raw_text",
        Text,
        nullable=False,
        comment="the text as received (only its head when over the size limit)",
    ),
    Column(
        "truncated",
        Boolean,
        default=False,
        nullable=False,
        comment="true when raw_text holds only the head of the input",
    ),
    Column("size_bytes", Integer, nullable=False, comment="size of the full input in bytes"),
    Column("identifier", String, comment="MSGID f1 when readable"),
    Column("originator", String, comment="MSGID f2 when readable"),
    Column("serial", String, comment="MSGID f3 when readable"),
    Column("errors", JSON, nullable=False, comment="the errors, as GatewayError.to_dict() objects"),
    Index("ix_message_rejection_sha256", "sha256"),
    comment="Received input that was rejected, with its raw text and errors.",
)


#: A REF set of a message, resolved to the referenced message when it is in the database.
message_reference_table = Table(
    "message_reference",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "message_id",
        Integer,
        ForeignKey("message.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="the referring message",
    ),
    Column("seq", Integer, nullable=False, comment="order of the REF set in the message"),
    Column("serial_letter", String, comment="REF f1 (A, B ...)"),
    Column(
        "message_type",
        String,
        comment="REF f2 type of the referenced message or document (ACO, DOC ...)",
    ),
    Column("originator", String, comment="REF f3 originator"),
    Column("dtg", String, comment="REF f4 date-time as written"),
    Column("serial", String, comment="REF f5 serial number"),
    Column("special_notation", String, comment="REF f6"),
    Column("raw", Text, default="", nullable=False, comment="the REF set as received"),
    Column(
        "referenced_message_id",
        Integer,
        ForeignKey("message.id", ondelete="SET NULL"),
        index=True,
        comment="the referenced message when it is in the database",
    ),
    Index("ix_message_reference_target", "message_type", "originator"),
    comment="REF sets: what a message refers to (an ATO's REF to its ACO).",
)


#: One set kept verbatim, owned by its message and, when inside one, a mission or airspace.
raw_set_table = Table(
    "raw_set",
    METADATA,
    Column("id", Integer, primary_key=True, comment="database id"),
    Column(
        "message_id",
        Integer,
        ForeignKey("message.id", ondelete="CASCADE"),
        index=True,
        nullable=False,
        comment="owning message",
    ),
    Column(
        "mission_id",
        Integer,
        ForeignKey("mission.id", ondelete="CASCADE"),
        index=True,
        comment="owning mission",
    ),
    Column(
        "airspace_id",
        Integer,
        ForeignKey("airspace.id", ondelete="CASCADE"),
        index=True,
        comment="owning airspace",
    ),
    Column("seq", Integer, nullable=False, comment="order within its owner"),
    Column("set_id", String, nullable=False, comment="set identifier (AMSNDAT, ...)"),
    Column("fields", JSON, nullable=False, comment="the set's fields as text"),
    Column("text", Text, default="", nullable=False, comment="the set as received"),
    Column("line", Integer, comment="1-based source line of the set"),
    comment="Sets kept verbatim (every set of a mission, for example).",
)


# --------------------------------------------------------------------------- listings


@dataclass(frozen=True, slots=True)
class MessageListed:
    """A stored message as :func:`message_listing` reads it: its ``message`` row (every column
    but ``raw_text``), its REF rows in order, and how many missions and airspaces it holds."""

    row: Any  # a Row of the message columns and the two counts
    references: list[Row[Any]]
    mission_count: int
    airspace_count: int


def message_listing(
    conn: Connection | Session,
    *,
    message_id: int | None = None,
    identifier: str | None = None,
    status: str | None = None,
    limit: int | None = None,
) -> list[MessageListed]:
    """The stored messages in order of id (message ``message_id``, of MSGID ``identifier``, any
    case, and ``status`` when given; the first ``limit``), each with its references and its mission and airspace
    counts, in two queries (not one per message). ``conn`` a connection, or an ORM session
    (whose pending changes are then flushed first, as its own queries do)."""
    from .airspace_tables import airspace_table
    from .tasking_tables import mission_table

    m, ref = message_table, message_reference_table
    n_missions = (
        select(func.count())
        .where(mission_table.c.message_id == m.c.id)
        .scalar_subquery()
        .label("mission_count")
    )
    n_airspaces = (
        select(func.count())
        .where(airspace_table.c.message_id == m.c.id)
        .scalar_subquery()
        .label("airspace_count")
    )
    cols = [c for c in m.c if c.name != "raw_text"]
    stmt = select(*cols, n_missions, n_airspaces)
    if message_id is not None:
        stmt = stmt.where(m.c.id == message_id)
    if identifier:
        stmt = stmt.where(m.c.identifier == identifier.upper())
    if status:
        stmt = stmt.where(m.c.status == status)
    stmt = stmt.order_by(m.c.id)
    if limit:
        stmt = stmt.limit(limit)
    rows = conn.execute(stmt).all()
    refs: dict[int, list[Row[Any]]] = {r.id: [] for r in rows}
    ids = list(refs)
    for i in range(0, len(ids), _CHUNK):
        chunk = ids[i : i + _CHUNK]
        q = select(ref).where(ref.c.message_id.in_(chunk)).order_by(ref.c.message_id, ref.c.seq)
        for r in conn.execute(q):
            refs[r.message_id].append(r)
    return [MessageListed(r, refs[r.id], int(r.mission_count), int(r.airspace_count)) for r in rows]


def rejection_listing(conn: Connection | Session, *, limit: int | None = None) -> list[Row[Any]]:
    """The rejected inputs in order of id (the first ``limit``), every column."""
    t = message_rejection_table
    stmt = select(t).order_by(t.c.id)
    if limit:
        stmt = stmt.limit(limit)
    return list(conn.execute(stmt).all())
