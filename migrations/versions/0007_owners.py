"""Private uploads: who owns a scenario (the SHA-256 of its owner's token) and whether it is published.

An upload or drawing made from now on is listed for its owner only, until the admin publishes it. The rows
stored before this revision were listed for everyone, and labs rely on them: they are marked published, so
every one of them stays listed. Built-ins are always listed whatever the flag says.

Revision ID: 0007
Revises: 0006
Create Date: 2027-01-08
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # ALTER TABLE ... ADD COLUMN, not batch mode: a copied-and-dropped scenarios table would break the foreign
    # keys of every session and study pointing to it (they are on).
    op.add_column("scenarios", sa.Column("owner_hash", sa.String(64), nullable=True))
    op.add_column("scenarios", sa.Column("published", sa.Boolean(), nullable=False, server_default=sa.false()))
    op.create_index("ix_scenarios_owner_hash", "scenarios", ["owner_hash"])
    op.execute(sa.text("UPDATE scenarios SET published = :yes").bindparams(yes=True))


def downgrade() -> None:
    op.drop_index("ix_scenarios_owner_hash", table_name="scenarios")
    with op.batch_alter_table("scenarios") as batch:
        batch.drop_column("published")
        batch.drop_column("owner_hash")
