"""``tourpref db backup``: a SQLite backup taken while 10 users answer holds every answer acknowledged before it.

The server is a real uvicorn process (``make_server``), the users are the answering threads of
``test_faults.py`` and the backup is the real command in its own process, on the server's settings. Once every
user has answered again after the backup, all but one stop; that one answers its session to the end. The
refusals run the command in-process (``app.cli.main``) on a real migrated SQLite file.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from app.cli import main as cli
from app.config import ROOT, Settings
from app.db import make_engine, make_sessionmaker
from app.main import migrate
from app.services import Services

from .conftest import Backend
from .test_faults import Answerer, start_session

#: Enough questions that the users are still answering when the backup command (a new process, a few
#: seconds to start) has finished: 10 users answer about a dozen questions a second on the demo.
USERS, QUESTIONS = 10, 20


def answers_in(db: sqlite3.Connection, sid: str) -> list[tuple[str, str, int]]:
    return [
        tuple(r)
        for r in db.execute(
            "SELECT query_id, choice, k FROM answers WHERE session_id = ? AND undone_at IS NULL ORDER BY id", (sid,)
        )
    ]


@pytest.mark.slow
def test_backup_while_users_answer_has_every_answer_acknowledged_before_it(tmp_path: Path, make_server) -> None:
    backend = Backend("sqlite", f"sqlite:///{tmp_path / 'live' / 'tourpref.sqlite3'}")
    srv = make_server(backend)
    users = [Answerer(srv.url, start_session(srv, questions=QUESTIONS, seed=200 + i), seed=i) for i in range(USERS)]
    for u in users:
        u.start()
    deadline = time.monotonic() + 120
    while sum(len(u.acked) for u in users) < 2 * USERS and time.monotonic() < deadline:
        time.sleep(0.02)
    # Acknowledged (201 received) before the backup starts: these must all be in it.
    before = {u.created["id"]: [(q["query_id"], c, q["question"]) for q, c in list(u.acked)] for u in users}
    target = tmp_path / "backups" / "tourpref-backup.sqlite3"
    target.parent.mkdir()
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "db", "backup", str(target)],
        cwd=ROOT,
        env=srv.env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    acked_at_end = [len(u.acked) for u in users]
    after_backup = sum(acked_at_end)
    # Every user answers again after the backup (or has finished); then all but the first stop.
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and any(
        u.is_alive() and len(u.acked) <= n for u, n in zip(users, acked_at_end, strict=True)
    ):
        time.sleep(0.02)
    for u in users[1:]:
        u.stop.set()
    for u in users:
        u.join(timeout=300)
    assert done.returncode == 0, done.stderr
    assert all(not u.is_alive() for u in users)
    assert [u.failure for u in users] == [None] * USERS  # no answer refused
    final = {u.created["id"]: [(q["query_id"], c, q["question"]) for q, c in u.acked] for u in users}
    for u in users:  # every answer acknowledged is the session's; the first user answered it to the end
        summary = httpx.get(
            f"{srv.url}/api/v1/sessions/{u.created['id']}", headers={"Authorization": f"Bearer {u.created['token']}"}
        ).json()
        assert summary["answered"] == len(final[u.created["id"]])
        assert summary["status"] in (("done", "converged") if u is users[0] else ("active", "done", "converged"))
    n_before, n_total = sum(map(len, before.values())), sum(map(len, final.values()))
    assert n_before >= 2 * USERS and n_total > after_backup  # the users were still answering after the backup

    db = sqlite3.connect(f"file:{target}?mode=ro", uri=True)
    try:
        assert db.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "delete"  # one file, no -wal beside it
        in_backup = {sid: answers_in(db, sid) for sid in before}
        answered = dict(db.execute("SELECT id, answered FROM sessions"))
        n_sessions = db.execute("SELECT count(*) FROM sessions").fetchone()[0]
        n_answers = db.execute("SELECT count(*) FROM answers").fetchone()[0]
    finally:
        db.close()
    assert not list(target.parent.glob("*.partial")) and not Path(f"{target}-wal").exists()
    for sid, acked in before.items():
        got = in_backup[sid]
        assert got[: len(acked)] == acked  # every answer acknowledged before the backup began, in order
        assert got == final[sid][: len(got)]  # and nothing that was not acknowledged (or in flight) then
        assert answered[sid] == len(got)  # the session row and its answers are from the same commit
    assert f"{n_sessions} sessions, {n_answers} answers" in done.stdout and f"wrote {target} (" in done.stdout
    n_in_backup = sum(map(len, in_backup.values()))
    print(
        f"\nbackup: {n_before} answers acknowledged before it began, {n_in_backup} in it, "
        f"{after_backup} acknowledged when it finished, {n_total} at the end"
    )

    # The backup is a working database: fresh services on a copy of it serve every session where it stopped.
    restored = tmp_path / "restored"
    restored.mkdir()
    shutil.copy(target, restored / "tourpref.sqlite3")
    settings = Settings.from_env({"TOURPREF_DATA_DIR": str(restored), "TOURPREF_PREFETCH": "0"})
    migrate(settings)
    engine = make_engine(settings.database_url)
    svc = Services(settings, make_sessionmaker(engine))
    try:
        for u in users:
            sess = svc.sessions.authenticate(u.created["id"], u.created["token"])  # the token hashes came along
            assert [(a.query_id, a.choice, a.k) for a in svc.sessions.answers(sess)] == in_backup[sess.id]
            cur = svc.loop.current(sess)
            assert cur.done == (sess.status != "active")
            if not cur.done:
                assert cur.query.k == sess.answered + 1
    finally:
        svc.prefetch.close()
        engine.dispose()


@pytest.fixture
def live(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A migrated SQLite database with the built-in scenarios, configured through the environment."""
    data = tmp_path / "data"
    for k in [k for k in os.environ if k.startswith("TOURPREF_")]:  # hermetic: nothing from outside
        monkeypatch.delenv(k)
    monkeypatch.setenv("TOURPREF_DATA_DIR", str(data))
    monkeypatch.setenv("TOURPREF_PREFETCH", "0")
    settings = Settings.from_env()
    migrate(settings)
    engine = make_engine(settings.database_url)
    svc = Services(settings, make_sessionmaker(engine))
    svc.scenarios.ensure_builtins()
    svc.sessions.create_session("demo", robots=1, questions=2, user_model="noisy", seed=1)
    engine.dispose()
    return data / "tourpref.sqlite3"


