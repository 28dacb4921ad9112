"""A real, throw-away PostgreSQL server for the tests and ``tourpref bench load --database postgresql``.

``scripts/test`` installs Debian's ``postgresql`` when it is missing; this module finds its binaries, makes a
cluster in a temporary folder, starts it on a free loopback port and stops it at the end of the session.
Set ``TOURPREF_TEST_POSTGRES_URL`` to use an existing server instead. PostgreSQL refuses to run as root, so
as root the cluster belongs to (and runs as) the ``postgres`` system user that the Debian package creates.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import subprocess
import tempfile
import uuid
from pathlib import Path

from .local_server import free_port


def find_bin_dir() -> Path | None:
    """The folder holding ``pg_ctl`` and ``initdb`` (newest Debian version first, then PATH)."""
    for d in sorted(glob.glob("/usr/lib/postgresql/*/bin"), key=lambda p: int(Path(p).parent.name), reverse=True):
        if Path(d, "pg_ctl").exists() and Path(d, "initdb").exists():
            return Path(d)
    found = shutil.which("pg_ctl")
    return Path(found).parent if found and shutil.which("initdb") else None


class PostgresServer:
    """A temporary PostgreSQL cluster on 127.0.0.1; :meth:`url` hands out fresh databases."""

    def __init__(self, bin_dir: Path) -> None:
        self.bin_dir = bin_dir
        self.port = free_port()
        self.root = Path(tempfile.mkdtemp(prefix="tourpref-pg-"))
        self.data = self.root / "data"
        self.user = "postgres" if os.geteuid() == 0 else pwd.getpwuid(os.geteuid()).pw_name
        self._run_as = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        if os.geteuid() == 0:
            shutil.chown(self.root, user="postgres")

    def _cmd(self, *args: str) -> None:
        subprocess.run([*self._run_as, *args], check=True, capture_output=True, text=True, timeout=120)

    def start(self) -> PostgresServer:
        self._cmd(str(self.bin_dir / "initdb"), "-D", str(self.data), "-A", "trust", "-U", "tourpref", "-E", "UTF8")
        self.resume()
        return self

    def resume(self) -> None:
        """Start the server on its data folder and port (again, after :meth:`halt`), once it accepts connections."""
        opts = f"-p {self.port} -h 127.0.0.1 -k {self.root} -c fsync=off -c max_connections=200"
        self._cmd(
            str(self.bin_dir / "pg_ctl"), "-D", str(self.data), "-o", opts, "-l", str(self.root / "log"), "-w", "start"
        )

    def halt(self) -> None:
        """Stop the server as an operator's restart does (``-m fast``: sessions are cut, transactions rolled
        back), keeping its data for :meth:`resume`."""
        self._cmd(str(self.bin_dir / "pg_ctl"), "-D", str(self.data), "-m", "fast", "-w", "stop")

    def stop(self) -> None:
        try:
            self._cmd(str(self.bin_dir / "pg_ctl"), "-D", str(self.data), "-m", "immediate", "-w", "stop")
        finally:
            shutil.rmtree(self.root, ignore_errors=True)

    @property
    def admin_url(self) -> str:
        return f"postgresql+psycopg://tourpref@127.0.0.1:{self.port}/postgres"

    def url(self) -> str:
        """A URL to a new, empty database on this server."""
        return create_database(self.admin_url)


class ExternalPostgres:
    """An existing server named by ``TOURPREF_TEST_POSTGRES_URL``; databases are created on it."""

    def __init__(self, url: str) -> None:
        self.admin_url = url

    def url(self) -> str:
        return create_database(self.admin_url)

    def stop(self) -> None:
        pass


def create_database(admin_url: str) -> str:
    """Create an empty database with a random name on the server of ``admin_url``; return its URL."""
    import sqlalchemy as sa

    name = "t_" + uuid.uuid4().hex[:12]
    engine = sa.create_engine(admin_url, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as conn:
            conn.execute(sa.text(f'CREATE DATABASE "{name}"'))
    finally:
        engine.dispose()
    return sa.engine.make_url(admin_url).set(database=name).render_as_string(hide_password=False)
