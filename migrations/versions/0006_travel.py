"""How a scenario's robots travel (``water``: routes that keep clear of land; ``air``: straight legs), the safety
margin of its water routes, and the stored placement and routes (core.geography.sea.pack) that rebuild it.

Rows stored before this revision were planned in straight lines, and their sessions' plans and answers were
made on those distances, so they keep ``air``.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-25
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("scenarios") as batch:
        batch.add_column(sa.Column("travel", sa.String(8), nullable=False, server_default="air"))
        batch.add_column(sa.Column("margin_m", sa.Float(), nullable=True))
        batch.add_column(sa.Column("water", sa.LargeBinary(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("scenarios") as batch:
        batch.drop_column("water")
        batch.drop_column("margin_m")
        batch.drop_column("travel")
