"""Faults, on SQLite and on PostgreSQL, through real uvicorn servers.

* SIGKILL in the middle of sessions, restart on the same database: every acknowledged answer is stored, every
  session resumes at the right question, nothing is half-written.
* A double click or a retried request (the same ``query_id`` many times at once) stores one answer.
* A person contradicting themselves (an empty polyhedron) never gets a 5xx; the session goes on as core says.
* Huge uploads are refused (413/422) before the server reads or builds them.

The SIGKILL test has servers of its own (it kills one); the duplicate-answer and upload tests share one server
per database (each counts what it stores itself).
"""

from __future__ import annotations

import json
import signal
import socket
import sqlite3
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest

from app.config import MAX_COORDINATES, MAX_REGIONS, MAX_UPLOAD_BYTES, MAX_VERTICES
from benchmarks.load import UserRun, replay, scenario_from_api
from core import learning
from core.learning.polytope import Polytope
from tests.threads import run_in_threads
from tools.local_server import Server

from .conftest import Backend, server_on

Q = "/api/v1/sessions/{}/query"
A = "/api/v1/sessions/{}/answers"


@pytest.fixture(scope="module")
def module_server(module_backend: Backend, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One real server on the module's database, for the tests that need a server but not a fresh one."""
    srv = server_on(module_backend, tmp_path_factory.mktemp("server")).start()
    yield srv
    srv.stop()


def start_session(srv, **body: Any) -> dict[str, Any]:
    body = {"scenario_id": "demo", "robots": 2, "questions": 6, "user_model": "noisy", **body}
    r = srv.client().post("/api/v1/sessions", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def stored_answers(backend: Backend, sid: str) -> list[tuple[str, str, int]]:
    return [
        tuple(r)
        for r in backend.rows(
            "SELECT query_id, choice, k FROM answers WHERE session_id = :s AND undone_at IS NULL ORDER BY id", s=sid
        )
    ]


def check_consistent(backend: Backend, sid: str) -> int:
    """The session row, its answers and its learner state tell the same story (nothing half-written)."""
    answered, revision, status, state = backend.rows(
        "SELECT answered, revision, status, state FROM sessions WHERE id = :s", s=sid
    )[0]
    state = json.loads(state) if isinstance(state, str) else state
    rows = stored_answers(backend, sid)
    assert answered == len(rows) == len(state["answers"]) == state["step"]
    undone = backend.scalar("SELECT count(*) FROM answers WHERE session_id = :s AND undone_at IS NOT NULL", s=sid)
    assert revision == answered + 2 * undone  # each answer moves it on once, each undo once more
    assert [k for _, _, k in rows] == list(range(1, answered + 1))
    # Every answer belongs to a stored question of the same number.
    for qid, _, k in rows:
        assert backend.scalar("SELECT k FROM queries WHERE id = :q AND session_id = :s", q=qid, s=sid) == k
    # The stored state equals the last answer's state_after (the answer and the session moved together).
    if rows:
        after = backend.scalar("SELECT state_after FROM answers WHERE query_id = :q", q=rows[-1][0])
        after = json.loads(after) if isinstance(after, str) else after
        assert after == state
    return answered


class Answerer(threading.Thread):
    """A user answering as fast as they can until the session ends, the server goes away or ``stop`` is set
    (checked before each question)."""

    def __init__(self, url: str, created: dict[str, Any], seed: int) -> None:
        super().__init__(daemon=True)
        self.url, self.created = url, created
        self.rng = np.random.default_rng(seed)
        self.acked: list[tuple[dict[str, Any], str]] = []  # (question shown, choice) answered with 201
        self.in_flight: tuple[dict[str, Any], str] | None = None  # posted, no answer received
        self.shown: dict[str, dict[str, Any]] = {}
        #: What went wrong other than the server going away (checked by the test, in its own thread: an
        #: assert in this thread would only be a warning).
        self.failure: str | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        sid = self.created["id"]
        try:
            with httpx.Client(
                base_url=self.url, timeout=30, headers={"Authorization": f"Bearer {self.created['token']}"}
            ) as c:
                while not self.stop.is_set():
                    q = c.get(Q.format(sid)).json()
                    if q["done"]:
                        return
                    self.shown[q["query_id"]] = q
                    choice = "A" if self.rng.random() < 0.5 else "B"
                    self.in_flight = (q, choice)
                    r = c.post(A.format(sid), json={"query_id": q["query_id"], "choice": choice})
                    if r.status_code != 201:
                        self.failure = f"answer {q['question']}: {r.status_code} {r.text}"
                        return
                    self.acked.append((q, choice))
                    self.in_flight = None
        except httpx.HTTPError:
            return  # the server was killed


@pytest.mark.slow
def test_sigkill_mid_session_loses_no_acknowledged_answer(backend: Backend, make_server) -> None:
    srv = make_server(backend)
    # Six questions each: the kill comes after 12 answers of the 30, so every user is in the middle of its session.
    users = [Answerer(srv.url, start_session(srv, questions=6, seed=100 + i), seed=i) for i in range(5)]
    for u in users:
        u.start()
    deadline = time.monotonic() + 60
    while sum(len(u.acked) for u in users) < 12 and time.monotonic() < deadline:
        time.sleep(0.02)
    srv.stop(signal.SIGKILL)  # mid-request for most users: no shutdown, no flush
    for u in users:
        u.join(timeout=30)
    assert not any(u.is_alive() for u in users), "a user still answering 30 s after the kill"
    assert [u.failure for u in users] == [None] * len(users)
    acked_before = sum(len(u.acked) for u in users)
    assert acked_before >= 12

    if backend.name == "sqlite":
        db = sqlite3.connect(f"file:{backend.sqlite_path}?mode=ro", uri=True)
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        db.close()
    srv.start()  # same database, new process

    for u in users:
        sid = u.created["id"]
        n = check_consistent(backend, sid)
        stored = stored_answers(backend, sid)
        want = [(q["query_id"], c, q["question"]) for q, c in u.acked]
        # Every acknowledged answer is there, in order; at most the one in flight at the kill is also there.
        assert stored[: len(want)] == want
        assert len(stored) - len(want) in (0, 1)
        if len(stored) > len(want):
            q, c = u.in_flight
            assert stored[-1] == (q["query_id"], c, q["question"])
            u.acked.append(u.in_flight)
        with httpx.Client(base_url=srv.url, headers={"Authorization": f"Bearer {u.created['token']}"}) as c:
            q = c.get(Q.format(sid)).json()
            if not q["done"]:
                assert q["question"] == n + 1  # resumes at the right question
                if q["query_id"] in u.shown:  # the question stored before the kill is asked again, identical
                    assert q["options"] == u.shown[q["query_id"]]["options"]
        # Finish the session after the restart; the weights equal a replay through core of all answers.
        u.in_flight = None
        u.run()
        assert u.failure is None and u.in_flight is None
        detail = httpx.get(f"{srv.url}/api/v1/scenarios/demo").json()
        run = UserRun(0, created=u.created, answered=u.acked)
        state, _ = replay(detail, run)
        res = httpx.get(
            f"{srv.url}/api/v1/sessions/{sid}/result", headers={"Authorization": f"Bearer {u.created['token']}"}
        ).json()
        scen = scenario_from_api(detail, run.created["budgets_m"])
        assert [w["weight"] for w in res["weights"]] == learning.estimate(scen, state).tolist()
        assert res["estimate"] == learning.estimate_kind(state.method)
        assert check_consistent(backend, sid) == res["answered"] == len(u.acked)


@pytest.mark.slow
def test_concurrent_duplicate_answers_store_one(module_backend: Backend, module_server: Server) -> None:
    backend, srv = module_backend, module_server
    created = start_session(srv, questions=3, seed=3)
    sid, auth = created["id"], {"Authorization": f"Bearer {created['token']}"}
    q = httpx.get(srv.url + Q.format(sid), headers=auth).json()
    barrier = threading.Barrier(8, timeout=60)

    def submit(choice: str) -> int:
        with httpx.Client(base_url=srv.url, headers=auth, timeout=60) as c:
            barrier.wait()
            return c.post(A.format(sid), json={"query_id": q["query_id"], "choice": choice}).status_code

    codes = run_in_threads(submit, [("AB"[i % 2],) for i in range(8)])  # even both choices
    assert sorted(codes) == [201] + [409] * 7
    assert backend.scalar("SELECT count(*) FROM answers WHERE session_id = :s", s=sid) == 1
    assert check_consistent(backend, sid) == 1

    # A stale query_id (already answered, and after an undo the undone one) gets 409 and records nothing.
    r = httpx.post(srv.url + A.format(sid), headers=auth, json={"query_id": q["query_id"], "choice": "A"})
    assert r.status_code == 409 and "query_id" in r.json()["detail"]
    q2 = httpx.get(srv.url + Q.format(sid), headers=auth).json()
    assert httpx.post(srv.url + f"/api/v1/sessions/{sid}/undo", headers=auth).status_code == 200
    r = httpx.post(srv.url + A.format(sid), headers=auth, json={"query_id": q2["query_id"], "choice": "A"})
    assert r.status_code == 409
    assert check_consistent(backend, sid) == 0

    # The same through the page form (a double click in the browser): one recorded, the other sees a notice.
    q3 = httpx.get(srv.url + Q.format(sid), headers=auth).json()
    cookies = {"tourpref_session": created["token"]}
    barrier = threading.Barrier(2, timeout=60)

    def click() -> str:
        with httpx.Client(base_url=srv.url, cookies=cookies, timeout=60) as c:
            barrier.wait()
            r = c.post(f"/s/{sid}/answer", data={"query_id": q3["query_id"], "choice": "B"})
            return r.headers.get("location", str(r.status_code))

    outcomes = run_in_threads(click, [()] * 2)
    assert sorted(outcomes) == [f"/s/{sid}", f"/s/{sid}?notice=stale"]
    assert check_consistent(backend, sid) == 1


@pytest.mark.slow
@pytest.mark.parametrize("user_model", ["noisy", "deterministic"])
def test_self_contradicting_person_never_gets_a_5xx(backend: Backend, make_app, user_model: str) -> None:
    """A person who changes their mind: the cuts become inconsistent (the polyhedron loses its interior). In
    process: what the learner and the app make of the answers is at stake, not the server."""
    srv = make_app(backend)
    created = start_session(srv, questions=20, seed=21, user_model=user_model)
    sid = created["id"]
    detail = srv.get("/api/v1/scenarios/demo").json()
    run = UserRun(0, created=created)
    given: list[np.ndarray] = []  # the cuts this person's answers made
    c = srv.client(created["token"])
    while True:
        r = c.get(Q.format(sid))
        assert r.status_code == 200, r.text
        q = r.json()
        if q["done"]:
            break
        inc = q["incumbent"]
        new = "B" if inc == "A" else "A"
        phi = {s: np.asarray([f["value"] for f in q["options"][s]["features"]]) for s in "AB"}
        # Three answers for more visits, then for fewer: a person changing their mind. Once an answer can
        # leave no weights that agree with every answer so far, the person gives that one.
        more = phi[new].sum() > phi[inc].sum()
        choice = new if more == (q["question"] <= 3) else inc
        for option in (new, inc):
            other = inc if option == new else new
            if not Polytope(len(phi[option]), given + [phi[option] - phi[other]]).has_interior():
                choice = option
                break
        given.append(phi[choice] - phi[inc if choice == new else new])
        r = c.post(A.format(sid), json={"query_id": q["query_id"], "choice": choice})
        assert r.status_code == 201, r.text
        run.answered.append((q, choice))
    res = c.get(f"/api/v1/sessions/{sid}/result")
    assert res.status_code == 200, res.text
    res = res.json()
    state, converged = replay(detail, run)  # the server asked exactly what core asks, answer after answer
    cuts = state.polytope().cuts
    assert not state.polytope().has_interior(), "the answers were meant to contradict each other"
    # The first answer after which no weights agree with all answers; the session went on after it.
    first_empty = next(k for k in range(1, len(cuts) + 1) if not Polytope(state.dim, cuts[:k]).has_interior())
    assert len(cuts) > first_empty  # answers after the contradiction were taken and used
    assert res["status"] == ("done" if len(run.answered) == created["questions"] else "converged")
    assert converged == (res["status"] == "converged")
    w = np.asarray([x["weight"] for x in res["weights"]])
    scen = scenario_from_api(detail, created["budgets_m"])
    assert (
        w.tolist() == learning.estimate(scen, state).tolist() and np.all(np.isfinite(w)) and w.sum() == pytest.approx(1)
    )


def _raw_request(port: int, head: bytes, body: bytes = b"", timeout: float = 20) -> bytes:
    """Send ``head`` (and maybe part of a body) on a raw socket and read the response until it closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(head + body)
        chunks = []
        try:
            while True:
                data = s.recv(65536)
                if not data:
                    break
                chunks.append(data)
                if b"\r\n\r\n" in b"".join(chunks):
                    whole = b"".join(chunks)
                    head_end = whole.index(b"\r\n\r\n") + 4
                    length = [
                        int(line.split(b":")[1])
                        for line in whole[:head_end].split(b"\r\n")
                        if line.lower().startswith(b"content-length:")
                    ]
                    if length and len(whole) - head_end >= length[0]:
                        break
        except TimeoutError:
            pass
    return b"".join(chunks)


@pytest.mark.slow
def test_huge_uploads_are_refused_before_any_heavy_work(module_backend: Backend, module_server: Server) -> None:
    backend, srv = module_backend, module_server
    before = backend.counts()
    # 1. A declared gigabyte: answered 413 from the headers alone (the body is never sent, so a server that
    #    tried to read it would hang until the socket timeout instead of answering).
    for path, ctype in (("/api/v1/scenarios", "application/json"), ("/upload", "multipart/form-data; boundary=x")):
        head = (
            f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: {ctype}\r\n"
            f"Content-Length: 1000000000\r\nConnection: close\r\n\r\n"
        ).encode()
        t0 = time.monotonic()
        resp = _raw_request(srv.port, head, b"{")
        assert resp.startswith(b"HTTP/1.1 413"), (path, resp[:300])
        assert b"bytes" in resp
        assert time.monotonic() - t0 < 15  # not the socket timeout (a bound, not a speed claim)

    # 2. A streamed body with no declared length: cut off once over the limit.
    def stream():
        yield b'{"type": "FeatureCollection", "features": ['
        for _ in range(MAX_UPLOAD_BYTES // 10_000 + 2):
            yield b" " * 10_000

    r = httpx.post(srv.url + "/api/v1/scenarios", content=stream(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "bytes" in r.json()["detail"]

    # 3. Small bodies that would be expensive to build: too many regions, too many coordinates, nesting.
    def square(x: float) -> dict:
        return {
            "type": "Polygon",
            "coordinates": [[[x, -18], [x + 1e-3, -18], [x + 1e-3, -17.999], [x, -17.999], [x, -18]]],
        }

    def fc(geoms: list) -> dict:
        return {
            "type": "FeatureCollection",
            "depot": [146.0, -18.0],
            "features": [{"type": "Feature", "properties": {}, "geometry": g} for g in geoms],
        }

    ring = [[146 + 1e-7 * i, -18 + 1e-7 * (i % 2)] for i in range(MAX_COORDINATES + 1)]
    cases = [
        (fc([square(146 + 0.002 * i) for i in range(MAX_REGIONS + 1)]), 413, "regions"),
        (fc([{"type": "Polygon", "coordinates": [ring + [ring[0]]]}]), 413, "coordinates"),
        (fc([{"type": "MultiPoint", "coordinates": [[146.1, -18]] * (MAX_COORDINATES + 1)}]), 413, "coordinates"),
        # Few coordinates, but each a vertex: a distance matrix of this many squared would exhaust memory.
        (
            fc([{"type": "MultiPoint", "coordinates": [[146 + 1e-4 * i, -18] for i in range(MAX_VERTICES + 1)]}]),
            413,
            "observation vertices",
        ),
        (
            fc(
                [{"type": "MultiPoint", "coordinates": [[146 + 1e-4 * i, -18] for i in range(MAX_VERTICES - 500)]}]
                + [square(147 + 0.002 * i) for i in range(101)]
            ),
            413,
            "observation vertices",
        ),  # 2000 + 101 x 5
        (
            b'{"type": "FeatureCollection", "depot": [146, -18], "features": ' + b"[" * 50_000 + b"]" * 50_000 + b"}",
            422,
            "deeply",
        ),
    ]
    for body, status, word in cases:
        content = body if isinstance(body, bytes) else json.dumps(body).encode()
        r = httpx.post(
            srv.url + "/api/v1/scenarios", content=content, headers={"Content-Type": "application/json"}, timeout=60
        )
        assert r.status_code == status, r.text[:300]
        assert word in r.json()["detail"]
    # The same limits on the browser's upload form.
    big = json.dumps(fc([square(146 + 0.002 * i) for i in range(MAX_REGIONS + 1)])).encode()
    r = httpx.post(
        srv.url + "/upload", files={"file": ("big.geojson", big)}, data={"depot_lon": "146", "depot_lat": "-18"}
    )
    assert r.status_code == 413 and f"at most {MAX_REGIONS} are allowed" in r.text
    r = httpx.post(
        srv.url + "/upload",
        files={"file": ("huge.geojson", b" " * (MAX_UPLOAD_BYTES + 1))},
        data={"depot_lon": "146", "depot_lat": "-18"},
    )
    assert r.status_code == 413
    # Sessions asking for a huge computation.
    for body, word in (
        ({"robots": 10_000}, "robots"),
        ({"questions": 10**9}, "questions"),
        ({"budgets": [1e12]}, "budget"),
        ({"budgets": [1000.0] * 100_000}, "budgets"),
    ):
        r = httpx.post(srv.url + "/api/v1/sessions", json={"scenario_id": "demo", **body})
        assert r.status_code == 422 and word in json.dumps(r.json()["detail"]), r.text[:300]
    assert backend.counts() == before  # nothing stored
    # And the server is fine afterwards.
    assert httpx.get(srv.url + "/api/v1/scenarios").status_code == 200
