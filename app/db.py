"""The database engine and sessions (SQLAlchemy 2.0).

SQLite is the embedded default. It runs in WAL mode (readers never block the one writer), with foreign keys
on, ``synchronous=FULL`` (an acknowledged answer survives a crash of the process or the machine) and a busy
timeout so concurrent writers queue instead of failing. The pysqlite driver's own transaction handling is
switched off so SQLAlchemy's ``BEGIN`` is what opens a transaction: every write path in
:mod:`app.services` starts its transaction with a write, which takes SQLite's write lock at once and waits
for it within the busy timeout (a read-then-write transaction could fail instead on a stale snapshot).

Any other SQLAlchemy URL (PostgreSQL: ``postgresql+psycopg://user:pw@host/db``) is used as given, except that
``postgresql://`` and ``postgres://`` get the installed psycopg driver (:func:`normalise_url`).

On PostgreSQL a request never waits long for a database that is gone (:func:`postgres_connect_args`): a
connection attempt gives up after :data:`PG_CONNECT_TIMEOUT_S`, a statement after :data:`PG_STATEMENT_TIMEOUT_MS`,
TCP keepalives find a server that vanished mid-statement, and a request waits at most :data:`POOL_TIMEOUT_S` for
a free connection. Each connection is pinged as it leaves the pool, and SQLAlchemy invalidates the pool's
connections when one is found dead, so the pool recovers by itself once the database is back. Those failures
answer 503 with ``Retry-After`` (:func:`app.errors.database_unavailable`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import TypeVar

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

from .errors import BadInput, database_unavailable

log = logging.getLogger("tourpref")

T = TypeVar("T")

#: How long a SQLite writer waits for the lock before giving up, in milliseconds.
SQLITE_BUSY_TIMEOUT_MS = 30_000

#: PostgreSQL: seconds a new connection may take (an unreachable host fails in this time, not minutes).
PG_CONNECT_TIMEOUT_S = 5

#: PostgreSQL: longest statement, in milliseconds (the server cancels it; the request is a 503).
PG_STATEMENT_TIMEOUT_MS = 20_000

#: Seconds a request waits for a free connection from the pool before it is answered 503.
POOL_TIMEOUT_S = 10.0

#: Seconds a starting server waits for its database to answer before it gives up (a restart of the database
#: while a worker starts is survived; a wrong address still stops the server with the connection error).
START_WAIT_S = 15.0


def unstorable_text(value: object) -> bool:
    """Text no backend stores as given: NUL (PostgreSQL refuses it) or an unpaired surrogate (not UTF-8)."""
    if not isinstance(value, str):
        return False
    if "\x00" in value:
        return True
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def _reject_unstorable_text(_conn, _cursor, _statement, parameters, _context, _executemany) -> None:  # noqa: ANN001
    """Every statement's text parameters, checked before they reach the driver (hostile input).

    JSON can carry ``\u0000`` and lone ``\ud800`` escapes into any text field, path or form; PostgreSQL (and
    any UTF-8 encoder) fails on them with a driver error, a 500. Here they become a 422 naming the problem,
    on every backend alike, whichever route the text came through.
    """
    rows = (
        parameters
        if isinstance(parameters, (list, tuple)) and parameters and isinstance(parameters[0], (dict, list, tuple))
        else [parameters]
    )
    for row in rows:
        values = row.values() if isinstance(row, dict) else row or ()
        if any(unstorable_text(v) for v in values):
            raise BadInput("text must not contain NUL characters (\\u0000) or unpaired surrogates (\\ud800-\\udfff)")


def normalise_url(url: str) -> str:
    """``postgres://`` and ``postgresql://`` (what hosting services hand out) as ``postgresql+psycopg://``:
    SQLAlchemy's default PostgreSQL driver is psycopg2, which is not installed; psycopg (3) is."""
    for prefix in ("postgres://", "postgresql://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url


def postgres_connect_args(parsed: URL) -> dict[str, object]:
    """libpq settings that bound every wait on the server (see the module docstring); one the URL sets
    itself (``?connect_timeout=``, ``?options=``, ...) is left as the URL says."""
    defaults: dict[str, object] = {
        "connect_timeout": PG_CONNECT_TIMEOUT_S,
        "options": f"-c statement_timeout={PG_STATEMENT_TIMEOUT_MS}",
        # A server gone without a word (a host or network failure) is noticed in about 11 s, not the kernel's
        # two hours of keepalive or fifteen minutes of retransmissions.
        "keepalives": 1,
        "keepalives_idle": 5,
        "keepalives_interval": 2,
        "keepalives_count": 3,
        "tcp_user_timeout": 15_000,
    }
    return {k: v for k, v in defaults.items() if k not in parsed.query}


def make_engine(url: str) -> Engine:
    """An engine for ``url``; for SQLite the parent folder is created and the pragmas above are set."""
    url = normalise_url(url)
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        extra = {"connect_args": postgres_connect_args(parsed)} if parsed.get_backend_name() == "postgresql" else {}
        engine = create_engine(url, pool_pre_ping=True, pool_timeout=POOL_TIMEOUT_S, **extra)
        event.listen(engine, "before_cursor_execute", _reject_unstorable_text)
        return engine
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

    event.listen(engine, "before_cursor_execute", _reject_unstorable_text)
    # See transaction(): the lock travels with the engine, so every session factory bound to it shares one.
    engine.tourpref_write_lock = threading.RLock()  # type: ignore[attr-defined]  # our own attribute on the engine
    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)


@contextmanager
def transaction(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One unit of work: commit on success, roll back on any exception.

    On SQLite the process's write transactions also take turns on a lock (every transaction here begins with
    a write, and SQLite has one writer at a time anyway): SQLite's busy handler is not first-come first-served,
    so with dozens of threads in each of several worker processes polling for the file lock, one writer could
    lose for longer than the busy timeout ("database is locked", a 500; docs/reliability.md).
    Queued on the lock, at most one writer per process polls.
    """
    lock = getattr(factory.kw.get("bind"), "tourpref_write_lock", None)
    with lock if lock is not None else nullcontext():
        with factory() as db:
            with db.begin():
                yield db


def until_reachable(fn: Callable[[], T], seconds: float | None, what: str) -> T:
    """``fn()``, called again every couple of seconds while it fails because the database is out of reach
    (:func:`app.errors.database_unavailable`), for at most ``seconds`` (None: until it is back); then its
    last error is raised. Any other error is raised at once."""
    deadline = None if seconds is None else time.monotonic() + seconds
    while True:
        try:
            return fn()
        except Exception as exc:
            if not database_unavailable(exc) or (deadline is not None and time.monotonic() >= deadline):
                raise
            log.warning("%s: the database is unreachable (%s); trying again", what, type(exc).__name__)
            print(f"TourPref: {what}: waiting for the database ({exc.__class__.__name__})", flush=True)
            time.sleep(2.0)
