"""A real TourPref server for the app tests: uvicorn in a subprocess on a free port, a temporary SQLite file.

``Server.restart()`` stops the process (SIGKILL by default: nothing gets a chance to flush) and starts a new
one on the same data folder, which is how the tests check that sessions live in the database only.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

import httpx
import pytest

if TYPE_CHECKING:
    from app.services import Service

ROOT = Path(__file__).resolve().parents[2]
ADMIN_TOKEN = "test-admin-token-7f3a"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path, env: dict[str, str] | None = None, workers: int = 1) -> None:
        self.data_dir = data_dir
        self.workers = workers  # uvicorn worker processes (> 1: a supervisor and its children)
        # Hermetic: no TOURPREF_* setting leaks in from the outer environment.
        base = {k: v for k, v in os.environ.items() if not k.startswith("TOURPREF_")}
        self.env = {**base, "TOURPREF_DATA_DIR": str(data_dir), **(env or {})}
        self.proc: subprocess.Popen | None = None
        self.port = 0
        self.log = data_dir / "server.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 60.0) -> "Server":
        for _ in range(3):  # a free port can be taken by another process before uvicorn binds it: try another
            offset = self.log.stat().st_size if self.log.exists() else 0
            try:
                return self._start(timeout)
            except RuntimeError:
                with open(self.log, errors="replace") as fh:
                    fh.seek(offset)
                    if "address already in use" not in fh.read().lower():
                        raise
        return self._start(timeout)

    def _start(self, timeout: float) -> "Server":
        self.port = free_port()
        log = open(self.log, "a")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "app.main:create_app_from_env",
             "--host", "127.0.0.1", "--port", str(self.port), "--log-level", "warning",
             *(["--workers", str(self.workers)] if self.workers > 1 else [])],
            cwd=ROOT, env=self.env, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True,  # its own process group: stop() signals the workers too
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}:\n{self.log.read_text()}")
            try:
                if httpx.get(self.url + "/api/v1/scenarios", timeout=2).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"server did not answer within {timeout} s:\n{self.log.read_text()}")

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self._signal_group(sig)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self._signal_group(signal.SIGKILL)
                self.proc.wait()
        if self.proc is not None and sig == signal.SIGKILL:
            self._signal_group(signal.SIGKILL)  # worker children outlive a killed supervisor otherwise
        self.proc = None

    def _signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def restart(self, sig: int = signal.SIGKILL) -> "Server":
        self.stop(sig)
        return self.start()

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=60)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One server per test module, admin enabled."""
    srv = Server(tmp_path_factory.mktemp("tourpref"), {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


@pytest.fixture
def fresh_server(tmp_path: Path) -> Iterator[Server]:
    """A server of its own (for restarts and for counting everything stored)."""
    srv = Server(tmp_path, {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


def admin_export(srv: Server) -> dict:
    r = srv.client(ADMIN_TOKEN).get("/api/v1/admin/export")
    assert r.status_code == 200, r.text
    return r.json()


def small_upload(name: str = "Test reef", depot=(146.0, -18.0), **extra) -> dict:
    """Three square regions near (146, -18) and a point region."""
    def square(x: float, y: float, d: float = 0.05) -> dict:
        return {"type": "Polygon", "coordinates": [[[x, y], [x + d, y], [x + d, y + d], [x, y + d], [x, y]]]}

    feats = [
        {"type": "Feature", "properties": {"name": f"{name} {i}"}, "geometry": square(146.0 + 0.1 * i, -18.1 + 0.05 * i)}
        for i in range(3)
    ]
    feats.append({"type": "Feature", "properties": {"name": "Buoy"}, "geometry": {"type": "Point", "coordinates": [146.2, -17.9]}})
    return {"type": "FeatureCollection", "features": feats, "depot": list(depot), **extra}


@pytest.fixture
def make_service(tmp_path: Path) -> Iterator[Callable[..., Service]]:
    """``make_service(data_dir=tmp_path, **env)`` -> an in-process Service on a migrated SQLite file, with the
    built-ins inserted; its prefetch pool and database engine are closed at the end of the test."""
    from app.config import Settings
    from app.db import make_engine, make_sessionmaker
    from app.main import migrate
    from app.services import Service

    made: list[tuple[Service, object]] = []

    def make(data_dir: Path | None = None, **env: str) -> Service:
        settings = Settings.from_env({"TOURPREF_DATA_DIR": str(data_dir or tmp_path), **env})
        migrate(settings)
        engine = make_engine(settings.database_url)
        svc = Service(settings, make_sessionmaker(engine))
        made.append((svc, engine))
        svc.ensure_builtins()
        return svc

    yield make
    for svc, engine in made:
        svc.prefetch.close()
        engine.dispose()
