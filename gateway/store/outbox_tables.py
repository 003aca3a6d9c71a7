"""The tables of the event feed in SQLAlchemy Core: the transactional outbox and the users'
clearances for it (migration ``db/versions/0009_outbox.py``).

``event_outbox`` gets one row per state change, written in the transaction of the change
(:func:`gateway.app.events.emit`); the relay publishes the rows in ``seq`` order and sets
``published_at``. ``user_clearance`` holds what a service user may read of the feed
(``GET /events``); a user without a row sees UNCLASSIFIED events only.

The ORM classes of :mod:`gateway.store.outbox` are mapped onto these tables; this module
imports no ``sqlalchemy.orm``, so the feed is read (``gateway events list``,
:func:`gateway.app.service_lists.read_feed`) without loading the ORM (start-up time, issue 12
§6).
"""

from __future__ import annotations

from sqlalchemy import JSON, BigInteger, Column, Index, Integer, String, Table, UniqueConstraint

from .schema import METADATA, UtcDateTime

#: BIGINT on PostgreSQL, INTEGER (the rowid alias, so it autoincrements) on SQLite.
_SEQ = BigInteger().with_variant(Integer(), "sqlite")

outbox_table = Table(
    "event_outbox",
    METADATA,
    Column("seq", _SEQ, primary_key=True, comment="order of the feed"),
    Column("event_id", String(36), nullable=False, comment="CloudEvents id (UUID)"),
    Column("type", String(64), nullable=False, comment="event type, e.g. plan.approved"),
    Column("subject", String(200), comment="what: plan/3, message/17"),
    Column("level", Integer, nullable=False, comment="classification level 0 (U) .. 4 (TS)"),
    Column("nats_subject", String(200), nullable=False, comment="NATS subject it goes to"),
    Column("at", UtcDateTime, nullable=False, comment="when the change happened"),
    Column("event", JSON, nullable=False, comment="the whole CloudEvent"),
    Column(
        "published_at",
        UtcDateTime,
        comment="when JetStream acknowledged it (NULL: still to send)",
    ),
    UniqueConstraint("event_id", name="uq_event_outbox_event_id"),
    Index("ix_event_outbox_pending", "published_at", "seq"),
    comment="Events of state changes, written with the change, relayed to NATS.",
)

user_clearance_table = Table(
    "user_clearance",
    METADATA,
    Column("user_name", String(128), primary_key=True, comment="user name"),
    Column("level", Integer, nullable=False, comment="highest level 0 (U) .. 4 (TS)"),
    Column("releasable_to", JSON, comment="nations / organisations the user belongs to"),
    Column("set_at", UtcDateTime, nullable=False, comment="when set"),
    Column("set_by", String, comment="who set it"),
    comment="What a service user may read of the event feed.",
)
