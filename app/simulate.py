"""``tourpref simulate``: a simulated scientist, one of core's 8 user types, answering through the REST API.

The client knows nothing the server does not publish: it reads the scenario's observation vertices from
``GET /api/v1/scenarios/{id}``, draws its hidden weights ``w*`` with :func:`core.users.design_weights`, starts
a session, and answers each query from the options' features (``{region, gamma, value}``) with the
deterministic or the Boltzmann user (with ``--tie-band``, one who answers "same" for close pairs). With
``--marks K`` the person first marks up to K regions through the marks routes, chosen by
:func:`core.users.choose_marks` (some of their favourites "matter", regions of little weight to them are "not of
interest"; ``--wrong-marks`` the share of slips). It prints
the reward ratio ``R(T_curr, w*) / R(T*, w*)`` after every answer (``T* = GTOP(w*)``, the best tours for the
hidden weights, planned locally with the session's solver) and the final one.
HTTP through httpx, the package's one HTTP client (``tourpref bench app`` and the load benchmark use it too).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field, replace
from typing import Any

import httpx
import numpy as np

from core import planning, users
from core.arguments import nonneg_float, nonneg_int, probability
from core.geography.water import SeaRoutes
from core.scenario import Region, Scenario, build


class ApiError(RuntimeError):
    pass


@dataclass
class Client:
    """A tiny JSON client for ``/api/v1`` (one bearer token at a time)."""

    url: str
    token: str | None = None
    #: An owner token (X-TourPref-Owner): sessions on that owner's private uploads.
    owner: str | None = None
    timeout: float = 60.0
    latencies: list[float] = field(default_factory=list)

    def call(self, method: str, path: str, body: Any = None) -> Any:
        headers = {"Accept": "application/json"}
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        if self.owner:
            headers["X-TourPref-Owner"] = self.owner
        t0 = time.perf_counter()
        try:
            r = httpx.request(method, self.url.rstrip("/") + path, json=body, headers=headers, timeout=self.timeout)
        except httpx.HTTPError as exc:
            raise ApiError(f"{method} {path}: cannot reach {self.url} ({exc})") from None
        finally:
            self.latencies.append(time.perf_counter() - t0)
        if r.status_code >= 400:
            raise ApiError(f"{method} {path}: HTTP {r.status_code}: {r.text}")
        return r.json() if r.content else None


def scenario_from_api(detail: dict[str, Any], budgets: list[float]) -> Scenario:
    """The server's scenario rebuilt from its published vertices and start and end points (exact: no
    re-sampling), and by water its published distances. One start row is the depot of any fleet; one per robot
    fixes the fleet."""
    pts = np.asarray([p[:2] for p in detail["points"]], dtype=float)
    owner = np.asarray([int(p[2]) for p in detail["points"]], dtype=np.int64)
    regions = [Region(name=n) for n in detail["region_names"]]
    starts, ends = detail["starts"], detail["ends"]
    scen = build(
        detail["name"],
        regions,
        pts,
        owner,
        starts[0] if len(starts) == 1 else starts,
        end=ends[0] if len(ends) == 1 else ends,
        robots=len(budgets),
        budget=budgets,
        gammas=detail["gammas"],
        geographic=True,
    )
    if detail.get("dist_m") is None:
        return scen
    n = scen.n_nodes
    # Distances only: a tour drawn from this scenario is straight between its stops.
    routes = SeaRoutes(
        scen.nodes,
        np.asarray(detail["dist_m"], dtype=float),
        np.zeros(n * n + 1, dtype=np.int64),
        np.empty((0, 2)),
        float(detail.get("margin_m") or 0.0),
        0.0,
    )
    return replace(scen, routes=routes)


def phi_of(option: dict[str, Any]) -> np.ndarray:
    return np.asarray([f["value"] for f in option["features"]], dtype=float)


def run_session(
    url: str,
    *,
    user_type: str,
    questions: int,
    scenario_id: str = "demo",
    robots: int = 2,
    user_model: str = "noisy",
    method: str | None = None,
    seed: int = 0,
    tie_band: float = 0.0,
    out: Any = print,
    owner: str | None = None,
    marks: int = 0,
    wrong_marks: float = 0.0,
) -> dict[str, Any]:
    """One simulated session through the API; returns ratios per answer, the marks made and the session id.
    ``marks``: how many regions the person marks before the first question (:func:`core.users.choose_marks`,
    ``wrong_marks`` of them slips)."""
    if user_type not in users.USER_TYPES:
        raise ValueError(f"unknown user type {user_type!r}; choose one of {sorted(users.USER_TYPES)}")
    ut = users.USER_TYPES[user_type]
    client = Client(url, owner=owner)
    body: dict[str, Any] = {
        "scenario_id": scenario_id,
        "robots": robots,
        "questions": questions,
        "user_model": user_model,
        "seed": seed,
    }
    if method:
        body["method"] = method
    created = client.call("POST", "/api/v1/sessions", body)
    client.token = created["token"]
    scen = scenario_from_api(client.call("GET", f"/api/v1/scenarios/{scenario_id}"), created["budgets_m"])
    rng = np.random.default_rng([seed, 0x5EED])
    w_star = users.design_weights(scen, ut.sigma, ut.p, rng)
    user = (
        users.DeterministicUser(w_star, band=tie_band)
        if user_model == "deterministic"
        else users.BoltzmannUser(w_star, seed=int(rng.integers(2**31)), band=tie_band)
    )
    best = planning.solve(scen, w_star, solver=created["solver"], seed=0).reward
    ratios: list[float] = []
    sid = created["id"]
    out(f"session {sid}: {scen.name}, {robots} robots, method {created['method']}, user {user_type} ({user_model})")
    # A stream of its own, so a run without marks draws the same person and answers as before marks existed.
    made = users.choose_marks(scen, w_star, marks, np.random.default_rng([seed, 0x3A4C5]), wrong=wrong_marks)
    for region, word in made:
        client.call("PUT", f"/api/v1/sessions/{sid}/marks/{region}", {"mark": word})
    if made:
        out("  marks: " + ", ".join(f"{scen.regions[r].name} {word}" for r, word in made))
    while True:
        q = client.call("GET", f"/api/v1/sessions/{sid}/query")
        if q.get("done"):
            break
        inc = q["incumbent"]
        new = "B" if inc == "A" else "A"
        phi_c, phi_n = phi_of(q["options"][inc]), phi_of(q["options"][new])
        if not ratios:
            ratios.append(float(phi_c @ w_star) / best if best > 0 else 1.0)
            out(f"  answers  0: reward ratio {ratios[-1]:.3f}")
        pick = user.choose(phi_c, phi_n)
        choice, said = ("same", "about the same") if pick == users.SAME else (new, "new") if pick else (inc, "current")
        client.call("POST", f"/api/v1/sessions/{sid}/answers", {"query_id": q["query_id"], "choice": choice})
        ratios.append(float((phi_n if pick == 1 else phi_c) @ w_star) / best if best > 0 else 1.0)
        out(f"  answers {q['question']:2d}: chose {said} -> reward ratio {ratios[-1]:.3f}")
    res = client.call("GET", f"/api/v1/sessions/{sid}/result")
    final = float(np.asarray([f["value"] for f in res["features"]]) @ w_star) / best if best > 0 else 1.0
    out(f"final reward ratio {final:.3f} after {res['answered']} answers ({res['status']})")
    return {
        "session": sid,
        "marks": made,
        "ratios": ratios,
        "final": final,
        "answered": res["answered"],
        "latencies": client.latencies,
    }


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="a simulated scientist answering through the REST API")
    p.add_argument("--url", required=True, help="the server, e.g. http://127.0.0.1:8000")
    p.add_argument(
        "--user-type",
        default="s0.5-uniform",
        choices=sorted(users.USER_TYPES),
        help="one of the 8 user types: weight noise sigma and decay probabilities (default s0.5-uniform)",
    )
    p.add_argument("--questions", type=int, default=10, help="questions to answer (default 10)")
    p.add_argument("--scenario", default="demo", help="scenario id from GET /api/v1/scenarios (default demo)")
    p.add_argument("--owner", default=None, help="the owner token of a private upload given as --scenario")
    p.add_argument("--robots", type=int, default=2)
    p.add_argument("--user-model", choices=("deterministic", "noisy"), default="noisy")
    p.add_argument("--method", default=None, help="query generator (default: the server's choice for the user model)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--tie-band",
        type=nonneg_float,
        default=0.0,
        metavar="BAND",
        help='answer "same" when the two rewards differ by at most BAND (default 0: always pick a plan)',
    )
    p.add_argument(
        "--marks",
        type=nonneg_int,
        default=0,
        metavar="K",
        help='regions to mark before the first question ("matters" or "not-of-interest", as '
        "core.users.choose_marks picks them for the hidden weights; default 0)",
    )
    p.add_argument(
        "--wrong-marks",
        type=probability,
        default=0.0,
        metavar="P",
        help="the chance that a mark is a slip: 'matters' on a region of little weight, or the reverse (default 0)",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.questions < 1:
        print("tourpref simulate: --questions must be at least 1")
        return 2
    try:
        run_session(
            args.url,
            user_type=args.user_type,
            questions=args.questions,
            scenario_id=args.scenario,
            owner=args.owner,
            robots=args.robots,
            user_model=args.user_model,
            method=args.method,
            seed=args.seed,
            tie_band=args.tie_band,
            marks=args.marks,
            wrong_marks=args.wrong_marks,
        )
    except ApiError as exc:
        print(f"tourpref simulate: {exc}")
        return 1
    return 0


def participate(url: str, study_id: str, w_star: np.ndarray, answers: int, seed: int) -> None:
    """Join the study ``study_id`` at ``url`` and answer ``answers`` questions as a Boltzmann user with weights
    ``w_star`` (a study's participant; ``tourpref bench study`` and the docs' screenshots use it)."""
    user = users.BoltzmannUser(w_star, seed=seed)
    with httpx.Client(base_url=url, timeout=300) as c:
        r = c.post(f"/api/v1/studies/{study_id}/sessions", json={"label": f"bench {seed}"})
        r.raise_for_status()
        sid, token = r.json()["id"], r.json()["token"]
        auth = {"Authorization": f"Bearer {token}"}
        for _ in range(answers):
            q = c.get(f"/api/v1/sessions/{sid}/query", headers=auth).json()
            if q["done"]:
                return
            inc = q["incumbent"]
            new = "B" if inc == "A" else "A"
            pick_new = user.choose(phi_of(q["options"][inc]), phi_of(q["options"][new]))
            body = {"query_id": q["query_id"], "choice": new if pick_new else inc}
            c.post(f"/api/v1/sessions/{sid}/answers", headers=auth, json=body).raise_for_status()
