"""scan_suggestions: suggestions offered before any click (repeat trays, external models)

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-15 06:05:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "scan_suggestions",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "scan_id", sa.Integer(), sa.ForeignKey("scans.id", ondelete="CASCADE"), nullable=False
        ),
        sa.Column("source", sa.String(120), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("suggestions", sa.JSON(), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.Column("updated_at", sa.DateTime(), nullable=False),
        sa.UniqueConstraint("scan_id", "source", name="uq_scan_suggestions_source"),
    )
    op.create_index("ix_scan_suggestions_scan_id", "scan_suggestions", ["scan_id"])
    op.create_index(
        "ix_scan_suggestions_status_updated", "scan_suggestions", ["status", "updated_at"]
    )


def downgrade() -> None:
    op.drop_index("ix_scan_suggestions_status_updated", table_name="scan_suggestions")
    op.drop_index("ix_scan_suggestions_scan_id", table_name="scan_suggestions")
    op.drop_table("scan_suggestions")
