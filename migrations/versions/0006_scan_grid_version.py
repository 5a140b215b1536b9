"""scans.grid_version: counts the writes of grid_state, so a write based on an older grid gets 409

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-15 05:50:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("scans") as batch:
        batch.add_column(
            sa.Column("grid_version", sa.Integer(), nullable=False, server_default="0")
        )


def downgrade() -> None:
    with op.batch_alter_table("scans") as batch:
        batch.drop_column("grid_version")
