"""The app in the test's own process, for the tests where no real server behaviour is at stake (validation,
4xx answers, what is stored): FastAPI's TestClient over :func:`app.main.create_app`, the same settings, the same
database and the same routes as ``tools.local_server.Server`` runs under uvicorn, without starting a process,
importing the app again and loading the kernels again (seconds per server).

:class:`InProcessServer` has the part of ``Server``'s interface those tests use (``start``, ``stop``,
``client(token)``, ``url``, ``data_dir``), so a test reads the same with either. Restarts, SIGKILL, worker
processes, raw sockets, logs, timeouts and pages in a browser stay on real servers.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from fastapi.testclient import TestClient
from httpx import Response

from app.config import Settings
from app.main import create_app


class InProcessServer:
    """The app in this process; requests go through TestClient (no socket), one client per token."""

    url = "http://testserver"

    def __init__(self, data_dir: Path, env: Mapping[str, str] | None = None) -> None:
        self.data_dir = data_dir
        # Hermetic, as Server is: no TOURPREF_* setting of the test process leaks in. No prefetch process
        # unless asked for: it is a server's (seconds to start), and a question computed on demand is the
        # same question (tests/app/test_services.py holds the prefetch to that).
        self.env = {"TOURPREF_DATA_DIR": str(data_dir), "TOURPREF_PREFETCH": "0", **(env or {})}
        self._main: TestClient | None = None
        self._clients: dict[str | None, TestClient] = {}

    def start(self) -> InProcessServer:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        app = create_app(Settings.from_env(self.env))
        self._main = TestClient(app, base_url=self.url, raise_server_exceptions=False, follow_redirects=False)
        self._main.__enter__()  # the app's lifespan: its shutdown closes the prefetch pool and the engine
        return self

    def stop(self) -> None:
        for c in self._clients.values():
            c.close()
        self._clients.clear()
        if self._main is not None:
            self._main.__exit__(None, None, None)
            self._main = None

    def request(self, method: str, path: str, *, cookies: dict[str, str] | None = None, **kw: object) -> Response:
        """One request from a fresh client (no cookie jar, as ``httpx.request`` sends it), ``cookies`` its
        only cookies."""
        assert self._main is not None, "start() the server first"
        c = TestClient(
            self._main.app, base_url=self.url, raise_server_exceptions=False, follow_redirects=False, cookies=cookies
        )
        try:
            return c.request(method, path, **kw)  # type: ignore[arg-type]
        finally:
            c.close()

    def get(self, path: str, **kw: object) -> Response:
        return self.request("GET", path, **kw)

    def post(self, path: str, **kw: object) -> Response:
        return self.request("POST", path, **kw)

    def new_client(self) -> TestClient:
        """A client of its own, with its own cookie jar (a browser's), as ``httpx.Client(base_url=url)``."""
        assert self._main is not None, "start() the server first"
        c = TestClient(self._main.app, base_url=self.url, raise_server_exceptions=False, follow_redirects=False)
        self._clients[f"new-{len(self._clients)}"] = c
        return c

    def client(self, token: str | None = None) -> TestClient:
        """A client of the app (one per token, kept), as ``Server.client`` gives one: a 5xx is a response (not
        an exception), and redirects are not followed (httpx's default)."""
        assert self._main is not None, "start() the server first"
        if token in self._clients:
            return self._clients[token]
        c = TestClient(
            self._main.app,
            base_url=self.url,
            raise_server_exceptions=False,
            follow_redirects=False,
            headers={"Authorization": f"Bearer {token}"} if token else None,
        )
        self._clients[token] = c
        return c
