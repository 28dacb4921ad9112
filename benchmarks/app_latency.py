"""``tourpref bench app``: time from an answer to the next pair, and the weight of the question page.

It starts the real app (:mod:`tools.local_server`: uvicorn in a subprocess, a temporary SQLite file unless ``--url``
names a running server), runs simulated sessions through the REST API and measures, for every answer, the wall time
from sending ``POST /answers`` to having the next ``GET /query`` (the next pair) back: what a scientist waits for
after a click. The first query of a session (which includes planning ``T_curr = GTOP(1)``) is reported separately.
Then it loads one question page and every file it links, and prints their bytes as sent (gzip) and uncompressed.
Figures are printed, never asserted; on a shared machine read them with their spread.

``--green-zones N`` first uploads the N GBR Green Zones nearest Townsville (the reef-scale maps of
``tourpref bench scale``) through ``POST /api/v1/scenarios`` and runs the sessions on that upload, with
``--budget-km`` per robot: the question time a scientist with a big map sees.

The target for the 17-zone GBR scenario (2 robots, max-regret with N = 10): p95 <= 150 ms.
"""

from __future__ import annotations

import argparse
import re
import secrets
import statistics
import time
from pathlib import Path

import numpy as np

from core import users
from tools.local_server import serving

#: The owner token the benchmark's upload is stored under and every client presents (a cookie, which the API
#: takes too): the upload is private, as every upload is until the admin publishes it (app/services/tokens.py:
#: the header, the cookie and the token's form, not imported here to keep the app out of this process).
OWNER_HEADER, OWNER_COOKIE = "X-TourPref-Owner", "tourpref_owner"
OWNER = secrets.token_urlsafe(32)


