"""plans: mission plans and their versions (CRD content, SHA-256, approval trail)

Revision ID: 0002_plans
Revises: 0001_tasking
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002_plans"
down_revision: str | None = "0001_tasking"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "plan",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column(
            "plan_key", sa.String(), nullable=False, comment="the plan's own id (CRD plan id)"
        ),
        sa.Column("name", sa.String(), nullable=True, comment="plan name"),
        sa.Column(
            "mission_number",
            sa.String(),
            nullable=True,
            comment="ATO mission number the plan answers, when built from tasking",
        ),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when the plan was created",
        ),
        sa.Column("created_by", sa.String(), nullable=False, comment="who created the plan"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_plan")),
        comment="Mission plans; their content lives in plan_version.",
    )
    with op.batch_alter_table("plan", schema=None) as batch_op:
        batch_op.create_index("ix_plan_mission_number", ["mission_number"], unique=False)

    op.create_table(
        "plan_version",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("plan_id", sa.Integer(), nullable=False, comment="owning plan"),
        sa.Column("version", sa.Integer(), nullable=False, comment="1, 2, ... within the plan"),
        sa.Column(
            "status",
            sa.String(length=16),
            nullable=False,
            comment="draft, submitted, approved or rejected",
        ),
        sa.Column("content", sa.Text(), nullable=False, comment="the plan as CRD XML text"),
        sa.Column(
            "content_sha256",
            sa.String(length=64),
            nullable=False,
            comment="SHA-256 (hex) of content's UTF-8 bytes",
        ),
        sa.Column(
            "source_format",
            sa.String(),
            nullable=False,
            comment="where the content came from: crd, qgc-plan, mp-waypoints, tasking",
        ),
        sa.Column(
            "notes",
            sa.JSON(),
            nullable=True,
            comment="planner's notes (assumptions, items left out)",
        ),
        sa.Column(
            "check_result",
            sa.JSON(),
            nullable=True,
            comment="summary of the last deconfliction check of this version",
        ),
        sa.Column(
            "checked_at",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="when this version was last checked",
        ),
        sa.Column("author", sa.String(), nullable=False, comment="who made this version"),
        sa.Column(
            "created_at", sa.DateTime(timezone=True), nullable=False, comment="when it was made"
        ),
        sa.Column("submitted_by", sa.String(), nullable=True, comment="who submitted it"),
        sa.Column("submitted_at", sa.DateTime(timezone=True), nullable=True, comment="when"),
        sa.Column("approved_by", sa.String(), nullable=True, comment="who approved it"),
        sa.Column("approved_at", sa.DateTime(timezone=True), nullable=True, comment="when"),
        sa.Column("rejected_by", sa.String(), nullable=True, comment="who rejected it"),
        sa.Column("rejected_at", sa.DateTime(timezone=True), nullable=True, comment="when"),
        sa.Column("reason", sa.Text(), nullable=True, comment="reason given on approval/rejection"),
        sa.CheckConstraint(
            "status IN ('draft', 'submitted', 'approved', 'rejected')",
            name=op.f("ck_plan_version_status"),
        ),
        sa.ForeignKeyConstraint(
            ["plan_id"], ["plan.id"], name=op.f("fk_plan_version_plan_id_plan"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_plan_version")),
        sa.UniqueConstraint("plan_id", "version", name="uq_plan_version_plan_id"),
        comment="Versions of mission plans (CRD text), with their approval trail.",
    )
    with op.batch_alter_table("plan_version", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_plan_version_plan_id"), ["plan_id"], unique=False)
        batch_op.create_index("ix_plan_version_status", ["status"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("plan_version", schema=None) as batch_op:
        batch_op.drop_index("ix_plan_version_status")
        batch_op.drop_index(batch_op.f("ix_plan_version_plan_id"))

    op.drop_table("plan_version")
    with op.batch_alter_table("plan", schema=None) as batch_op:
        batch_op.drop_index("ix_plan_mission_number")

    op.drop_table("plan")
