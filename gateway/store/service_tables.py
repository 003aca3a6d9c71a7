"""The tables of the gateway service in SQLAlchemy Core: users and API tokens, console
sessions, the audit trail, consumers, background jobs, inbox receipts, stored files, products
(migrations ``db/versions/0003_service.py`` ... ``0010_sessions.py``) and the registry of
vehicle links (``db/versions/0011_vehicle_links.py``).

The ORM classes of :mod:`gateway.store.service` are mapped onto these tables; this module
imports no ``sqlalchemy.orm``, so the listings of :mod:`gateway.app.service_lists` (``gateway
users list``, ``jobs list``, ``audit list`` ...) read them without loading the ORM (start-up
time, issue 12 §6).

Tokens are never stored: only the SHA-256 of a 256-bit random token (a preimage search on a
256-bit secret is out of reach, so a slow hash adds nothing). The audit trail is a hash chain
(each record holds the hash of the one before); ``audit_head`` holds the newest sequence number
and hash, and its single row is the lock that serialises appends on both databases.
"""

from __future__ import annotations

from enum import StrEnum

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    Column,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
)

from .schema import METADATA, UtcDateTime

ROLES = ("viewer", "planner", "approver", "operator", "admin")


class JobState(StrEnum):
    """State of a background job (column ``job.state``)."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


JOB_STATES: tuple[JobState, ...] = tuple(JobState)
ACTIVE_JOB_STATES: tuple[JobState, ...] = (JobState.QUEUED, JobState.RUNNING)
_ROLE_SQL = ", ".join(f"'{r}'" for r in ROLES)
_STATE_SQL = ", ".join(f"'{s}'" for s in JOB_STATES)


def _id() -> Column[int]:
    return Column("id", Integer, primary_key=True, comment="database id")


user_table = Table(
    "service_user",
    METADATA,
    _id(),
    Column("name", String(128), nullable=False, comment="user name (unique)"),
    Column(
        "role", String(16), nullable=False, comment="viewer, planner, approver, operator or admin"
    ),
    Column("active", Boolean, nullable=False, default=True, comment="false once disabled"),
    Column("created_at", UtcDateTime, nullable=False, comment="when it was added"),
    Column("created_by", String, comment="who added it"),
    UniqueConstraint("name", name="uq_service_user_name"),
    CheckConstraint(f"role IN ({_ROLE_SQL})", name="role"),
    comment="Users of the service API, with their role.",
)

token_table = Table(
    "api_token",
    METADATA,
    _id(),
    Column(
        "user_id",
        Integer,
        ForeignKey("service_user.id", ondelete="CASCADE"),
        nullable=False,
        index=True,
        comment="owner",
    ),
    Column("token_sha256", String(64), nullable=False, comment="SHA-256 (hex) of the token"),
    Column("prefix", String(16), nullable=False, comment="first characters, to name it"),
    Column("created_at", UtcDateTime, nullable=False, comment="when it was issued"),
    Column("revoked_at", UtcDateTime, comment="when revoked"),
    Column(
        "issued_by",
        String,
        comment="who minted it for the user (an admin reset, or who enrolled the user); the "
        "two-person rule treats the issuer as acting too",
    ),
    UniqueConstraint("token_sha256", name="uq_api_token_token_sha256"),
    comment="API tokens, stored as the SHA-256 of the token only.",
)

#: A sign-in session of the web console (migration ``db/versions/0010_sessions.py``).
session_table = Table(
    "console_session",
    METADATA,
    _id(),
    Column(
        "session_sha256",
        String(64),
        nullable=False,
        comment="SHA-256 (hex) of the session cookie's value",
    ),
    Column(
        "user_id",
        Integer,
        ForeignKey("service_user.id", ondelete="CASCADE"),
        nullable=False,
        index=True,
        comment="who signed in",
    ),
    Column(
        "token_id",
        Integer,
        ForeignKey("api_token.id", ondelete="CASCADE"),
        nullable=False,
        index=True,
        comment="the API token signed in with: its revocation ends the session",
    ),
    Column("created_at", UtcDateTime, nullable=False, comment="when signed in"),
    Column(
        "last_seen_at",
        UtcDateTime,
        nullable=False,
        comment="last request (kept to a minute or so): the idle timeout",
    ),
    Column("expires_at", UtcDateTime, nullable=False, comment="when it ends whatever the activity"),
    Column("ended_at", UtcDateTime, comment="when ended"),
    Column("ended_reason", String(16), comment="signed-out, revoked, replaced"),
    UniqueConstraint("session_sha256", name="uq_console_session_session_sha256"),
    comment="Console sign-in sessions, stored as the SHA-256 of the cookie only.",
)

audit_head_table = Table(
    "audit_head",
    METADATA,
    Column("id", Integer, primary_key=True, comment="always 1"),
    Column("seq", Integer, nullable=False, comment="sequence number of the newest record"),
    Column("hash", String(64), nullable=False, comment="hash of the newest record"),
    comment="Newest audit sequence number and hash (one row, id 1).",
)

audit_table = Table(
    "audit_record",
    METADATA,
    _id(),
    Column("seq", Integer, nullable=False, comment="1, 2, ... without gaps"),
    Column("at", UtcDateTime, nullable=False, comment="when (UTC)"),
    Column("actor", String, nullable=False, comment="who (user name, or system)"),
    Column("action", String(64), nullable=False, comment="what: message.stored, plan.approved"),
    Column("target", String, comment="on what: plan:3, message:17"),
    Column("outcome", String(16), nullable=False, comment="ok, refused or failed"),
    Column("details", JSON, comment="further facts"),
    Column("prev_hash", String(64), nullable=False, comment="hash of the previous record"),
    Column("hash", String(64), nullable=False, comment="SHA-256 of this record's fields"),
    UniqueConstraint("seq", name="uq_audit_record_seq"),
    Index("ix_audit_record_action", "action"),
    Index("ix_audit_record_actor", "actor"),
    comment="Audit trail: a hash chain of every state change.",
)

consumer_table = Table(
    "consumer",
    METADATA,
    _id(),
    Column("name", String(128), nullable=False, comment="consumer name (unique)"),
    Column("clearance", String(16), nullable=False, comment="highest level it may receive"),
    Column(
        "releasability", JSON, comment="nations / organisations it belongs to (REL TO matching)"
    ),
    Column("endpoint", String, comment="where products go (URL)"),
    Column("created_at", UtcDateTime, nullable=False, comment="when registered"),
    UniqueConstraint("name", name="uq_consumer_name"),
    comment="C4I systems that receive products, with their clearance.",
)

job_table = Table(
    "job",
    METADATA,
    _id(),
    Column("kind", String(32), nullable=False, comment="upload, klv-insert, publish ..."),
    Column("state", String(16), nullable=False, comment="queued ... succeeded / failed"),
    Column("params", JSON, comment="what was asked"),
    Column("exclusive_key", String, comment="at most one active job per key (e.g. upload:plan:3)"),
    Column("progress", Float, nullable=False, default=0.0, comment="0 .. 1"),
    Column("message", Text, comment="last progress note"),
    Column("result", JSON, comment="outcome"),
    Column("error", JSON, comment="error, when failed"),
    Column("cancel_requested", Boolean, nullable=False, default=False, comment="cancel?"),
    Column("owner", String, nullable=False, comment="who started it"),
    Column("instance", String, comment="service instance running it"),
    Column("created_at", UtcDateTime, nullable=False, comment="when asked"),
    Column("started_at", UtcDateTime, comment="when started"),
    Column("finished_at", UtcDateTime, comment="when finished"),
    CheckConstraint(f"state IN ({_STATE_SQL})", name="state"),
    Index("ix_job_state", "state"),
    Index("ix_job_exclusive_key", "exclusive_key"),
    comment="Background jobs (uploads, video) with progress.",
)

inbox_receipt_table = Table(
    "inbox_receipt",
    METADATA,
    _id(),
    Column("file_name", String, nullable=False, comment="name in the inbox"),
    Column("sha256", String(64), nullable=False, comment="SHA-256 of the file"),
    Column("size_bytes", Integer, nullable=False, comment="file size"),
    Column("outcome", String(16), nullable=False, comment="processed or failed"),
    Column("moved_to", String, nullable=False, comment="where the file went"),
    Column("results", JSON, comment="per message"),
    Column("received_at", UtcDateTime, nullable=False, comment="when ingested"),
    Index("ix_inbox_receipt_sha256", "sha256"),
    comment="Files taken from the inbox folder and what became of them.",
)

# --------------------------------------------------------------------------- markings (0007)

consumer_endpoint_table = Table(
    "consumer_endpoint",
    METADATA,
    _id(),
    Column(
        "consumer_id",
        Integer,
        ForeignKey("consumer.id", ondelete="CASCADE"),
        nullable=False,
        index=True,
        comment="the consumer",
    ),
    Column("url", String(500), nullable=False, comment="udp://HOST:PORT, normalised"),
    UniqueConstraint("consumer_id", "url", name="uq_consumer_endpoint_consumer_id"),
    comment="Where a consumer's products may go: a publish goes to one of these only.",
)

stored_file_table = Table(
    "stored_file",
    METADATA,
    _id(),
    Column("name", String(200), nullable=False, comment="name in files/ (never reused)"),
    Column("sha256", String(64), nullable=False, comment="SHA-256 (hex) of the bytes"),
    Column("size_bytes", Integer, nullable=False, comment="file size"),
    Column("declared", JSON, comment="marking declared by the sender"),
    Column("embedded", JSON, comment="marking found in the bytes (ST 0102 of a transport stream)"),
    Column("known", JSON, comment="marking of the known product with these bytes"),
    Column(
        "classification",
        JSON,
        comment="the file's marking: the highest of the three; NULL = undeclared",
    ),
    Column("stored_at", UtcDateTime, nullable=False, comment="when stored"),
    Column("stored_by", String, comment="who stored it"),
    UniqueConstraint("name", name="uq_stored_file_name"),
    Index("ix_stored_file_sha256", "sha256"),
    comment="Files put into the service (POST /files), with their marking.",
)

product_table = Table(
    "product",
    METADATA,
    _id(),
    Column("sha256", String(64), nullable=False, comment="SHA-256 (hex) of the bytes"),
    Column("kind", String(32), nullable=False, comment="job-output, recording or export"),
    Column("origin", String(300), nullable=False, comment="job:3/v_klv.ts, plan:1/v2.kml"),
    Column("classification", JSON, nullable=False, comment="its marking"),
    Column("created_at", UtcDateTime, nullable=False, comment="when made"),
    UniqueConstraint("sha256", "origin", name="uq_product_sha256"),
    comment="Products the service made (job outputs, recordings, exports) by SHA-256.",
)

# --------------------------------------------------------------------------- vehicle links (0011)

#: a DLI ID (Source / Destination ID, 32 bits): BIGINT on PostgreSQL (its INTEGER is signed)
_DLI_ID = BigInteger().with_variant(Integer(), "sqlite")

#: A registered vehicle link: where an upload goes, by name (gateway/app/vehicles.py).
vehicle_link_table = Table(
    "vehicle_link",
    METADATA,
    _id(),
    Column("name", String(128), nullable=False, comment="link name (unique, never reused)"),
    Column("vsm", String(500), nullable=False, comment="udp://HOST:PORT of the VSM, normalised"),
    Column("vsm_id", _DLI_ID, comment="the VSM's DLI ID (NULL: the default 0x1B000001)"),
    Column("cucs_id", _DLI_ID, comment="our DLI ID towards it (NULL: the default 0x1B200001)"),
    Column("description", String(500), comment="what it is, for people"),
    Column(
        "enabled",
        Boolean,
        nullable=False,
        default=True,
        comment="false once disabled: no upload goes to it",
    ),
    Column("created_at", UtcDateTime, nullable=False, comment="when registered"),
    Column("created_by", String(128), nullable=False, comment="who registered it"),
    Column("disabled_at", UtcDateTime, comment="when disabled"),
    Column("disabled_by", String(128), comment="who disabled it"),
    UniqueConstraint("name", name="uq_vehicle_link_name"),
    CheckConstraint("vsm_id IS NULL OR (vsm_id >= 0 AND vsm_id <= 4294967295)", name="vsm_id"),
    CheckConstraint("cucs_id IS NULL OR (cucs_id >= 0 AND cucs_id <= 4294967295)", name="cucs_id"),
    comment="Vehicle links (VSM addresses and DLI IDs) an upload may go to, by name.",
)
