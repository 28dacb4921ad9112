"""Several server processes on one database give the same results as one: sessions live in the
database only, so it does not matter which process serves which request.

* ``uvicorn --workers 2``: each session's requests alternate between a connection held by one worker process
  and one held by the other (which process owns a connection is read from ``/proc``), on SQLite and
  PostgreSQL; every question and the learned weights equal those of the same sessions in one process.
* Two separate servers on one database (the two-worker server and a single-process one), every request of a
  session sent to the other server than the last.

One two-worker server and one single-process server per database, shared by the module's tests (each test
makes sessions of its own). The reference, the same sessions in one process, is the app in the test's process
(``tests.inprocess``) on a fresh database of the same kind: what one process answers is the app's, and the
servers are what is at stake.
"""

from __future__ import annotations

import http.client
import json
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pytest

from tests.app.conftest import DEMO_FEATURES
from tests.inprocess import InProcessServer
from tests.threads import run_in_threads
from tools.local_server import Server

from .conftest import Backend, app_on, make_backend, server_on

SEEDS = (11, 12)
QUESTIONS = 4


class Conn:
    """One keep-alive HTTP/1.1 connection (http.client: its socket's port tells which process serves it)."""

    def __init__(self, port: int) -> None:
        self.http = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        self.http.connect()
        self.call("GET", "/api/v1/scenarios")  # accepted and answered: owned by one worker now

    @property
    def local_port(self) -> int:
        return self.http.sock.getsockname()[1]

    def call(self, method: str, path: str, body: Any = None, token: str | None = None) -> tuple[int, Any]:
        headers = {"Content-Type": "application/json"} if body is not None else {}
        if token:
            headers["Authorization"] = f"Bearer {token}"
        self.http.request(method, path, body=None if body is None else json.dumps(body), headers=headers)
        r = self.http.getresponse()
        return r.status, json.loads(r.read() or b"null")

    def close(self) -> None:
        self.http.close()


class Caller(Protocol):
    def call(self, method: str, path: str, body: Any = None, token: str | None = None) -> tuple[int, Any]: ...


class AppConn:
    """:meth:`Conn.call` on the app in this process (TestClient)."""

    def __init__(self, srv: InProcessServer) -> None:
        self.srv = srv

    def call(self, method: str, path: str, body: Any = None, token: str | None = None) -> tuple[int, Any]:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        r = self.srv.request(method, path, json=body, headers=headers)
        return r.status_code, json.loads(r.content or b"null")


def _socket_inodes(pid: int) -> set[int]:
    out = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(int(target[8:-1]))
    return out


