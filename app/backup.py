"""``tourpref db backup PATH``: a consistent copy of the SQLite database, safe while the server writes.

The copy is made with SQLite's online backup API (:meth:`sqlite3.Connection.backup`) in one step, that is
inside one read transaction on the live database: in WAL mode a reader never blocks the server's writer, and
what it reads is the database as of one commit. So every answer the server acknowledged before the backup
began is in the copy, and no transaction is in it by halves. The live file is opened read-only.

The copy is written next to PATH under a temporary name, checked (``PRAGMA integrity_check``), synced, and
only then renamed to PATH, so a failed or interrupted backup never leaves half a file at PATH and ``--force``
replaces an earlier backup only with a complete one. The copy is one self-contained file (rollback journal
mode, no ``-wal`` beside it) with the live file's permissions: it holds the same data, token hashes included.

A PostgreSQL database is backed up with ``pg_dump`` instead (docs/reliability.md, "Backups"); this command
says so and stops. Settings come from the environment exactly as ``tourpref serve`` reads them.
"""

from __future__ import annotations

import argparse
import os
import secrets
import sqlite3
import stat
import sys
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy.engine import URL, make_url

from .db import SQLITE_BUSY_TIMEOUT_MS, normalise_url


class BackupRefused(Exception):
    """The backup cannot be made as asked; the message names the problem. Nothing was written."""


@dataclass(frozen=True)
class BackupReport:
    """What a backup wrote."""

    path: Path
    bytes: int
    scenarios: int
    sessions: int
    answers: int
    undone: int

    def line(self) -> str:
        return (
            f"wrote {self.path} ({_count(self.bytes, 'byte')}): {_count(self.sessions, 'session')}, "
            f"{_count(self.answers, 'answer')} ({self.undone} of them undone), "
            f"{_count(self.scenarios, 'scenario')}; integrity check ok"
        )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("db", help="database maintenance (settings: TOURPREF_DATABASE_URL, TOURPREF_DATA_DIR)")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    b = actions.add_parser(
        "backup",
        help="copy the SQLite database to PATH, safe while the server writes",
        description="Copy the SQLite database to PATH with SQLite's online backup API, "
        "safe while the server writes. For PostgreSQL use pg_dump (docs/reliability.md).",
    )
    b.add_argument("path", metavar="PATH", type=Path, help="the backup file to write (its folder must exist)")
    b.add_argument("--force", action="store_true", help="replace PATH if it exists")
    b.set_defaults(func=run_backup)


def run_backup(args: argparse.Namespace) -> int:
    """The ``db backup`` command: 0 when written, 2 when refused, 1 when SQLite failed during the copy."""
    from .config import Settings, SettingsError

    try:
        settings = Settings.from_env()
        report = backup(settings.database_url, args.path, force=args.force)
    except (SettingsError, BackupRefused) as exc:
        print(f"tourpref db backup: {exc}", file=sys.stderr)
        return 2
    except (sqlite3.Error, OSError) as exc:
        print(f"tourpref db backup: the backup failed and {args.path} was not written: {exc}", file=sys.stderr)
        return 1
    print(f"tourpref db backup: {report.line()}", flush=True)
    return 0


def sqlite_file(database_url: str) -> Path:
    """The SQLite file of ``database_url``, or BackupRefused naming what else it is."""
    url = make_url(normalise_url(database_url))
    backend = url.get_backend_name()
    if backend != "sqlite":
        # pg_dump takes libpq URLs (no "+psycopg"); the password stays out of the message (and any log of it).
        libpq = URL.create(
            backend, username=url.username, host=url.host, port=url.port, database=url.database, query=url.query
        ).render_as_string(hide_password=False)
        raise BackupRefused(
            f"TOURPREF_DATABASE_URL is a {backend} database, not SQLite: back it up with pg_dump, e.g. "
            f"pg_dump --format=custom --file=BACKUP.dump '{libpq}' (password from PGPASSWORD or ~/.pgpass)"
        )
    if not url.database or url.database == ":memory:":
        raise BackupRefused("TOURPREF_DATABASE_URL is an in-memory SQLite database: there is no file to back up")
    return Path(url.database)


def check_target(source: Path, target: Path, *, force: bool) -> None:
    """Refuse (BackupRefused) a target that would lose data or cannot be written; nothing is touched."""
    if not source.is_file():
        raise BackupRefused(
            f"there is no database at {source} (check TOURPREF_DATA_DIR / TOURPREF_DATABASE_URL; "
            "the server creates it when it first starts)"
        )
    if target.exists() and target.samefile(source):
        raise BackupRefused(f"{target} is the live database itself: give the backup another file name")
    if target.is_dir():
        raise BackupRefused(
            f"{target} is a directory: give the backup file's name, e.g. {target / 'tourpref-backup.sqlite3'}"
        )
    if not target.parent.is_dir():
        raise BackupRefused(f"the directory {target.parent} does not exist: create it first, or choose another PATH")
    if target.exists() and not force:
        raise BackupRefused(f"{target} already exists: add --force to replace it, or choose another PATH")
    if not os.access(target.parent, os.W_OK | os.X_OK):
        raise BackupRefused(f"the directory {target.parent} is not writable by this user: choose another PATH")


def backup(database_url: str, target: Path, *, force: bool = False) -> BackupReport:
    """Copy the SQLite database of ``database_url`` to ``target`` (see the module docstring)."""
    source = sqlite_file(database_url)
    target = Path(target)
    check_target(source, target, force=force)
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.partial")
    try:
        src = sqlite3.connect(source.resolve().as_uri() + "?mode=ro", uri=True, timeout=SQLITE_BUSY_TIMEOUT_MS / 1000)
        try:
            dst = sqlite3.connect(tmp)
            try:
                src.backup(dst)  # pages=-1: the whole database in one step, one read transaction: one snapshot
                dst.execute("PRAGMA journal_mode=DELETE")  # the live file is WAL; the copy is one file on its own
                check = dst.execute("PRAGMA integrity_check").fetchall()
                if check != [("ok",)]:
                    raise sqlite3.DatabaseError(f"the copy failed its integrity check: {check[:5]}")
                report = _counts(dst, target)
            finally:
                dst.close()
        finally:
            src.close()
        os.chmod(tmp, stat.S_IMODE(source.stat().st_mode))
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        _fsync_dir(target.parent)
    finally:
        tmp.unlink(missing_ok=True)
    return BackupReport(target, target.stat().st_size, *report)


def _counts(db: sqlite3.Connection, target: Path) -> tuple[int, int, int, int]:
    """Scenarios, sessions, answers and undone answers in the copy (an unmigrated file has none)."""
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if not {"scenarios", "sessions", "answers"} <= tables:
        raise BackupRefused(
            f"the database has no TourPref tables (found {sorted(tables)}): is it the right file? "
            f"nothing was written to {target}"
        )

    def one(sql: str) -> int:
        return int(db.execute(sql).fetchone()[0])

    return (
        one("SELECT count(*) FROM scenarios"),
        one("SELECT count(*) FROM sessions"),
        one("SELECT count(*) FROM answers"),
        one("SELECT count(*) FROM answers WHERE undone_at IS NOT NULL"),
    )


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable (a crash right after the command must not lose the new directory entry).

    Best effort: some file systems refuse to sync a directory, and by now the complete backup is at PATH.
    """
    try:
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
