"""app/db.py, app/models.py and migrations/: the schema Alembic creates is the models', on SQLite in WAL mode."""

from __future__ import annotations

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import text

from app.config import Settings
from app.db import make_engine
from app.main import migrate
from app.models import Base


def test_migration_matches_models_and_sqlite_pragmas(tmp_path) -> None:
    settings = Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path / "nested")})
    migrate(settings)
    migrate(settings)  # idempotent: a restart migrates nothing
    engine = make_engine(settings.database_url)
    with engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
        assert conn.execute(text("PRAGMA synchronous")).scalar() == 2  # FULL
        assert conn.execute(text("select version_num from alembic_version")).scalar() == "0003"
    engine.dispose()


def test_foreign_keys_are_enforced(tmp_path) -> None:
    settings = Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path)})
    migrate(settings)
    engine = make_engine(settings.database_url)
    import pytest
    from sqlalchemy.exc import IntegrityError

    with pytest.raises(IntegrityError):
        with engine.begin() as conn:
            conn.execute(
                text(
                    "insert into queries (id, session_id, k, revision, incumbent_side, options, payload, created_at) "
                    "values ('q', 'no-such-session', 1, 0, 'A', '{}', '{}', '2026-01-01')"
                )
            )
    engine.dispose()
