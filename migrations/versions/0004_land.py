"""The land under a scenario's maps, stored with the scenario (app.land clips it when the scenario is created).

Rows stored before this revision have it empty; the service clips and stores it the first time it draws one.

Revision ID: 0004
Revises: 0003_studies
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003_studies"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("scenarios", sa.Column("land", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("scenarios") as batch:
        batch.drop_column("land")
