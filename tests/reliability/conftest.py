"""Fixtures of the reliability tests: the app on SQLite *and* on a real PostgreSQL server.

``backend`` is parametrised over ``sqlite`` (a file in ``tmp_path``) and ``postgresql`` (a fresh database on
the throw-away server of ``tools/local_postgres.py``, skipped with a reason when PostgreSQL is not installed).
``make_server`` starts real uvicorn servers (``tools.local_server``, as the app tests do) on that database, and
:class:`Backend` counts what is stored, straight from the database, so a test can say "nothing was stored".
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import sqlalchemy as sa

from tests.app.conftest import ADMIN_TOKEN
from tests.inprocess import InProcessServer
from tools.local_server import Server

TABLES = ("scenarios", "sessions", "queries", "answers")
BACKENDS = ("sqlite", "postgresql")


@dataclass
class Backend:
    """A database the app runs on, and direct read access to it for the checks."""

    name: str
    url: str
    _engine: sa.Engine | None = field(default=None, repr=False)

    @property
    def engine(self) -> sa.Engine:
        if self._engine is None:
            self._engine = sa.create_engine(self.url)
        return self._engine

    def scalar(self, sql: str, **params: object) -> object:
        with self.engine.connect() as conn:
            return conn.execute(sa.text(sql), params).scalar()

    def rows(self, sql: str, **params: object) -> list[sa.Row]:
        with self.engine.connect() as conn:
            return list(conn.execute(sa.text(sql), params))

    def counts(self) -> dict[str, int]:
        """Rows per table (all four tables of the schema)."""
        with self.engine.connect() as conn:
            return {t: conn.execute(sa.text(f"SELECT count(*) FROM {t}")).scalar() for t in TABLES}

    @property
    def sqlite_path(self) -> str:
        """The SQLite file (sqlite backend only)."""
        assert self.name == "sqlite"
        return sa.engine.make_url(self.url).database

    def dispose(self) -> None:
        if self._engine is not None:
            self._engine.dispose()


def make_backend(name: str, request: pytest.FixtureRequest, data_dir: Path) -> Backend:
    if name == "sqlite":
        return Backend("sqlite", f"sqlite:///{data_dir / 'tourpref.sqlite3'}")
    return Backend("postgresql", request.getfixturevalue("postgres").url())


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Backend]:
    """A fresh, empty database per test: a SQLite file in tmp_path or a new PostgreSQL database."""
    b = make_backend(request.param, request, tmp_path)
    yield b
    b.dispose()


@pytest.fixture(scope="module", params=BACKENDS)
def module_backend(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Backend]:
    """Like ``backend`` but shared by a module (for one server per module)."""
    b = make_backend(request.param, request, tmp_path_factory.mktemp(f"db-{request.param}"))
    yield b
    b.dispose()


def backend_env(backend: Backend, admin: bool = True, **env: str) -> dict[str, str]:
    full = {"TOURPREF_DATABASE_URL": backend.url, **env}
    if admin:
        full["TOURPREF_ADMIN_TOKEN"] = ADMIN_TOKEN
    return full


def server_on(backend: Backend, data_dir: Path, *, workers: int = 1, admin: bool = True, **env: str) -> Server:
    """A (not yet started) server on ``backend``'s database, data folder ``data_dir``."""
    return Server(data_dir, backend_env(backend, admin, **env), workers=workers)


def app_on(backend: Backend, data_dir: Path, *, admin: bool = True, **env: str) -> InProcessServer:
    """The app in this process (not yet started) on ``backend``'s database: for the tests where no real
    server behaviour is at stake (``tests.inprocess``)."""
    return InProcessServer(data_dir, backend_env(backend, admin, **env))


@pytest.fixture
def make_server(tmp_path: Path) -> Iterator[Callable[..., Server]]:
    """``make_server(backend, workers=1, **env)`` -> a started server, stopped at the end of the test."""
    started: list[Server] = []

    def make(backend: Backend, *, workers: int = 1, admin: bool = True, **env: str) -> Server:
        d = tmp_path / f"srv{len(started)}"
        d.mkdir()
        srv = server_on(backend, d, workers=workers, admin=admin, **env)
        started.append(srv)
        return srv.start()

    yield make
    for srv in started:
        srv.stop()


@pytest.fixture
def make_app(tmp_path: Path) -> Iterator[Callable[..., InProcessServer]]:
    """``make_app(backend, **env)`` -> the app started in this process (``app_on``), stopped at the end."""
    started: list[InProcessServer] = []

    def make(backend: Backend, *, admin: bool = True, **env: str) -> InProcessServer:
        srv = app_on(backend, tmp_path / f"app{len(started)}", admin=admin, **env)
        started.append(srv)
        return srv.start()

    yield make
    for srv in started:
        srv.stop()