def _descendants(pid: int) -> list[int]:
    kids = [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    return kids + [g for k in kids for g in _descendants(k)]


def owner_of(srv: Server, conn: Conn) -> int:
    """The pid of the server process holding the server side of ``conn``."""
    inode = None
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            local_port, remote_port = int(f[1].rsplit(":", 1)[1], 16), int(f[2].rsplit(":", 1)[1], 16)
            if local_port == srv.port and remote_port == conn.local_port:
                inode = int(f[9])
    assert inode is not None, "connection not found in /proc/net/tcp"
    owners = [p for p in [srv.proc.pid, *_descendants(srv.proc.pid)] if inode in _socket_inodes(p)]
    assert len(owners) == 1, owners
    return owners[0]


def chooser(seed: int):
    w = np.random.default_rng(seed).random(DEMO_FEATURES)  # hidden weights of a person on the demo

    def choose(q: dict[str, Any]) -> str:
        phi = {s: np.asarray([f["value"] for f in q["options"][s]["features"]]) for s in "AB"}
        return "A" if phi["A"] @ w >= phi["B"] @ w else "B"

    return choose


def run_sessions(conns_for_step: Callable[[int], Caller]) -> dict[int, dict[str, Any]]:
    """For each seed a session answered to the end; step k of a session uses ``conns_for_step(k)``."""
    out = {}
    for seed in SEEDS:
        choose = chooser(seed)
        step = 0
        status, created = conns_for_step(step).call(
            "POST",
            "/api/v1/sessions",
            {"scenario_id": "demo", "robots": 2, "questions": QUESTIONS, "user_model": "noisy", "seed": seed},
        )
        assert status == 201, created
        sid, token = created["id"], created["token"]
        shown = []
        while True:
            step += 1
            status, q = conns_for_step(step).call("GET", f"/api/v1/sessions/{sid}/query", token=token)
            assert status == 200, q
            if q["done"]:
                break
            shown.append((q["question"], q["incumbent"], q["options"]))
            step += 1
            status, a = conns_for_step(step).call(
                "POST", f"/api/v1/sessions/{sid}/answers", {"query_id": q["query_id"], "choice": choose(q)}, token=token
            )
            assert status == 201, a
        step += 1
        status, res = conns_for_step(step).call("GET", f"/api/v1/sessions/{sid}/result", token=token)
        assert status == 200
        out[seed] = {
            "shown": shown,
            "weights": [w["weight"] for w in res["weights"]],
            "answers": [(a["question"], a["choice"]) for a in res["answers"]],
            "status": res["status"],
        }
    return out


@pytest.fixture(scope="module")
def servers(module_backend: Backend, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, Server]]:
    """A two-worker server and a single-process one on ``module_backend``'s database, started together."""
    two = server_on(module_backend, tmp_path_factory.mktemp("two-workers"), workers=2)
    one = server_on(module_backend, tmp_path_factory.mktemp("one-process"))
    try:
        run_in_threads(Server.start, [(two,), (one,)], timeout=300)
        yield two, one
    finally:
        two.stop()
        one.stop()


@pytest.fixture(scope="module")
def reference(
    module_backend: Backend, request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> dict[int, dict[str, Any]]:
    """The sessions in one process: the app in this process on a fresh database of the same kind."""
    data = tmp_path_factory.mktemp(f"ref-{module_backend.name}")
    ref_backend = make_backend(module_backend.name, request, data)
    srv = app_on(ref_backend, data).start()
    try:
        return run_sessions(lambda step: AppConn(srv))
    finally:
        srv.stop()
        ref_backend.dispose()


@pytest.mark.slow
def test_two_uvicorn_workers_give_the_same_results_as_one(module_backend: Backend, servers, reference) -> None:
    srv = servers[0]
    by_worker: dict[int, Conn] = {}
    opened = []
    # Open connections until both worker processes hold one. Both accept from one shared socket, so while the
    # second worker is still starting (imports, its prefetch process) the first takes every connection: keep
    # trying for a while, with a pause, instead of a fixed number of immediate attempts. uvicorn closes a
    # keep-alive connection idle for 5 s, so the connection already held is used on every try: a second worker
    # slower than that to start must not leave the first connection closed.
    deadline = time.monotonic() + 60
    while len(by_worker) < 2 and time.monotonic() < deadline:
        c = Conn(srv.port)
        opened.append(c)
        if by_worker.setdefault(owner_of(srv, c), c) is not c:
            for held in by_worker.values():
                assert held.call("GET", "/api/v1/scenarios")[0] == 200
            time.sleep(0.2)
    assert len(by_worker) == 2, "the second worker never accepted a connection"
    first, second = by_worker.values()
    answers_before = module_backend.scalar("SELECT count(*) FROM answers")
    try:
        got = run_sessions(lambda step: first if step % 2 == 0 else second)  # every step on the other worker
        assert {owner_of(srv, first), owner_of(srv, second)} == set(by_worker)  # still the same two workers
    finally:
        for c in opened:
            c.close()
    assert got == reference
    stored = module_backend.scalar("SELECT count(*) FROM answers") - answers_before
    assert stored == sum(len(r["answers"]) for r in got.values())


@pytest.mark.slow
def test_two_servers_on_one_database_alternate_requests(servers, reference) -> None:
    a, b = servers
    ca, cb = Conn(a.port), Conn(b.port)
    try:
        got = run_sessions(lambda step: ca if step % 2 == 0 else cb)
    finally:
        ca.close()
        cb.close()
    assert got == reference
