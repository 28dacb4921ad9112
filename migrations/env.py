"""Alembic environment: migrates the database the app is configured for (see app/config.py)."""

from __future__ import annotations

from alembic import context

from app.config import Settings
from app.db import make_engine
from app.models import Base

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    # create_app passes its URL; the `alembic` command line falls back to the environment like the app.
    return config.attributes.get("database_url") or Settings.from_env().database_url


def run_migrations_offline() -> None:
    context.configure(url=_url(), target_metadata=target_metadata, literal_binds=True, render_as_batch=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    engine = make_engine(_url())
    try:
        with engine.connect() as connection:
            # render_as_batch: SQLite can only change a table by copying it; batch mode does that.
            context.configure(connection=connection, target_metadata=target_metadata, render_as_batch=True)
            with context.begin_transaction():
                if connection.dialect.name == "postgresql":
                    # A migration (and the wait for another worker's) may take longer than a request's statement.
                    connection.exec_driver_sql("SET LOCAL statement_timeout = 0")
                    # several workers may start at once: one migrates, the others wait (released at commit)
                    connection.exec_driver_sql("SELECT pg_advisory_xact_lock(7201604)")
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
