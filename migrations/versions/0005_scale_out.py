"""several API processes: scans.grid_online (the grid the online refinement carries on from) and
broadcast_events (WebSocket events too large for one PostgreSQL NOTIFY)

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15 06:20:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("scans") as batch:
        batch.add_column(sa.Column("grid_online", sa.JSON(), nullable=True))
    op.create_table(
        "broadcast_events",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("payload", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
    )
    op.create_index("ix_broadcast_events_created_at", "broadcast_events", ["created_at"])


def downgrade() -> None:
    op.drop_index("ix_broadcast_events_created_at", table_name="broadcast_events")
    op.drop_table("broadcast_events")
    with op.batch_alter_table("scans") as batch:
        batch.drop_column("grid_online")
