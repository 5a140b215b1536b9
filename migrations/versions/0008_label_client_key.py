"""labels.client_key: a key the browser gives a label it creates, so that a create sent again
after a lost answer (offline, then replayed) returns the first label instead of a second one

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-15 08:30:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("labels") as batch:
        batch.add_column(sa.Column("client_key", sa.String(64), nullable=True))
        batch.create_unique_constraint("uq_labels_scan_client_key", ["scan_id", "client_key"])


def downgrade() -> None:
    with op.batch_alter_table("labels") as batch:
        batch.drop_constraint("uq_labels_scan_client_key", type_="unique")
        batch.drop_column("client_key")
