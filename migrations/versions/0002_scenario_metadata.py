"""Scenario metadata stored with the row: the default budget and the decays, so listing builds nothing.

Rows stored before this revision have both empty; the service fills them in the first time it lists them.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("scenarios", sa.Column("default_budget_m", sa.Float(), nullable=True))
    op.add_column("scenarios", sa.Column("gammas", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("scenarios") as batch:
        batch.drop_column("gammas")
        batch.drop_column("default_budget_m")
