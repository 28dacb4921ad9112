"""The database restarts while scientists answer: PostgreSQL stopped (``pg_ctl stop -m fast``, as an operator's
restart) and started again on the same data folder and port, under two uvicorn workers and simulated users.

Every acknowledged answer is kept exactly once and nothing is half-written; while the database is away each
request is answered at once with 503 and ``Retry-After`` in the one error shape (pages too), never a 500 and
never a hang; service is back within seconds of the database, and a server started while it is away waits
for it and then serves (as a worker uvicorn starts again would). The PostgreSQL server is this test's own (it
is stopped midway), not the session's shared one.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

from benchmarks.load import LIMITS_OFF, LoadReport, run_load, verify
from tests.conftest import require_tool
from tools.local_postgres import PostgresServer, find_bin_dir
from tools.local_server import Server

from .conftest import Backend
from .test_faults import check_consistent

USERS = 4
QUESTIONS = 6
#: Acknowledged answers before the database is stopped: every user is mid-session.
ANSWERS_BEFORE = 4
OUTAGE_S = 3.0
#: The issue's bounds: no request waits longer than this, and service is back this soon after the database.
LONGEST_REQUEST_S = 30.0
RECOVERY_S = 5.0
#: What a server starting without its database prints (app.db.until_reachable).
WAITING = "migrating the database: waiting for the database"


@pytest.mark.slow
@pytest.mark.postgres
def test_a_database_restart_mid_session_keeps_every_acknowledged_answer(tmp_path: Path) -> None:
    bin_dir = find_bin_dir()
    require_tool(
        bin_dir is not None, "PostgreSQL server binaries not found (scripts/test installs Debian's postgresql as root)"
    )
    assert bin_dir is not None
    pg = PostgresServer(bin_dir).start()
    backend = Backend("postgresql", pg.url())
    try:
        # No prefetch processes: they compute from the state they are handed and never open the database, and
        # they add seconds of start-up on two cores.
        env = {"TOURPREF_DATABASE_URL": backend.url, "TOURPREF_PREFETCH": "0", **LIMITS_OFF}
        srv = Server(tmp_path, env, workers=2)
        (tmp_path / "late").mkdir()
        late = Server(tmp_path / "late", env)
        try:
            srv.start(timeout=120)
            outage = restart_database_under_load(srv, late, pg, backend)
        finally:
            srv.stop()
            late.stop()
        check(outage, backend)
    finally:
        backend.dispose()
        pg.stop()


@dataclass
class Outage:
    report: LoadReport
    detail: dict[str, Any]
    down: float  # time.monotonic() when the database had stopped
    up: float  # ...when it accepted connections again
    back: float  # ...when the first request after it was sent that succeeded
    api: httpx.Response  # an API request and a page while the database was away
    page: httpx.Response


def restart_database_under_load(srv: Server, late: Server, pg: PostgresServer, backend: Backend) -> Outage:
    """Users answering; the database stopped once each is mid-session, started again :data:`OUTAGE_S` later
    (and once ``late``, a server started meanwhile, has found it away)."""
    detail = httpx.get(srv.url + "/api/v1/scenarios/demo", timeout=30).json()
    reports: list[LoadReport] = []
    users = threading.Thread(
        target=lambda: reports.append(
            run_load(srv.url, USERS, QUESTIONS, seed=3, think=0.2, timeout=60, retry_unavailable=True)
        ),
        daemon=True,
    )
    users.start()
    deadline = time.monotonic() + 120
    while backend.scalar("SELECT count(*) FROM answers") < ANSWERS_BEFORE:  # type: ignore[operator]
        assert time.monotonic() < deadline and users.is_alive(), "the users did not get going"
        time.sleep(0.1)
    backend.dispose()  # the test's own pooled connections would not survive the restart either
    pg.halt()
    down = time.monotonic()
    api = httpx.get(srv.url + "/api/v1/scenarios/demo", timeout=LONGEST_REQUEST_S)
    page = httpx.get(srv.url + "/", timeout=LONGEST_REQUEST_S)
    # A server (or a worker uvicorn starts again) starting now waits for the database, then serves.
    starting = threading.Thread(target=late.start, kwargs={"timeout": 120}, daemon=True)
    starting.start()
    while time.monotonic() - down < OUTAGE_S or not (late.log.exists() and WAITING in late.log.read_text()):
        assert time.monotonic() - down < 60 and starting.is_alive(), "the late server never tried the database"
        time.sleep(0.1)
    pg.resume()
    up = time.monotonic()
    back = first_success(srv.url + "/api/v1/scenarios", up + RECOVERY_S + 5)
    users.join(timeout=180)
    assert not users.is_alive(), "the users did not finish"
    starting.join(timeout=120)
    assert late.proc is not None and late.proc.poll() is None, late.log.read_text()
    assert httpx.get(late.url + "/api/v1/scenarios", timeout=30).status_code == 200
    return Outage(reports[0], detail, down, up, back, api, page)


def check(o: Outage, backend: Backend) -> None:
    # What a script and a person see while the database is away: the one error shape, a page that says so.
    assert o.api.status_code == 503 and o.api.headers["Retry-After"].isdigit(), o.api.text
    assert o.api.json()["errors"] == [] and "database" in o.api.json()["detail"]
    assert o.page.status_code == 503 and o.page.headers["Retry-After"].isdigit()
    assert o.page.headers["content-type"].startswith("text/html") and "unavailable" in o.page.text

    calls = [c for r in o.report.runs for c in r.calls]
    refused = [c for c in calls if c.status == 503]
    assert refused, "no user request met the outage"
    assert all(c.retry_after is not None and c.retry_after.isdigit() for c in refused)
    assert all(c.status < 300 or c.status in (409, 503) for c in calls), sorted({c.status for c in calls})
    # A 409 only where a refused answer's retry found it stored (its commit went through, the answer to it did
    # not): the user then goes on from the next question, as a person would.
    assert sum(c.status == 409 for c in calls) == sum(r.stored_unacknowledged for r in o.report.runs)
    longest = max(c.seconds for c in calls)
    assert longest < LONGEST_REQUEST_S
    # Back within the bound, and for good on both workers: no user request sent after it is refused.
    assert o.back - o.up < RECOVERY_S
    assert not [c for c in refused if c.sent > o.up + RECOVERY_S]

    # Every acknowledged answer is stored once, in order, and nothing else; the weights replay in core alone;
    # each session's row, answers and learner state agree (a write cut by the restart left nothing behind).
    verdict = verify(o.report, backend.url, o.detail)
    assert not verdict.problems, verdict.problems
    assert verdict.answers_acknowledged == USERS * QUESTIONS
    for r in o.report.runs:
        assert r.created is not None
        check_consistent(backend, r.created["id"])
    print(
        f"outage {o.up - o.down:.1f} s: {len(refused)} responses 503, "
        f"{sum(o.down <= c.sent <= o.up for c in calls)} user requests sent meanwhile, "
        f"longest request {longest:.2f} s, first success {o.back - o.up:.2f} s after the database was back "
        f"(a user's: {min(c.sent + c.seconds for c in calls if c.sent >= o.up and c.status < 300) - o.up:.2f} s), "
        f"{sum(r.stored_unacknowledged for r in o.report.runs)} answers stored though refused"
    )


def first_success(url: str, deadline: float) -> float:
    """When a request to ``url`` that answered 200 was sent (``time.monotonic``), asking every 0.1 s."""
    while time.monotonic() < deadline:
        sent = time.monotonic()
        try:
            if httpx.get(url, timeout=LONGEST_REQUEST_S).status_code == 200:
                return sent
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise AssertionError(f"{url} did not answer 200 by the deadline")
