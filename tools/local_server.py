"""A TourPref server in a subprocess on a free local port: the real app over real HTTP, for the tests and
the benchmarks that drive it from outside (``tourpref bench app``, ``tourpref bench load`` and
``python -m benchmarks.contract``).

The environment is hermetic (no ``TOURPREF_*`` setting leaks in from outside; the caller's ``env`` and the
data folder are all there is). The process runs in a process group of its own, so :meth:`Server.stop`
reaches uvicorn's worker processes too, and ``Server.restart()`` (SIGKILL by default: nothing gets a chance
to flush) starts a new process on the same data folder, which is how the tests check that sessions live in
the database only. Its output goes to ``server.log`` in the data folder and is quoted when it fails to start.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx

from app.config import ROOT

#: How the server is started: uvicorn on the app factory (as in a deployment), or the ``tourpref serve``
#: command line (which reads its own settings and prints its address).
COMMANDS = ("uvicorn", "serve")


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now (another process may take it before it is bound: see start)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until_serving(url: str, proc: subprocess.Popen, timeout: float, log: Path) -> None:
    """Until ``url`` answers ``GET /api/v1/scenarios`` with 200 (ready, not only listening: while the kernels
    load, the port already answers 503 "starting", app/startup.py); RuntimeError (quoting ``log``) when the
    process exits first or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}:\n{log.read_text(errors='replace')}")
        try:
            if httpx.get(url + "/api/v1/scenarios", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"server did not answer within {timeout} s:\n{log.read_text(errors='replace')}")


class Server:
    """One server on the data folder ``data_dir``; ``workers`` > 1 is a uvicorn supervisor and its children."""

    def __init__(
        self, data_dir: Path, env: Mapping[str, str] | None = None, workers: int = 1, command: str = "uvicorn"
    ) -> None:
        if command not in COMMANDS:
            raise ValueError(f"command must be one of {COMMANDS}, got {command!r}")
        self.data_dir = data_dir
        self.workers = workers
        self.command = command
        base = {k: v for k, v in os.environ.items() if not k.startswith("TOURPREF_")}
        self.env = {**base, "TOURPREF_DATA_DIR": str(data_dir), **(env or {})}
        self.proc: subprocess.Popen | None = None
        self.port = 0
        self.log = data_dir / "server.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 60.0) -> Server:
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

    def _argv(self) -> list[str]:
        if self.command == "serve":
            return [
                sys.executable,
                "-m",
                "app.cli",
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                *(["--workers", str(self.workers)] if self.workers > 1 else []),
            ]
        return [
            sys.executable,
            "-m",
            "uvicorn",
            "--factory",
            "app.main:create_app_from_env",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--log-level",
            "warning",
            *(["--workers", str(self.workers)] if self.workers > 1 else []),
        ]

    def _start(self, timeout: float) -> Server:
        self.port = free_port()
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                self._argv(),
                cwd=ROOT,
                env=self.env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # its own process group: stop() signals the workers too
            )
        try:
            wait_until_serving(self.url, self.proc, timeout, self.log)
        except RuntimeError:
            self.stop()
            raise
        return self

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
        assert self.proc is not None  # called only while the server process runs
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def restart(self, sig: int = signal.SIGKILL) -> Server:
        self.stop(sig)
        return self.start()

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=60)


@contextmanager
def serving(url: str | None, env: Mapping[str, str] | None = None, *, prefix: str = "tourpref-") -> Iterator[str]:
    """The base URL the benchmarks talk to: ``url`` when one is given (a running server, left alone), else a
    fresh server with ``env`` on a temporary SQLite folder, stopped and removed afterwards. The start may wait
    for the kernels to compile on a fresh install."""
    if url is not None:
        yield url.rstrip("/")
        return
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        server = Server(Path(tmp), env).start(timeout=300)
        try:
            yield server.url
        finally:
            server.stop()
