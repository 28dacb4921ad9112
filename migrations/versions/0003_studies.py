"""Studies: one join link for many people, each of whose sessions points to the study (``sessions.study_id``).

Revision ID: 0003_studies
Revises: 0002
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from app.models import UTCDateTime

revision = "0003_studies"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.String(40), primary_key=True),
        sa.Column("label", sa.String(200), nullable=False),
        sa.Column("scenario_id", sa.String(40), sa.ForeignKey("scenarios.id"), nullable=False),
        sa.Column("robots", sa.Integer(), nullable=False),
        sa.Column("budgets", sa.JSON(), nullable=False),
        sa.Column("questions", sa.Integer(), nullable=False),
        sa.Column("user_model", sa.String(16), nullable=False),
        sa.Column("method", sa.String(64), nullable=False),
        sa.Column("solver", sa.String(64), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
    )
    op.create_index("ix_studies_scenario_id", "studies", ["scenario_id"])
    # Not batch mode: SQLite would copy the sessions table and drop the old one, and with foreign keys on
    # that drop cascades to every query and answer. SQLite adds a nullable column with a (named) reference in
    # place, which Alembic's SQLite dialect does not spell, so it is written out for SQLite.
    if op.get_bind().dialect.name == "sqlite":
        op.execute(
            "ALTER TABLE sessions ADD COLUMN study_id VARCHAR(40) "
            "CONSTRAINT fk_sessions_study_id_studies REFERENCES studies (id)"
        )
    else:
        op.add_column("sessions", sa.Column("study_id", sa.String(40), nullable=True))
        op.create_foreign_key("fk_sessions_study_id_studies", "sessions", "studies", ["study_id"], ["id"])
    op.create_index("ix_sessions_study_id", "sessions", ["study_id"])


def downgrade() -> None:
    op.drop_index("ix_sessions_study_id", table_name="sessions")
    if op.get_bind().dialect.name == "sqlite":
        op.execute("ALTER TABLE sessions DROP COLUMN study_id")  # SQLite 3.35+; the reference goes with it
    else:
        op.drop_constraint("fk_sessions_study_id_studies", "sessions", type_="foreignkey")
        op.drop_column("sessions", "study_id")
    op.drop_index("ix_studies_scenario_id", table_name="studies")
    op.drop_table("studies")
