"""service: users, api tokens, audit trail, consumers, jobs, inbox receipts

Revision ID: 0003_service
Revises: 0002_plans
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003_service"
down_revision: str | None = "0002_plans"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "audit_head",
        sa.Column("id", sa.Integer(), nullable=False, comment="always 1"),
        sa.Column(
            "seq", sa.Integer(), nullable=False, comment="sequence number of the newest record"
        ),
        sa.Column(
            "hash", sa.String(length=64), nullable=False, comment="hash of the newest record"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_audit_head")),
        comment="Newest audit sequence number and hash (one row, id 1).",
    )
    op.create_table(
        "audit_record",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="1, 2, ... without gaps"),
        sa.Column(
            "at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when (UTC)",
        ),
        sa.Column("actor", sa.String(), nullable=False, comment="who (user name, or system)"),
        sa.Column(
            "action",
            sa.String(length=64),
            nullable=False,
            comment="what: message.stored, plan.approved",
        ),
        sa.Column("target", sa.String(), nullable=True, comment="on what: plan:3, message:17"),
        sa.Column("outcome", sa.String(length=16), nullable=False, comment="ok, refused or failed"),
        sa.Column("details", sa.JSON(), nullable=True, comment="further facts"),
        sa.Column(
            "prev_hash", sa.String(length=64), nullable=False, comment="hash of the previous record"
        ),
        sa.Column(
            "hash", sa.String(length=64), nullable=False, comment="SHA-256 of this record's fields"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_audit_record")),
        sa.UniqueConstraint("seq", name="uq_audit_record_seq"),
        comment="Audit trail: a hash chain of every state change.",
    )
    with op.batch_alter_table("audit_record", schema=None) as batch_op:
        batch_op.create_index("ix_audit_record_action", ["action"], unique=False)
        batch_op.create_index("ix_audit_record_actor", ["actor"], unique=False)

    op.create_table(
        "consumer",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("name", sa.String(length=128), nullable=False, comment="consumer name (unique)"),
        sa.Column(
            "clearance",
            sa.String(length=16),
            nullable=False,
            comment="highest level it may receive",
        ),
        sa.Column(
            "releasability",
            sa.JSON(),
            nullable=True,
            comment="nations / organisations it belongs to (REL TO matching)",
        ),
        sa.Column("endpoint", sa.String(), nullable=True, comment="where products go (URL)"),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when registered",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_consumer")),
        sa.UniqueConstraint("name", name="uq_consumer_name"),
        comment="C4I systems that receive products, with their clearance.",
    )
    op.create_table(
        "inbox_receipt",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("file_name", sa.String(), nullable=False, comment="name in the inbox"),
        sa.Column("sha256", sa.String(length=64), nullable=False, comment="SHA-256 of the file"),
        sa.Column("size_bytes", sa.Integer(), nullable=False, comment="file size"),
        sa.Column("outcome", sa.String(length=16), nullable=False, comment="processed or failed"),
        sa.Column("moved_to", sa.String(), nullable=False, comment="where the file went"),
        sa.Column("results", sa.JSON(), nullable=True, comment="per message"),
        sa.Column(
            "received_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when ingested",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_inbox_receipt")),
        comment="Files taken from the inbox folder and what became of them.",
    )
    with op.batch_alter_table("inbox_receipt", schema=None) as batch_op:
        batch_op.create_index("ix_inbox_receipt_sha256", ["sha256"], unique=False)

    op.create_table(
        "job",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column(
            "kind", sa.String(length=32), nullable=False, comment="upload, klv-insert, publish ..."
        ),
        sa.Column(
            "state", sa.String(length=16), nullable=False, comment="queued ... succeeded / failed"
        ),
        sa.Column("params", sa.JSON(), nullable=True, comment="what was asked"),
        sa.Column(
            "exclusive_key",
            sa.String(),
            nullable=True,
            comment="at most one active job per key (e.g. upload:plan:3)",
        ),
        sa.Column("progress", sa.Float(), nullable=False, comment="0 .. 1"),
        sa.Column("message", sa.Text(), nullable=True, comment="last progress note"),
        sa.Column("result", sa.JSON(), nullable=True, comment="outcome"),
        sa.Column("error", sa.JSON(), nullable=True, comment="error, when failed"),
        sa.Column("cancel_requested", sa.Boolean(), nullable=False, comment="cancel?"),
        sa.Column("owner", sa.String(), nullable=False, comment="who started it"),
        sa.Column("instance", sa.String(), nullable=True, comment="service instance running it"),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when asked",
        ),
        sa.Column(
            "started_at",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="when started",
        ),
        sa.Column(
            "finished_at",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="when finished",
        ),
        sa.CheckConstraint(
            "state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')",
            name=op.f("ck_job_state"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_job")),
        comment="Background jobs (uploads, video) with progress.",
    )
    with op.batch_alter_table("job", schema=None) as batch_op:
        batch_op.create_index("ix_job_exclusive_key", ["exclusive_key"], unique=False)
        batch_op.create_index("ix_job_state", ["state"], unique=False)

    op.create_table(
        "service_user",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("name", sa.String(length=128), nullable=False, comment="user name (unique)"),
        sa.Column(
            "role",
            sa.String(length=16),
            nullable=False,
            comment="viewer, planner, approver, operator or admin",
        ),
        sa.Column("active", sa.Boolean(), nullable=False, comment="false once disabled"),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when it was added",
        ),
        sa.Column("created_by", sa.String(), nullable=True, comment="who added it"),
        sa.CheckConstraint(
            "role IN ('viewer', 'planner', 'approver', 'operator', 'admin')",
            name=op.f("ck_service_user_role"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_service_user")),
        sa.UniqueConstraint("name", name="uq_service_user_name"),
        comment="Users of the service API, with their role.",
    )
    op.create_table(
        "api_token",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("user_id", sa.Integer(), nullable=False, comment="owner"),
        sa.Column(
            "token_sha256",
            sa.String(length=64),
            nullable=False,
            comment="SHA-256 (hex) of the token",
        ),
        sa.Column(
            "prefix", sa.String(length=16), nullable=False, comment="first characters, to name it"
        ),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when it was issued",
        ),
        sa.Column(
            "revoked_at",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="when revoked",
        ),
        sa.ForeignKeyConstraint(
            ["user_id"],
            ["service_user.id"],
            name=op.f("fk_api_token_user_id_service_user"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_api_token")),
        sa.UniqueConstraint("token_sha256", name="uq_api_token_token_sha256"),
        comment="API tokens, stored as the SHA-256 of the token only.",
    )
    with op.batch_alter_table("api_token", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_api_token_user_id"), ["user_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("api_token", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_api_token_user_id"))

    op.drop_table("api_token")
    op.drop_table("service_user")
    with op.batch_alter_table("job", schema=None) as batch_op:
        batch_op.drop_index("ix_job_state")
        batch_op.drop_index("ix_job_exclusive_key")

    op.drop_table("job")
    with op.batch_alter_table("inbox_receipt", schema=None) as batch_op:
        batch_op.drop_index("ix_inbox_receipt_sha256")

    op.drop_table("inbox_receipt")
    op.drop_table("consumer")
    with op.batch_alter_table("audit_record", schema=None) as batch_op:
        batch_op.drop_index("ix_audit_record_actor")
        batch_op.drop_index("ix_audit_record_action")

    op.drop_table("audit_record")
    op.drop_table("audit_head")
