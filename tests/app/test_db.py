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
        assert conn.execute(text("select version_num from alembic_version")).scalar() == "0008"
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


def test_the_study_migration_keeps_every_session_question_and_answer(tmp_path) -> None:
    """Upgrading a database with sessions to the studies revision adds ``sessions.study_id`` in place: a
    copied-and-dropped sessions table would cascade to every question and answer (foreign keys are on)."""
    from alembic import command
    from alembic.config import Config

    from app.config import ROOT

    settings = Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path)})
    cfg = Config(str(ROOT / "alembic.ini"))
    cfg.set_main_option("script_location", str(ROOT / "migrations"))
    cfg.attributes["database_url"] = settings.database_url
    command.upgrade(cfg, "0002")
    engine = make_engine(settings.database_url)
    with engine.begin() as conn:
        conn.execute(
            text(
                "insert into scenarios (id, kind, name, seed, n_regions, n_points, created_at) "
                "values ('sc', 'upload', 'x', 0, 1, 1, '2026-01-01')"
            )
        )
        conn.execute(
            text(
                "insert into sessions (id, token_hash, scenario_id, robots, budgets, questions, user_model, method, "
                "solver, seed, status, revision, answered, state, initial_state, created_at, updated_at) values "
                "('s', 'h', 'sc', 1, '[1]', 2, 'noisy', 'default', 'local', 0, 'active', 1, 1, '{}', '{}', "
                "'2026-01-01', '2026-01-01')"
            )
        )
        conn.execute(
            text(
                "insert into queries (id, session_id, k, revision, incumbent_side, options, payload, created_at) "
                "values ('q', 's', 1, 0, 'A', '{}', '{}', '2026-01-01')"
            )
        )
        conn.execute(
            text(
                "insert into answers (session_id, query_id, k, choice, preferred, state_after, created_at) "
                "values ('s', 'q', 1, 'A', 'incumbent', '{}', '2026-01-01')"
            )
        )
    engine.dispose()
    migrate(settings)  # to head
    engine = make_engine(settings.database_url)
    with engine.connect() as conn:
        counts = [conn.execute(text(f"select count(*) from {t}")).scalar() for t in ("sessions", "queries", "answers")]
        assert counts == [1, 1, 1]
        assert conn.execute(text("select study_id from sessions")).scalar() is None
    engine.dispose()


def test_the_owners_migration_keeps_every_earlier_scenario_listed(tmp_path) -> None:
    """Upgrading a database made at 0006 adds ``owner_hash`` (null) and ``published`` in place: every scenario
    stored before is published (listed for everyone, as it was), and its sessions are kept; a new upload is
    private."""
    from alembic import command
    from alembic.config import Config

    from app.config import ROOT
    from app.services.owners import visible
    from app.services.tokens import access_of

    settings = Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path)})
    cfg = Config(str(ROOT / "alembic.ini"))
    cfg.set_main_option("script_location", str(ROOT / "migrations"))
    cfg.attributes["database_url"] = settings.database_url
    command.upgrade(cfg, "0006")
    engine = make_engine(settings.database_url)
    with engine.begin() as conn:
        for sid, kind in (("u-old", "upload"), ("demo", "builtin")):
            conn.execute(
                text(
                    "insert into scenarios (id, kind, name, seed, n_regions, n_points, created_at) "
                    f"values ('{sid}', '{kind}', 'x', 0, 1, 1, '2026-01-01')"
                )
            )
        conn.execute(
            text(
                "insert into sessions (id, token_hash, scenario_id, robots, budgets, questions, user_model, method, "
                "solver, seed, status, revision, answered, state, initial_state, created_at, updated_at) values "
                "('s', 'h', 'u-old', 1, '[1]', 2, 'noisy', 'default', 'local', 0, 'active', 0, 0, '{}', '{}', "
                "'2026-01-01', '2026-01-01')"
            )
        )
    engine.dispose()
    migrate(settings)  # to head
    engine = make_engine(settings.database_url)
    with engine.connect() as conn:
        assert conn.execute(text("select version_num from alembic_version")).scalar() == "0008"
        rows = conn.execute(text("select id, owner_hash, published from scenarios order by id")).all()
        assert [tuple(r) for r in rows] == [("demo", None, 1), ("u-old", None, 1)]
        assert conn.execute(text("select count(*) from sessions")).scalar() == 1
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
        conn.execute(
            text(
                "insert into scenarios (id, kind, name, seed, n_regions, n_points, created_at) "
                "values ('u-new', 'upload', 'x', 0, 1, 1, '2026-01-02')"
            )
        )
        assert conn.execute(text("select published from scenarios where id = 'u-new'")).scalar() == 0
    engine.dispose()
    from sqlalchemy.orm import sessionmaker

    from app.models import ScenarioRow

    engine = make_engine(settings.database_url)
    with sessionmaker(engine)() as db:
        anyone = access_of(None)
        assert visible(db.get(ScenarioRow, "u-old"), anyone) and visible(db.get(ScenarioRow, "demo"), anyone)
    engine.dispose()


