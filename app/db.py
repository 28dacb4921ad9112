"""The database engine and sessions (SQLAlchemy 2.0).

SQLite is the embedded default. It runs in WAL mode (readers never block the one writer), with foreign keys
on, ``synchronous=FULL`` (an acknowledged answer survives a crash of the process or the machine) and a busy
timeout so concurrent writers queue instead of failing. The pysqlite driver's own transaction handling is
switched off so SQLAlchemy's ``BEGIN`` is what opens a transaction: every write path in
:mod:`app.services` starts its transaction with a write, which takes SQLite's write lock at once and waits
for it within the busy timeout (a read-then-write transaction could fail instead on a stale snapshot).

Any other SQLAlchemy URL (PostgreSQL: ``postgresql+psycopg://user:pw@host/db``) is used as given.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

#: How long a SQLite writer waits for the lock before giving up, in milliseconds.
SQLITE_BUSY_TIMEOUT_MS = 10_000


def make_engine(url: str) -> Engine:
    """An engine for ``url``; for SQLite the parent folder is created and the pragmas above are set."""
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True)
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn, _record) -> None:  # noqa: ANN001 (DB-API objects)
        dbapi_conn.isolation_level = None  # let SQLAlchemy emit BEGIN (see module docstring)
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=FULL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn) -> None:  # noqa: ANN001
        conn.exec_driver_sql("BEGIN")

    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)


@contextmanager
def transaction(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One unit of work: commit on success, roll back on any exception."""
    with factory() as db:
        with db.begin():
            yield db
