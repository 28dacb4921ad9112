"""``tourpref bench load``: simulated scientists answering in parallel through a real uvicorn server.

    tourpref bench load                      # 50 users x 20 questions, SQLite, 1 worker
    tourpref bench load --database postgresql --workers 2
    tourpref bench load --url http://127.0.0.1:8000 --database-url sqlite:///data/tourpref.sqlite3
    tourpref bench load --users 50 --questions 10 --method default --start-window 5 --think 5   # a workshop

Each user is a thread with its own HTTP connection: it starts a session on the demo scenario, then asks for
the next pair (``GET .../query``) and answers it (``POST .../answers``) as a Boltzmann user (beta = 20)
with hidden weights of its own, until the session is done. The benchmark prints throughput and latency
percentiles per request kind, then checks, straight from the database, that every acknowledged answer is
stored exactly once and nothing else is, and that every session's learned weights equal a replay of its
answers through ``core`` alone (``core.learning`` start / propose / record with the session's method, seed
and solver, on the scenario rebuilt from ``GET /api/v1/scenarios/{id}``).

``run_load`` and ``verify`` are also what ``tests/reliability/test_load.py`` runs (10 users x 5 questions), and,
with ``retry_unavailable`` (a user waits ``Retry-After`` and sends a 503'd request again, as a client should
while the database restarts), ``tests/reliability/test_outage.py``; every response is in ``UserRun.calls``.
Traffic goes to 127.0.0.1 only unless ``--url`` names another server.

With ``--start-window S`` the users start at times spread uniformly over ``S`` seconds, and with ``--think S``
each takes ``S`` seconds (0.5 to 1.5 times, uniformly) to answer each question, as people in a room do; the
latency of every question and that of each session's first question are reported apart. Otherwise every user
starts its session from 127.0.0.1 in the same second (``--users 50``: 50 sessions at once, one
scenario upload with ``--green-zones``). That is within the default rate limits (120 sessions and 60 uploads a
minute per address, app/ratelimit.py), but the server started here runs with the limits off, so that any
``--users`` measures the app rather than the limiter; a server given with ``--url`` keeps its own limits.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import sqlalchemy as sa

from app.simulate import phi_of, scenario_from_api
from core import learning, users
from core.arguments import nonneg_float, positive_int

#: The started server's rate limits: off (see the module docstring).
LIMITS_OFF = {"TOURPREF_RATE_SESSIONS": "off", "TOURPREF_RATE_SCENARIOS": "off"}


@dataclass(frozen=True)
class Call:
    """One response a user got: when its request was sent (``time.monotonic``), how long it took, its status
    and its ``Retry-After`` header (None without one)."""

    kind: str
    sent: float
    seconds: float
    status: int
    retry_after: str | None


@dataclass
class UserRun:
    """What one simulated user saw and did."""

    index: int
    created: dict[str, Any] | None = None
    #: Every question shown, in order, with the choice acknowledged (201) for it.
    answered: list[tuple[dict[str, Any], str]] = field(default_factory=list)
    final: dict[str, Any] | None = None  # the session's GET .../result at the end
    latencies: dict[str, list[float]] = field(
        default_factory=lambda: {"create": [], "first": [], "query": [], "answer": [], "result": []}
    )
    statuses: Counter = field(default_factory=Counter)
    calls: list[Call] = field(default_factory=list)
    #: Answers refused with a 503 that the database had stored all the same (the commit went through, its
    #: acknowledgement did not: the retry found the question answered); they are in ``answered`` too.
    stored_unacknowledged: int = 0
    error: str | None = None


@dataclass
class LoadReport:
    users: int
    questions: int
    wall_s: float
    runs: list[UserRun]
    #: The users sent 503s (with Retry-After) again: those are then not counted as server errors.
    retry_unavailable: bool = False

    @property
    def statuses(self) -> Counter:
        total: Counter = Counter()
        for r in self.runs:
            total.update(r.statuses)
        return total

    @property
    def server_errors(self) -> int:
        return sum(
            n for code, n in self.statuses.items() if code >= 500 and not (code == 503 and self.retry_unavailable)
        )

    @property
    def answers(self) -> int:
        return sum(len(r.answered) for r in self.runs)

    @property
    def requests(self) -> int:
        return sum(self.statuses.values())

    def latencies(self, kind: str) -> list[float]:
        return [x for r in self.runs for x in r.latencies[kind]]

    def lines(self) -> list[str]:
        out = [
            f"{self.users} users x {self.questions} questions: {self.answers} answers, {self.requests} requests "
            f"in {self.wall_s:.2f} s",
            f"throughput: {self.answers / self.wall_s:.1f} answers/s, {self.requests / self.wall_s:.1f} requests/s",
            "status codes: " + ", ".join(f"{c}: {n}" for c, n in sorted(self.statuses.items())),
        ]
        for kind, what in (
            ("create", "POST /sessions"),
            ("first", "GET  .../query, each session's first"),
            ("query", "GET  .../query, every question (computes the next pair)"),
            ("answer", "POST .../answers"),
        ):
            xs = np.asarray(self.latencies(kind)) * 1000
            if xs.size:
                p50, p95, p99 = np.percentile(xs, [50, 95, 99])
                out.append(
                    f"latency {what}: n={xs.size} p50 {p50:.1f} ms, p95 {p95:.1f} ms, p99 {p99:.1f} ms, "
                    f"max {xs.max():.1f} ms"
                )
        return out


def _user(
    base_url: str,
    run: UserRun,
    questions: int,
    scenario_id: str,
    robots: int,
    user_model: str,
    learner: str,
    seed: int,
    timeout: float,
    barrier: threading.Barrier | None,
    start_after: float = 0.0,
    think: float = 0.0,
    retry_unavailable: bool = False,
) -> None:
    """One simulated scientist, start to finish (the thread body): starts ``start_after`` seconds after the
    others are ready and thinks ``think`` seconds (0.5-1.5 times, uniformly) before each answer; with
    ``retry_unavailable`` a 503 with ``Retry-After`` is sent again after that many seconds."""
    from .app_latency import OWNER, OWNER_HEADER

    # the owner token of the benchmark's upload: its scenario is private to it (the built-ins ignore it)
    with httpx.Client(base_url=base_url, timeout=timeout, headers={OWNER_HEADER: OWNER}) as http:
        refused = False  # the last call() met a 503 before its final response

        def call(kind: str, method: str, path: str, body: Any = None) -> httpx.Response:
            nonlocal refused
            refused = False
            while True:
                sent, t0 = time.monotonic(), time.perf_counter()
                r = http.request(method, path, json=body)
                run.latencies[kind].append(time.perf_counter() - t0)
                run.statuses[r.status_code] += 1
                wait = r.headers.get("Retry-After")
                run.calls.append(Call(kind, sent, time.perf_counter() - t0, r.status_code, wait))
                if not (retry_unavailable and r.status_code == 503 and wait is not None):
                    return r
                refused = True
                time.sleep(float(wait))

        try:
            detail = http.get(f"/api/v1/scenarios/{scenario_id}").json()
            if barrier is not None:
                barrier.wait()  # every user is ready
            time.sleep(start_after)
            r = call(
                "create",
                "POST",
                "/api/v1/sessions",
                {
                    "scenario_id": scenario_id,
                    "robots": robots,
                    "questions": questions,
                    "user_model": user_model,
                    "method": learner,
                    "seed": seed,
                    "label": f"load user {run.index}",
                },
            )
            if r.status_code != 201:
                run.error = f"POST /sessions: {r.status_code} {r.text[:200]}"
                return
            run.created = r.json()
            http.headers["Authorization"] = f"Bearer {run.created['token']}"
            sid = run.created["id"]
            scen = scenario_from_api(detail, run.created["budgets_m"])
            rng = np.random.default_rng([seed, 0x10AD])
            w_star = users.design_weights(scen, 0.5, (1 / 3, 1 / 3, 1 / 3), rng)
            person = users.BoltzmannUser(w_star, seed=int(rng.integers(2**31)))
            pause = np.random.default_rng([seed, 0x7417])
            while True:
                t0 = time.perf_counter()
                r = call("query", "GET", f"/api/v1/sessions/{sid}/query")
                if not run.answered and not run.latencies["first"]:
                    run.latencies["first"].append(time.perf_counter() - t0)
                if r.status_code != 200:
                    run.error = f"GET query: {r.status_code} {r.text[:200]}"
                    return
                q = r.json()
                if q["done"]:
                    break
                inc = q["incumbent"]
                new = "B" if inc == "A" else "A"
                pick = person.choose(phi_of(q["options"][inc]), phi_of(q["options"][new]))
                choice = new if pick else inc
                if think > 0:
                    time.sleep(think * pause.uniform(0.5, 1.5))
                r = call(
                    "answer", "POST", f"/api/v1/sessions/{sid}/answers", {"query_id": q["query_id"], "choice": choice}
                )
                if r.status_code == 409 and refused and _moved_past(call, sid, q):
                    run.stored_unacknowledged += 1  # stored by the refused try (see UserRun)
                elif r.status_code != 201:
                    run.error = f"POST answers: {r.status_code} {r.text[:200]}"
                    return
                run.answered.append((q, choice))
            run.final = call("result", "GET", f"/api/v1/sessions/{sid}/result").json()
        except Exception as exc:  # noqa: BLE001 (reported, never swallowed: verify() fails on it)
            run.error = f"{type(exc).__name__}: {exc}"


def _moved_past(call: Callable[..., httpx.Response], sid: str, q: dict[str, Any]) -> bool:
    """Whether the session has gone past question ``q``: an answer to it refused with a 503 was stored."""
    r = call("query", "GET", f"/api/v1/sessions/{sid}/query")
    return r.status_code == 200 and (r.json()["done"] or r.json()["question"] > q["question"])


def run_load(
    base_url: str,
    users_n: int,
    questions: int,
    *,
    scenario_id: str = "demo",
    robots: int = 2,
    user_model: str = "noisy",
    method: str = "max-regret",
    seed: int = 0,
    timeout: float = 120.0,
    start_window: float = 0.0,
    think: float = 0.0,
    retry_unavailable: bool = False,
) -> LoadReport:
    """``users_n`` simulated users answering ``questions`` questions each, all in parallel, starting within
    ``start_window`` seconds and thinking ``think`` seconds a question (see the module docstring); with
    ``retry_unavailable`` they send a request refused with 503 again after its ``Retry-After``."""
    runs = [UserRun(i) for i in range(users_n)]
    starts = np.random.default_rng([seed, 0x57A7]).uniform(0.0, start_window, users_n) if start_window > 0 else None
    barrier = threading.Barrier(users_n + 1)
    threads = [
        threading.Thread(
            target=_user,
            args=(
                base_url,
                run,
                questions,
                scenario_id,
                robots,
                user_model,
                method,
                seed * 100_003 + run.index,
                timeout,
                barrier,
                0.0 if starts is None else float(starts[run.index]),
                think,
                retry_unavailable,
            ),
            daemon=True,
        )
        for run in runs
    ]
    for t in threads:
        t.start()
    barrier.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    return LoadReport(users_n, questions, time.perf_counter() - t0, runs, retry_unavailable)


def replay(detail: dict[str, Any], run: UserRun) -> tuple[learning.LearnerState, bool]:
    """The session of ``run`` replayed through core alone; also whether core says it converged."""
    c = run.created
    assert c is not None, f"user {run.index} started no session"
    scen = scenario_from_api(detail, c["budgets_m"])
    state = learning.start(scen, method=c["method"], seed=c["seed"], solver=c["solver"])
    for shown, choice in run.answered:
        q = learning.propose(scen, state)
        assert not q.converged, f"session {c['id']}: core converged where the server asked question {shown['question']}"
        assert q.current is not None and q.new is not None  # a query that did not converge has both
        new = "B" if shown["incumbent"] == "A" else "A"
        for side, tours in ((shown["incumbent"], q.current), (new, q.new)):
            got = [
                f["properties"]["vertices"]
                for f in shown["options"][side]["tours"]["features"]
                if f["properties"]["kind"] == "tour"
            ]
            assert got == [[int(v) for v in t] for t in tours], (
                f"session {c['id']}: question {shown['question']} differs from core"
            )
        state = learning.record(scen, state, q, 0 if choice == shown["incumbent"] else 1)
    converged = len(run.answered) < c["questions"] and learning.propose(scen, state).converged
    return state, converged


@dataclass
class Verdict:
    sessions: int
    answers_acknowledged: int
    answers_stored: int
    max_weight_difference: float
    problems: list[str]


def verify(report: LoadReport, database_url: str, detail: dict[str, Any]) -> Verdict:
    """Check the database and the learned weights against what the users were told (see module docstring)."""
    problems = [f"user {r.index}: {r.error}" for r in report.runs if r.error]
    if report.server_errors:
        problems.append(f"{report.server_errors} responses were 5xx")
    engine = sa.create_engine(database_url)
    try:
        with engine.connect() as conn:
            stored = conn.execute(
                sa.text(
                    "SELECT a.session_id, a.query_id, a.choice, a.k FROM answers a"
                    " WHERE a.undone_at IS NULL ORDER BY a.id"
                )
            ).all()
            rows = conn.execute(sa.text("SELECT id, answered FROM sessions")).all()
    finally:
        engine.dispose()
    sessions: dict[str, int] = {sid: answered for sid, answered in rows}
    by_session: dict[str, list[tuple[str, str, int]]] = {}
    for sid, qid, choice, k in stored:
        by_session.setdefault(sid, []).append((qid, choice, k))
    ours = {r.created["id"]: r for r in report.runs if r.created}
    extra = set(by_session) - set(ours)
    if extra:
        problems.append(f"answers stored for sessions no user started: {sorted(extra)}")
    worst = 0.0
    for sid, run in ours.items():
        assert run.created is not None  # ours holds the users that started a session
        want = [(q["query_id"], choice, q["question"]) for q, choice in run.answered]
        if by_session.get(sid, []) != want:
            problems.append(f"session {sid}: stored answers {by_session.get(sid)} != acknowledged {want}")
        if sessions.get(sid) != len(want):
            problems.append(f"session {sid}: sessions.answered = {sessions.get(sid)}, acknowledged {len(want)}")
        if run.final is None:
            continue
        state, converged = replay(detail, run)
        w_core = learning.estimate(scenario_from_api(detail, run.created["budgets_m"]), state)
        w_server = np.asarray([w["weight"] for w in run.final["weights"]])
        worst = max(worst, float(np.max(np.abs(w_core - w_server))))
        if not np.array_equal(w_core, w_server):
            problems.append(
                f"session {sid}: learned weights differ from the core replay by {np.max(np.abs(w_core - w_server)):.3g}"
            )
        expected_status = (
            "done" if len(run.answered) == run.created["questions"] else ("converged" if converged else "?")
        )
        if run.final["status"] != expected_status:
            problems.append(f"session {sid}: status {run.final['status']!r}, core replay says {expected_status!r}")
    return Verdict(len(ours), report.answers, len(stored), worst, problems)


def add_bench_parser(bench: argparse._SubParsersAction) -> None:
    """``tourpref bench load`` (added to core's ``bench`` command by :mod:`app.cli`)."""
    p = bench.add_parser("load", help="many simulated scientists at once through a real server: throughput, checks")
    p.add_argument("--users", type=positive_int, default=50, help="simulated users, one thread each (default 50)")
    p.add_argument("--questions", type=positive_int, default=20, help="questions per session (default 20)")
    p.add_argument("--user-model", choices=("noisy", "deterministic"), default="noisy")
    p.add_argument("--robots", type=positive_int, default=2)
    p.add_argument(
        "--method",
        default="max-regret",
        help="query generator of every session (default max-regret, N = 10, as in the figures of docs/reliability.md)",
    )
    p.add_argument("--workers", type=positive_int, default=1, help="uvicorn worker processes of the started server")
    p.add_argument(
        "--database",
        choices=("sqlite", "postgresql"),
        default="sqlite",
        help="sqlite: a file in a temporary folder; postgresql: a throw-away server (app/local_postgres.py)",
    )
    p.add_argument("--url", default=None, help="an already running server instead of starting one")
    p.add_argument("--database-url", default=None, help="with --url: its database, for the stored-answer checks")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--start-window",
        type=nonneg_float,
        default=0.0,
        metavar="S",
        help="users start at times spread uniformly over S seconds (default 0: all at once)",
    )
    p.add_argument(
        "--think",
        type=nonneg_float,
        default=0.0,
        metavar="S",
        help="seconds each user takes to answer a question, 0.5-1.5 times S uniformly (default 0: at once)",
    )
    p.add_argument(
        "--green-zones",
        type=positive_int,
        default=None,
        metavar="N",
        help="upload the N GBR Green Zones nearest Townsville and run every session on them "
        "(default: the built-in demo scenario)",
    )
    p.set_defaults(func=run, _parser=p)