def refused(capsys: pytest.CaptureFixture, *args: str) -> str:
    assert cli(["db", "backup", *args]) == 2
    out = capsys.readouterr()
    assert out.out == ""
    return out.err


def test_backup_writes_and_with_force_replaces(live: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / "b.sqlite3"
    assert cli(["db", "backup", str(target)]) == 0
    assert f"wrote {target} ({target.stat().st_size} bytes): 1 session, 0 answers" in capsys.readouterr().out
    target.write_bytes(b"an older backup")
    assert "already exists" in refused(capsys, str(target))
    assert target.read_bytes() == b"an older backup"  # refused: untouched
    assert cli(["db", "backup", "--force", str(target)]) == 0
    capsys.readouterr()
    db = sqlite3.connect(target)
    assert db.execute("SELECT count(*) FROM sessions").fetchone()[0] == 1
    db.close()


def test_backup_refuses_a_missing_directory(live: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / "no" / "such" / "b.sqlite3"
    err = refused(capsys, str(target))
    assert "directory" in err and str(target.parent) in err and "does not exist" in err
    assert not (tmp_path / "no").exists()


def test_backup_refuses_an_existing_file_without_force(live: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / "b.sqlite3"
    target.write_bytes(b"keep me")
    err = refused(capsys, str(target))
    assert "already exists" in err and "--force" in err and str(target) in err
    assert target.read_bytes() == b"keep me" and sorted(p.name for p in tmp_path.iterdir()) == ["b.sqlite3", "data"]


def test_backup_refuses_the_live_database_and_a_directory(live: Path, tmp_path: Path, capsys) -> None:
    size = live.stat().st_size
    assert "live database" in refused(capsys, "--force", str(live))
    assert live.stat().st_size == size
    assert "is a directory" in refused(capsys, "--force", str(tmp_path))


def test_backup_refuses_a_missing_database(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("TOURPREF_DATABASE_URL", f"sqlite:///{tmp_path / 'never-started.sqlite3'}")
    err = refused(capsys, str(tmp_path / "b.sqlite3"))
    assert "no database at" in err and not (tmp_path / "never-started.sqlite3").exists()
    assert not (tmp_path / "b.sqlite3").exists()


@pytest.mark.parametrize(
    "url",
    [
        "postgresql+psycopg://tourpref:s3cret-pw@db.example:5433/tourpref",
        "postgres://tourpref:s3cret-pw@db.example/tourpref",
    ],
)
def test_backup_of_postgresql_says_to_use_pg_dump(url: str, tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("TOURPREF_DATABASE_URL", url)
    err = refused(capsys, str(tmp_path / "b.dump"))
    assert "pg_dump" in err and "postgresql://tourpref@db.example" in err  # a URL pg_dump takes (no +psycopg)
    assert "s3cret-pw" not in err  # the password never reaches the terminal or a log of it
    assert not (tmp_path / "b.dump").exists()
