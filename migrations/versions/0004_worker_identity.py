"""users.worker / users.halted and jobs.claimed_by: a lease belongs to a worker name and a token

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15 06:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("users") as batch:
        batch.add_column(sa.Column("worker", sa.String(length=120), nullable=True))
        batch.add_column(sa.Column("halted", sa.Text(), nullable=True))
        batch.create_unique_constraint("uq_users_worker", ["worker"])
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("claimed_by", sa.Integer(), nullable=True))
        batch.create_foreign_key("fk_jobs_claimed_by_users", "users", ["claimed_by"], ["id"])


def downgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_constraint("fk_jobs_claimed_by_users", type_="foreignkey")
        batch.drop_column("claimed_by")
    with op.batch_alter_table("users") as batch:
        batch.drop_constraint("uq_users_worker", type_="unique")
        batch.drop_column("halted")
        batch.drop_column("worker")
