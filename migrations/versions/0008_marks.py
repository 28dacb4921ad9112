"""Marks: what a person says about a region besides their answers ("matters", "not-of-interest", or a clear).

``marks`` is an event log, one row per mark in the order made (``revision``, the session's revision it was made
at: answers and marks each move it on, so it orders both), each with the learner state it produced, so that an
undo takes back the last action, answer or mark, without recomputing. ``queries.marks`` records the marks a
question was asked in the light of (null on the rows stored before: asked without marks).

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-25
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from app.models import UTCDateTime

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "marks",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("session_id", sa.String(40), sa.ForeignKey("sessions.id", ondelete="CASCADE"), nullable=False),
        sa.Column("revision", sa.Integer(), nullable=False),
        sa.Column("region", sa.Integer(), nullable=False),
        sa.Column("mark", sa.String(16), nullable=True),
        sa.Column("state_after", sa.JSON(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("undone_at", UTCDateTime(), nullable=True),
        sa.UniqueConstraint("session_id", "revision", name="uq_marks_session_revision"),
    )
    op.create_index("ix_marks_session_id", "marks", ["session_id"])
    # ALTER TABLE ... ADD COLUMN, not batch mode: a copied-and-dropped queries table would cascade to answers.
    op.add_column("queries", sa.Column("marks", sa.JSON(), nullable=True))


def downgrade() -> None:
    if op.get_bind().dialect.name == "sqlite":
        op.execute("ALTER TABLE queries DROP COLUMN marks")  # SQLite 3.35+
    else:
        op.drop_column("queries", "marks")
    op.drop_index("ix_marks_session_id", table_name="marks")
    op.drop_table("marks")
