"""The app on PostgreSQL (servers on several machines share one database server), on the real server of
``tools/local_postgres.py``.

The API, fault, load, security and hostile-input tests already run on PostgreSQL too (``backend``); this
module covers what only PostgreSQL has: the URL forms, the migrated schema, several servers migrating one
database at once (with a password in their URL that never reaches a log), and a clear failure when the
database is unreachable.
"""

from __future__ import annotations

import httpx
import pytest
import sqlalchemy as sa
from alembic.config import Config
from alembic.script import ScriptDirectory

from app.config import ROOT, Settings
from app.main import migrate
from tests.inprocess import InProcessServer
from tests.threads import run_in_threads
from tools.local_server import Server, free_port

from .conftest import Backend


def _session_round(srv: Server | InProcessServer) -> dict:
    """Start a session, answer it to the end, return its result (everything through the API)."""
    c = srv.client()
    created = c.post(
        "/api/v1/sessions",
        json={"scenario_id": "demo", "robots": 2, "questions": 3, "user_model": "noisy", "seed": 4},
    ).json()
    auth = {"Authorization": f"Bearer {created['token']}"}
    while True:
        q = c.get(f"/api/v1/sessions/{created['id']}/query", headers=auth).json()
        if q["done"]:
            break
        r = c.post(
            f"/api/v1/sessions/{created['id']}/answers", headers=auth, json={"query_id": q["query_id"], "choice": "B"}
        )
        assert r.status_code == 201, r.text
    return c.get(f"/api/v1/sessions/{created['id']}/result", headers=auth).json()


def test_plain_postgresql_urls_use_the_installed_driver(postgres, tmp_path) -> None:
    """``postgresql://`` and ``postgres://`` (no driver named) work: psycopg 3 is used, not psycopg2. In
    process: the URL is the app's settings and engine, no server behaviour is at stake."""
    url = postgres.url()
    plain = url.replace("postgresql+psycopg://", "postgresql://")
    results = []
    for i, form in enumerate((plain, plain.replace("postgresql://", "postgres://"))):
        d = tmp_path / f"s{i}"
        d.mkdir()
        srv = InProcessServer(d, {"TOURPREF_DATABASE_URL": form}).start()
        try:
            results.append(_session_round(srv))
        finally:
            srv.stop()
    assert [r["answered"] for r in results] == [3, 3]
    assert results[0]["weights"] == results[1]["weights"]  # same seed, same answers: the same learning
    engine = sa.create_engine(url)
    try:
        with engine.connect() as conn:
            assert conn.execute(sa.text("SELECT count(*) FROM sessions")).scalar() == 2
            head = ScriptDirectory.from_config(Config(str(ROOT / "alembic.ini"))).get_current_head()
            assert conn.execute(sa.text("SELECT version_num FROM alembic_version")).scalar() == head
    finally:
        engine.dispose()


def test_schema_on_postgresql_has_the_constraints_that_make_answers_unique(postgres, tmp_path) -> None:
    """The schema the migrations make on an empty database, as a server's start runs them (``migrate``, in
    process: the tables are at stake, not the server)."""
    backend = Backend("postgresql", postgres.url())
    migrate(Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path), "TOURPREF_DATABASE_URL": backend.url}))
    insp = sa.inspect(backend.engine)
    assert set(insp.get_table_names()) >= {"scenarios", "sessions", "queries", "answers", "alembic_version"}
    uniques = {tuple(u["column_names"]) for u in insp.get_unique_constraints("queries")}
    assert ("session_id", "revision") in uniques  # one question per session state
    answer_uniques = {tuple(u["column_names"]) for u in insp.get_unique_constraints("answers")}
    answer_indexes = {tuple(i["column_names"]) for i in insp.get_indexes("answers") if i["unique"]}
    assert ("query_id",) in answer_uniques | answer_indexes  # one answer per question
    fks = {fk["referred_table"] for fk in insp.get_foreign_keys("answers")}
    assert fks == {"sessions", "queries"}
    # A session joined through a study points to it (the study migration adds the column in place).
    session_fks = {fk["name"]: fk["referred_table"] for fk in insp.get_foreign_keys("sessions")}
    assert session_fks["fk_sessions_study_id_studies"] == "studies"
    assert set(session_fks.values()) == {"scenarios", "studies"}
    choice = {c["name"]: c["type"] for c in insp.get_columns("answers")}["choice"]
    assert choice.length == 4  # holds "same" (PostgreSQL enforces the length SQLite ignores)
    # Marks: one per session revision, as questions, gone with their session; each question's marks beside it.
    assert ("session_id", "revision") in {tuple(u["column_names"]) for u in insp.get_unique_constraints("marks")}
    assert [fk["referred_table"] for fk in insp.get_foreign_keys("marks")] == ["sessions"]
    assert "marks" in {c["name"] for c in insp.get_columns("queries")}
    backend.dispose()


