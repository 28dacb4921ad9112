"""'About the same' answers: the answers' choice column holds "A", "B" or "same" (it was one character).

Rows stored before this revision keep their "A" or "B".

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("answers") as batch:
        batch.alter_column("choice", existing_type=sa.String(1), type_=sa.String(4), existing_nullable=False)


def downgrade() -> None:
    # A "same" answer has no one-character form: refuse rather than lose or rewrite a person's answers.
    n = op.get_bind().execute(sa.text("SELECT COUNT(*) FROM answers WHERE choice = 'same'")).scalar()
    if n:
        raise RuntimeError(f"{n} stored answers are 'same', which revision 0004 cannot hold; not downgraded")
    with op.batch_alter_table("answers") as batch:
        batch.alter_column("choice", existing_type=sa.String(4), type_=sa.String(1), existing_nullable=False)