def run(args: argparse.Namespace) -> int:
    if args.url and not args.database_url:
        args._parser.error("--url needs --database-url (the checks count the answers in the database)")
    from .app_latency import missing_green_zones

    if missing := missing_green_zones(args.green_zones):
        args._parser.error(missing)

    from tools.local_server import Server  # the app on uvicorn in a subprocess

    pg = srv = None
    tmp = tempfile.TemporaryDirectory(prefix="tourpref-load-")
    try:
        if args.url:
            base, db_url = args.url, args.database_url
        else:
            if args.database == "postgresql":
                from tools.local_postgres import PostgresServer, find_bin_dir

                bin_dir = find_bin_dir()
                if bin_dir is None:
                    print("PostgreSQL is not installed (scripts/test installs Debian's postgresql)")
                    return 2
                pg = PostgresServer(bin_dir).start()
                db_url = pg.url()
            else:
                db_url = f"sqlite:///{Path(tmp.name) / 'tourpref.sqlite3'}"
            srv = Server(Path(tmp.name), {"TOURPREF_DATABASE_URL": db_url, **LIMITS_OFF}, workers=args.workers).start()
            base = srv.url
        scenario_id = "demo"
        if args.green_zones is not None:
            from .app_latency import upload_green_zones

            scenario_id = upload_green_zones(base, args.green_zones)
        from .app_latency import OWNER, OWNER_HEADER

        detail = httpx.get(f"{base}/api/v1/scenarios/{scenario_id}", timeout=30, headers={OWNER_HEADER: OWNER}).json()
        print(
            f"server {base}  database {args.database if not args.url else db_url.split(':')[0]}  "
            f"workers {args.workers}  rate limits {'its own' if args.url else 'off'}  "
            f"users {args.users}  questions {args.questions}  "
            f"user model {args.user_model}  robots {args.robots}  method {args.method}  "
            f"start window {args.start_window:g} s  think {args.think:g} s  "
            f"scenario {detail['name']} ({detail['regions']} regions)",
            flush=True,
        )
        report = run_load(
            base,
            args.users,
            args.questions,
            scenario_id=scenario_id,
            robots=args.robots,
            user_model=args.user_model,
            method=args.method,
            seed=args.seed,
            start_window=args.start_window,
            think=args.think,
        )
        for line in report.lines():
            print(line)
        t0 = time.perf_counter()
        verdict = verify(report, db_url, detail)
        print(
            f"stored answers: {verdict.answers_stored} (acknowledged {verdict.answers_acknowledged}) in "
            f"{verdict.sessions} sessions; largest |w_server - w_core replay| = {verdict.max_weight_difference:.3g} "
            f"(checked in {time.perf_counter() - t0:.1f} s)"
        )
        for line in verdict.problems:
            print("PROBLEM:", line)
        print("OK" if not verdict.problems else f"{len(verdict.problems)} problems")
        return 0 if not verdict.problems else 1
    finally:
        if srv is not None:
            srv.stop()
        if pg is not None:
            pg.stop()
        tmp.cleanup()
