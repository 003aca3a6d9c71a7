"""tasking: partial expression index for resolving dangling REFs

Revision ID: 0004_dangling_refs
Revises: 0003_service
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004_dangling_refs"
down_revision: str | None = "0003_service"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_WHERE = sa.text("referenced_message_id IS NULL")


def upgrade() -> None:
    op.create_index(
        "ix_message_reference_dangling",
        "message_reference",
        [sa.text("upper(message_type)"), "originator", "serial"],
        unique=False,
        sqlite_where=_WHERE,
        postgresql_where=_WHERE,
    )


def downgrade() -> None:
    op.drop_index("ix_message_reference_dangling", table_name="message_reference")
