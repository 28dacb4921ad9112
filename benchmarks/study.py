"""``tourpref bench study``: how fast a study's dashboard and ``GET /api/v1/studies/{id}`` answer with many people.

It starts the real app (:mod:`tools.local_server`, a temporary SQLite file, rate limits off so the setup
measures the app, not the limiter; prefetch off, since nobody looks at the questions) unless ``--url`` names
a running server, creates a study through the REST API and has ``--participants`` simulated people join
through the link and answer ``--answers`` questions each (Boltzmann users, ``w*`` drawn from the 8 user types
in turn, so the group disagrees). Then it times, as the admin:

* repeated views: ``GET /api/v1/studies/{id}`` and the dashboard page, ``--views`` times each, nothing
  changing in between (the view is computed once per change, so these read the cache);
* views after a change: ``--changes`` times, one more person joins and answers once, and the next
  ``GET /api/v1/studies/{id}`` (which recomputes: that person's own best plan, the consensus, the fair plan)
  and, after another such change, the next dashboard (which also renders its two maps) are timed.

Figures are printed (median, p95, max), never asserted; on a shared machine read them with their spread.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import httpx
import numpy as np

from app.simulate import participate, scenario_from_api
from core import users
from tools.local_server import serving

#: The admin token of the server this command starts.
BENCH_ADMIN_TOKEN = "bench-study-admin"


def _ms(xs: list[float]) -> str:
    a = np.asarray(xs) * 1000
    return (
        f"median {statistics.median(a):8.1f} ms   p95 {np.percentile(a, 95):8.1f} ms   max {a.max():8.1f} ms"
        f"   ({len(a)} samples)"
    )


def run_bench(
    url: str,
    admin_token: str,
    *,
    scenario: str,
    participants: int,
    answers: int,
    views: int,
    changes: int,
    threads: int,
    seed: int,
    say: Callable[[str], None] = print,
) -> dict[str, list[float]]:
    """Create the study, fill it and time the views (module docstring); the times in seconds by kind."""
    admin = {"Authorization": f"Bearer {admin_token}"}
    body = {"scenario_id": scenario, "questions": max(answers, 1) + 1, "label": f"bench, {participants} people"}
    made = httpx.post(f"{url}/api/v1/studies", json=body, headers=admin, timeout=60)
    made.raise_for_status()
    study = made.json()
    detail = httpx.get(f"{url}/api/v1/scenarios/{scenario}", timeout=60).json()
    scen = scenario_from_api(detail, study["budgets_m"])
    rng = np.random.default_rng(seed)
    kinds = sorted(users.USER_TYPES)
    designs = []
    for p in range(participants + 2 * changes):
        ut = users.USER_TYPES[kinds[p % len(kinds)]]
        designs.append(users.design_weights(scen, ut.sigma, ut.p, rng))
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        jobs = [pool.submit(participate, url, study["id"], designs[p], answers, seed + p) for p in range(participants)]
        for job in jobs:
            job.result()
    say(f"{participants} participants joined and answered {answers} each in {time.perf_counter() - t0:.1f} s")
    out: dict[str, list[float]] = {k: [] for k in ("api", "page", "api_first", "api_change", "page_change")}
    with httpx.Client(base_url=url, timeout=300) as c:
        if c.post("/admin/login", data={"token": admin_token}).status_code != 303:
            raise RuntimeError("the admin sign-in was refused: is that the server's admin token?")

        def timed(path: str, **kw: Any) -> float:
            t = time.perf_counter()
            r = c.get(path, **kw)
            r.raise_for_status()
            return time.perf_counter() - t

        api, page = f"/api/v1/studies/{study['id']}", f"/admin/studies/{study['id']}"
        out["api_first"].append(timed(api, headers=admin))
        timed(page)  # renders the maps once
        for _ in range(views):
            out["api"].append(timed(api, headers=admin))
            out["page"].append(timed(page))
        for k in range(changes):
            participate(url, study["id"], designs[participants + 2 * k], 1, seed + participants + 2 * k)
            out["api_change"].append(timed(api, headers=admin))
            participate(url, study["id"], designs[participants + 2 * k + 1], 1, seed + participants + 2 * k + 1)
            out["page_change"].append(timed(page))
        n = len(c.get(api, headers=admin).json()["sessions"])
        size = len(c.get(page).content)
    say(f"study of {n} participants on {scenario} ({study['robots']} robots, solver {study['solver']}):")
    say(f"  first GET /api/v1/studies/{{id}} (computes everything) {_ms(out['api_first'])}")
    say(f"  GET /api/v1/studies/{{id}}, repeated                    {_ms(out['api'])}")
    say(f"  dashboard page, repeated                               {_ms(out['page'])}   ({size} bytes)")
    if changes:
        say(f"  GET /api/v1/studies/{{id}} after one more answer        {_ms(out['api_change'])}")
        say(f"  dashboard page after one more answer                   {_ms(out['page_change'])}")
    return out


def add_bench_parser(bench: argparse._SubParsersAction) -> None:
    """``tourpref bench study`` (added to core's ``bench`` command by :mod:`app.cli`)."""
    p = bench.add_parser("study", help="web app: a study's dashboard and API latency with many participants")
    p.add_argument("--url", help="a running server (default: start one with a temporary SQLite file)")
    p.add_argument("--admin-token", help="its admin token (with --url)")
    p.add_argument("--scenario", default="demo", help="scenario id (default demo)")
    p.add_argument("--participants", type=int, default=200)
    p.add_argument("--answers", type=int, default=2, help="answers per participant (default 2)")
    p.add_argument("--views", type=int, default=20, help="repeated views timed (default 20)")
    p.add_argument("--changes", type=int, default=10, help="changes after which a view is timed (default 10)")
    p.add_argument("--threads", type=int, default=4, help="participants answering at once (default 4)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.participants < 1 or args.answers < 1 or args.views < 1 or args.changes < 0 or args.threads < 1:
        print("tourpref bench study: --participants, --answers, --views and --threads must be >= 1, --changes >= 0")
        return 2
    if args.url and not args.admin_token:
        print("tourpref bench study: --url needs --admin-token (reading a study is an admin route)")
        return 2
    env = {"TOURPREF_ADMIN_TOKEN": BENCH_ADMIN_TOKEN, "TOURPREF_PREFETCH": "0", "TOURPREF_RATE_SESSIONS": "off"}
    with serving(args.url, env, prefix="tourpref-bench-study-") as url:
        token = args.admin_token if args.url else BENCH_ADMIN_TOKEN
        run_bench(
            url,
            token,
            scenario=args.scenario,
            participants=args.participants,
            answers=args.answers,
            views=args.views,
            changes=args.changes,
            threads=args.threads,
            seed=args.seed,
        )
    return 0