@pytest.mark.slow
def test_servers_starting_together_migrate_once_and_never_log_the_password(postgres, tmp_path) -> None:
    """Three servers on one fresh database, started at once: the advisory lock lets one migrate. Their URL
    carries a password, which reaches no log and no export. (The first server runs as a deployment does, with
    its prefetch process, whose output goes to the same log; the other two without theirs, which start after
    the migration and never open the database.)"""
    # The throw-away server trusts local connections, so any password is accepted: it only has to stay hidden.
    password = "pw-never-logged-5d1c"
    url = sa.engine.make_url(postgres.url()).set(password=password).render_as_string(hide_password=False)
    servers = []
    for i in range(3):
        d = tmp_path / f"s{i}"
        d.mkdir()
        env = {"TOURPREF_DATABASE_URL": url, "TOURPREF_ADMIN_TOKEN": "admin-for-export"}
        servers.append(Server(d, env if i == 0 else {**env, "TOURPREF_PREFETCH": "0"}))
    try:
        run_in_threads(Server.start, [(s,) for s in servers], timeout=300)
        # Every server serves the same database: a session made on one is answered on the others.
        created = httpx.post(servers[0].url + "/api/v1/sessions", json={"scenario_id": "demo", "questions": 2}).json()
        auth = {"Authorization": f"Bearer {created['token']}"}
        for s in servers[1:]:
            q = httpx.get(s.url + f"/api/v1/sessions/{created['id']}/query", headers=auth).json()
            assert (
                httpx.post(
                    s.url + f"/api/v1/sessions/{created['id']}/answers",
                    headers=auth,
                    json={"query_id": q["query_id"], "choice": "A"},
                ).status_code
                == 201
            )
        assert httpx.get(servers[0].url + f"/api/v1/sessions/{created['id']}", headers=auth).json()["status"] == "done"
        # A whole session and the admin export on the first server: the password is in no answer.
        _session_round(servers[0])
        export = httpx.get(
            servers[0].url + "/api/v1/admin/export", headers={"Authorization": "Bearer admin-for-export"}
        )
        assert export.status_code == 200 and password not in export.text
    finally:
        for s in servers:
            s.stop()
    for s in servers:
        assert password not in s.log.read_text()
    engine = sa.create_engine(url)
    try:
        with engine.connect() as conn:
            assert conn.execute(sa.text("SELECT count(*) FROM alembic_version")).scalar() == 1
            assert conn.execute(sa.text("SELECT count(*) FROM scenarios WHERE kind = 'builtin'")).scalar() >= 1
            assert conn.execute(sa.text("SELECT count(*) FROM scenarios WHERE id = 'demo'")).scalar() == 1
    finally:
        engine.dispose()


@pytest.mark.slow
def test_an_unreachable_database_fails_at_start_with_a_message(tmp_path) -> None:
    url = f"postgresql://tourpref:secret-pw-77@127.0.0.1:{free_port()}/nothing"
    srv = Server(tmp_path, {"TOURPREF_DATABASE_URL": url})
    try:
        srv.start(timeout=60)
        raise AssertionError("the server started without its database")
    except RuntimeError as exc:
        text = str(exc)
    finally:
        srv.stop()
    assert "server exited" in text and "connection" in text.lower() and "127.0.0.1" in text
    assert "secret-pw-77" not in text


def test_compose_postgres_profile_points_the_app_at_its_database() -> None:
    """docker-compose.yml's ``postgres`` profile (not run here: no Docker): the app variant's URL names the
    compose database with the installed driver and credentials, waits for it, and leaves SQLite the default."""
    import re

    import yaml

    from app.config import ROOT

    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    services = compose["services"]
    assert "profiles" not in services["tourpref"]  # plain `docker compose up`: SQLite, as before
    assert "sqlite" in services["tourpref"]["environment"]["TOURPREF_DATABASE_URL"]
    pg, app = services["postgres"], services["tourpref-pg"]
    assert pg["profiles"] == app["profiles"] == ["postgres"]
    assert "ports" not in pg  # the database stays inside the compose network
    env = pg["environment"]
    url = re.sub(r"\$\{TOURPREF_PG_PASSWORD:-([^}]*)\}", r"\1", app["environment"]["TOURPREF_DATABASE_URL"])
    parsed = sa.engine.make_url(url)
    assert parsed.drivername == "postgresql+psycopg" and parsed.host == "postgres" and parsed.port == 5432
    assert (parsed.username, parsed.database) == (env["POSTGRES_USER"], env["POSTGRES_DB"])
    assert parsed.password == re.sub(r"\$\{TOURPREF_PG_PASSWORD:-([^}]*)\}", r"\1", env["POSTGRES_PASSWORD"])
    assert app["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert "--workers" in app["command"]  # several workers: what PostgreSQL is for
    assert all(p.startswith("127.0.0.1:") for p in app["ports"])
    assert pg["volumes"][0].split(":")[0] in compose["volumes"]