def _percentile(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def missing_green_zones(n: int | None) -> str | None:
    """The error for ``--green-zones N`` when the Green Zones file is not there, or None: checked before any
    server starts, so the command stops with that sentence instead of a traceback after the start-up."""
    from core.io.geojson import GREEN_ZONES

    if n is not None and not GREEN_ZONES.is_file():
        return f"--green-zones needs the GBR Green Zones file, which is not at {GREEN_ZONES}"
    return None


def upload_green_zones(url: str, n: int, path: Path | None = None) -> str:
    """Upload the ``n`` Green Zones nearest Townsville; the new scenario's id."""
    import httpx

    from core.io.geojson import GREEN_ZONES, TOWNSVILLE, nearest_features

    fc = nearest_features(path or GREEN_ZONES, TOWNSVILLE, n)
    body = {**fc, "depot": list(TOWNSVILLE), "name": f"{n} Green Zones nearest Townsville"}
    r = httpx.post(url + "/api/v1/scenarios", json=body, headers={OWNER_HEADER: OWNER}, timeout=300)
    if r.status_code != 201:
        raise RuntimeError(f"upload of {n} Green Zones refused: {r.status_code} {r.text[:300]}")
    return r.json()["id"]


def measure_latency(
    url: str,
    *,
    scenario: str,
    robots: int,
    method: str,
    sessions: int,
    answers: int,
    user_type: str,
    seed: int,
    think: float = 0.0,
    budgets: list[float] | None = None,
) -> dict[str, list[float]]:
    """Answer-to-next-pair times (seconds) over ``sessions`` x ``answers`` answers of a Boltzmann user.

    ``think`` seconds pass between seeing a pair and answering it (a person comparing two maps). Each session
    is then replayed through core alone in this process (``propose`` on the same states): the baseline that
    shows how much of the latency is the learning step itself, on this machine at this moment.
    """
    import httpx

    from app.simulate import phi_of, scenario_from_api
    from core import learning

    out: dict[str, list[float]] = {"next_pair": [], "post": [], "get": [], "first": [], "core": []}
    ut = users.USER_TYPES[user_type]
    with httpx.Client(base_url=url, timeout=120, cookies={OWNER_COOKIE: OWNER}) as c:
        detail = None
        for s in range(sessions):
            body = {
                "scenario_id": scenario,
                "robots": robots,
                "questions": answers,
                "user_model": "noisy",
                "method": method,
                "seed": seed + s,
            }
            if budgets:
                body["budgets"] = budgets
            created = c.post("/api/v1/sessions", json=body)
            created.raise_for_status()
            created = created.json()
            auth = {"Authorization": f"Bearer {created['token']}"}
            if detail is None:
                detail = c.get(f"/api/v1/scenarios/{scenario}").json()
            scen = scenario_from_api(detail, created["budgets_m"])
            rng = np.random.default_rng([seed, s])
            user = users.BoltzmannUser(users.design_weights(scen, ut.sigma, ut.p, rng), seed=seed + s)
            sid = created["id"]
            t0 = time.perf_counter()
            q = c.get(f"/api/v1/sessions/{sid}/query", headers=auth).json()
            out["first"].append(time.perf_counter() - t0)
            picks = []
            while not q["done"]:
                inc = q["incumbent"]
                new = "B" if inc == "A" else "A"
                pick = user.choose(phi_of(q["options"][inc]), phi_of(q["options"][new]))
                picks.append(pick)
                if think > 0:
                    time.sleep(think)
                t0 = time.perf_counter()
                r = c.post(
                    f"/api/v1/sessions/{sid}/answers",
                    headers=auth,
                    json={"query_id": q["query_id"], "choice": new if pick else inc},
                )
                r.raise_for_status()
                t1 = time.perf_counter()
                q = c.get(f"/api/v1/sessions/{sid}/query", headers=auth).json()
                t2 = time.perf_counter()
                if not q["done"]:
                    out["next_pair"].append(t2 - t0)
                    out["post"].append(t1 - t0)
                    out["get"].append(t2 - t1)
            state = learning.start(scen, method=created["method"], seed=created["seed"], solver=created["solver"])
            for k, pick in enumerate(picks):
                t0 = time.perf_counter()
                proposal = learning.propose(scen, state)
                if k > 0:
                    out["core"].append(time.perf_counter() - t0)
                state = learning.record(scen, state, proposal, pick)
    return out


def measure_pages(
    url: str, *, scenario: str, robots: int, method: str, answers: int, think: float, seed: int
) -> list[float]:
    """The browser's view of the same wait: POST the answer form, follow the 303, get the question page."""
    import httpx

    times = []
    with httpx.Client(base_url=url, timeout=120, cookies={OWNER_COOKIE: OWNER}) as c:
        r = c.post(
            "/start",
            data={
                "scenario_id": scenario,
                "robots": str(robots),
                "questions": str(answers),
                "user_model": "noisy",
                "method": method,
            },
            follow_redirects=True,
        )
        r.raise_for_status()
        page_url = r.url.path
        rng = np.random.default_rng(seed)
        for _ in range(answers - 1):
            found = re.search(r'name="query_id" value="([0-9a-f]+)"', r.text)
            if found is None:
                raise RuntimeError(f"{r.url}: the question page has no query_id field")
            qid = found.group(1)
            if think > 0:
                time.sleep(think)
            t0 = time.perf_counter()
            r = c.post(
                page_url + "/answer",
                data={"query_id": qid, "choice": "AB"[int(rng.integers(2))]},
                follow_redirects=True,
            )
            times.append(time.perf_counter() - t0)
            r.raise_for_status()
    return times


def page_weight(url: str, *, scenario: str, robots: int, method: str) -> list[tuple[str, int, int]]:
    """(path, bytes sent with gzip, bytes uncompressed) of a question page and everything it links."""
    import httpx

    with httpx.Client(
        base_url=url, timeout=120, headers={"Accept-Encoding": "gzip"}, cookies={OWNER_COOKIE: OWNER}
    ) as c:
        r = c.post(
            "/start",
            data={
                "scenario_id": scenario,
                "robots": str(robots),
                "questions": "10",
                "user_model": "noisy",
                "method": method,
            },
            follow_redirects=True,
        )
        r.raise_for_status()
        rows = []

        def weigh(path: str, resp: httpx.Response) -> None:
            rows.append((path, resp.num_bytes_downloaded, len(resp.content)))  # on the wire / decoded

        weigh(r.url.path, r)
        for ref in re.findall(r'(?:src|href)="(/(?:static|vendor)/[^"]+)"', r.text):
            weigh(ref, c.get(ref))
        # The land the maps fetch (once per page; later pages find it in the browser's cache).
        for ref in dict.fromkeys(re.findall(r'"(/land/[^"]+\.geojson)"', r.text)):
            weigh(ref, c.get(ref))
        # Leaflet's images are fetched only when used (markers / layer control); the pages use neither.
    return rows


def add_bench_parser(bench: argparse._SubParsersAction) -> None:
    """``tourpref bench app`` (added to core's ``bench`` command by :mod:`app.cli`)."""
    p = bench.add_parser("app", help="web app: answer-to-next-pair latency and question page weight")
    p.add_argument("--url", help="a running server (default: start one with a temporary SQLite file)")
    p.add_argument("--scenario", default="gbr17", help="scenario id (default gbr17, the 17 GBR zones)")
    p.add_argument("--robots", type=int, default=2)
    p.add_argument("--method", default="max-regret", help="query generator (default max-regret, N = 10)")
    p.add_argument("--solver", default=None, help="TOURPREF_SOLVER of the started server (default: the app's)")
    p.add_argument("--no-prefetch", action="store_true", help="start the server with TOURPREF_PREFETCH=0")
    p.add_argument("--sessions", type=int, default=5)
    p.add_argument("--answers", type=int, default=20, help="answers per session")
    p.add_argument("--user-type", default="s0.5-uniform", choices=sorted(users.USER_TYPES))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--think",
        type=float,
        nargs="*",
        default=[0.0, 1.0],
        help="seconds between seeing a pair and answering; one run per value (default 0 and 1)",
    )
    p.add_argument(
        "--green-zones",
        type=int,
        default=None,
        metavar="N",
        help="upload the N GBR Green Zones nearest Townsville and use them (needs the shared data)",
    )
    p.add_argument(
        "--budget-km",
        type=float,
        default=None,
        metavar="KM",
        help="every robot's budget in km (default: the app's, twice the furthest vertex)",
    )
    p.add_argument(
        "--form-seconds",
        type=float,
        default=0.0,
        metavar="S",
        help="with --green-zones: seconds between the upload and the first session (a person filling in the "
        "session form; default 0)",
    )
    p.add_argument("--no-pages", action="store_true", help="skip the page timings and the page weight")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.sessions < 1 or args.answers < 2:
        print("tourpref bench app: --sessions must be >= 1 and --answers >= 2")
        return 2
    if args.green_zones is not None and args.green_zones < 1:
        print("tourpref bench app: --green-zones must be at least 1")
        return 2
    if args.budget_km is not None and not (args.budget_km > 0):
        print("tourpref bench app: --budget-km must be a positive number")
        return 2
    if not (args.form_seconds >= 0):
        print("tourpref bench app: --form-seconds must be a number of seconds >= 0")
        return 2
    if missing := missing_green_zones(args.green_zones):
        print(f"tourpref bench app: {missing}")
        return 2
    budgets = None if args.budget_km is None else [args.budget_km * 1000.0]
    env = {
        "TOURPREF_PREFETCH": "0" if args.no_prefetch else "1",
        **({"TOURPREF_SOLVER": args.solver} if args.solver else {}),
    }
    with serving(args.url, env, prefix="tourpref-bench-") as url:
        if args.green_zones is not None:
            t0 = time.perf_counter()
            args.scenario = upload_green_zones(url, args.green_zones)
            print(f"upload of {args.green_zones} Green Zones: {1000 * (time.perf_counter() - t0):.1f} ms")
            time.sleep(args.form_seconds)
        ms = lambda xs: [1000 * x for x in xs]  # noqa: E731
        for think in args.think:
            t = measure_latency(
                url,
                scenario=args.scenario,
                robots=args.robots,
                method=args.method,
                sessions=args.sessions,
                answers=args.answers,
                user_type=args.user_type,
                seed=args.seed,
                think=think,
                budgets=budgets,
            )
            print(
                f"answer -> next pair: scenario {args.scenario}, {args.robots} robots, method {args.method}, "
                f"{args.sessions} sessions x {args.answers} answers, think time {think:g} s, "
                f"prefetch {'off' if args.no_prefetch else 'on'} "
                f"({len(t['next_pair'])} samples)"
            )
            for key, label in (
                ("next_pair", "POST answer + GET next query"),
                ("post", "  POST answer"),
                ("get", "  GET next query"),
                ("first", "first query of a session"),
                ("core", "baseline: core propose alone"),
            ):
                xs = ms(t[key])
                print(
                    f"  {label:30s} median {statistics.median(xs):7.1f} ms   p95 {_percentile(xs, 95):7.1f} ms"
                    f"   max {max(xs):7.1f} ms"
                )
            if args.no_pages:
                continue
            pages = ms(
                measure_pages(
                    url,
                    scenario=args.scenario,
                    robots=args.robots,
                    method=args.method,
                    answers=args.answers,
                    think=think,
                    seed=args.seed,
                )
            )
            print(
                f"  {'pages: POST form + question page':30s} median {statistics.median(pages):7.1f} ms   "
                f"p95 {_percentile(pages, 95):7.1f} ms   max {max(pages):7.1f} ms   (1 session, two folium maps)"
            )
        if not args.no_pages:
            rows = page_weight(url, scenario=args.scenario, robots=args.robots, method=args.method)
            print("question page weight (bytes sent with gzip / uncompressed):")
            for path, sent, raw in rows:
                print(f"  {path:40s} {sent:9d} {raw:10d}")
            print(f"  {'total':40s} {sum(r[1] for r in rows):9d} {sum(r[2] for r in rows):10d}")
    return 0