def test_the_marks_migration_keeps_every_question_and_answer_and_goes_back(tmp_path) -> None:
    """Upgrading a database made at 0007 adds the marks table and ``queries.marks`` (null: asked without marks)
    in place, keeping every session, question and answer; downgrading takes both away again, keeping them too."""
    from alembic import command
    from alembic.config import Config

    from app.config import ROOT

    settings = Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path)})
    cfg = Config(str(ROOT / "alembic.ini"))
    cfg.set_main_option("script_location", str(ROOT / "migrations"))
    cfg.attributes["database_url"] = settings.database_url
    command.upgrade(cfg, "0007")
    engine = make_engine(settings.database_url)
    with engine.begin() as conn:
        conn.execute(
            text(
                "insert into scenarios (id, kind, name, seed, n_regions, n_points, created_at) "
                "values ('sc', 'upload', 'x', 0, 1, 1, '2026-01-01')"
            )
        )
        conn.execute(
            text(
                "insert into sessions (id, token_hash, scenario_id, robots, budgets, questions, user_model, method, "
                "solver, seed, status, revision, answered, state, initial_state, created_at, updated_at) values "
                "('s', 'h', 'sc', 1, '[1]', 2, 'noisy', 'default', 'local', 0, 'active', 1, 1, '{}', '{}', "
                "'2026-01-01', '2026-01-01')"
            )
        )
        conn.execute(
            text(
                "insert into queries (id, session_id, k, revision, incumbent_side, options, payload, created_at) "
                "values ('q', 's', 1, 0, 'A', '{}', '{}', '2026-01-01')"
            )
        )
        conn.execute(
            text(
                "insert into answers (session_id, query_id, k, choice, preferred, state_after, created_at) "
                "values ('s', 'q', 1, 'A', 'incumbent', '{}', '2026-01-01')"
            )
        )
    engine.dispose()
    migrate(settings)  # to head

    def counts() -> list[int]:
        engine = make_engine(settings.database_url)
        with engine.connect() as conn:
            got = [conn.execute(text(f"select count(*) from {t}")).scalar() for t in ("sessions", "queries", "answers")]
        engine.dispose()
        return got

    engine = make_engine(settings.database_url)
    with engine.begin() as conn:
        assert conn.execute(text("select marks from queries")).scalar() is None
        conn.execute(
            text(
                "insert into marks (session_id, revision, region, mark, state_after, created_at) "
                "values ('s', 1, 0, 'matters', '{}', '2026-01-02')"
            )
        )
    engine.dispose()
    assert counts() == [1, 1, 1]
    command.downgrade(cfg, "0007")
    assert counts() == [1, 1, 1]
    engine = make_engine(settings.database_url)
    with engine.connect() as conn:
        assert "marks" not in {r[0] for r in conn.execute(text("select name from sqlite_master where type='table'"))}
    engine.dispose()


def test_postgresql_engines_bound_every_wait_and_keep_what_the_url_says(postgres) -> None:
    """The statement timeout reaches the server and the pool waits a bounded time; a URL's own setting wins."""
    from app.db import PG_STATEMENT_TIMEOUT_MS, POOL_TIMEOUT_S

    url = postgres.url()
    engine = make_engine(url)
    own = make_engine(url + "?options=-c%20statement_timeout%3D1234")
    try:
        with engine.connect() as conn:
            assert conn.execute(text("SHOW statement_timeout")).scalar() == f"{PG_STATEMENT_TIMEOUT_MS // 1000}s"
        with own.connect() as conn:
            assert conn.execute(text("SHOW statement_timeout")).scalar() == "1234ms"
        assert engine.pool.timeout() == POOL_TIMEOUT_S  # type: ignore[attr-defined]  # QueuePool's
    finally:
        engine.dispose()
        own.dispose()


def test_an_unreachable_database_is_told_apart_from_a_bad_request(postgres, tmp_path) -> None:
    """Real failures on a real server: refused, cut off by the server, cancelled by the statement timeout and
    the pool's timeout are the database out of reach (a 503); a constraint or a missing table is not (a 500).
    A connection the server cut is replaced at the next checkout: the pool recovers by itself."""
    import pytest
    import sqlalchemy as sa
    from sqlalchemy.exc import DBAPIError

    from app.errors import database_unavailable
    from tools.local_server import free_port

    def error_of(engine: sa.Engine, *sql: str) -> BaseException:
        with pytest.raises((DBAPIError, sa.exc.TimeoutError)) as info:
            with engine.connect() as conn:
                for s in sql:
                    conn.execute(text(s))
        return info.value

    gone = make_engine(f"postgresql://tourpref@127.0.0.1:{free_port()}/nothing")
    assert database_unavailable(error_of(gone))
    engine = make_engine(postgres.url())
    try:
        assert database_unavailable(error_of(engine, "SET statement_timeout = 50", "SELECT pg_sleep(2)"))
        assert not database_unavailable(error_of(engine, "SELECT * FROM no_such_table"))
        assert not database_unavailable(
            error_of(engine, "CREATE TEMP TABLE t (x int PRIMARY KEY)", "INSERT INTO t VALUES (1), (1)")
        )
        with engine.connect() as victim:
            pid = victim.execute(text("SELECT pg_backend_pid()")).scalar()
            with engine.connect() as other:
                other.execute(text("SELECT pg_terminate_backend(:p)"), {"p": pid})
            with pytest.raises(DBAPIError) as cut:
                victim.execute(text("SELECT 1"))
        assert cut.value.connection_invalidated and database_unavailable(cut.value)
        with engine.connect() as conn:
            assert conn.execute(text("SELECT 1")).scalar() == 1
    finally:
        engine.dispose()
    small = sa.create_engine(postgres.url(), pool_size=1, max_overflow=0, pool_timeout=0.1)
    try:
        with small.connect():
            assert database_unavailable(error_of(small))
    finally:
        small.dispose()
    sqlite = make_engine(f"sqlite:///{tmp_path / 'x.sqlite3'}")
    assert not database_unavailable(error_of(sqlite, "SELECT * FROM no_such_table"))
    sqlite.dispose()
