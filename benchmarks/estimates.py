"""Which weights to show and export: how good are the tours planned for a session's weight estimate?

A scientist's learned weights leave the app (``/admin/export``, ``weights.json``) to plan the fleet. For simulated
users of the experiment design answering the ``default`` learner's questions, this prints after k answers the
reward ratio (against ``T*``, the best of four ILS-300 seeds) of ``T_curr`` and of the ILS-300 tours planned for
three estimates: the Chebyshev centre of the consistent polytope (the paper's methods' estimate, a point
inside the polytope), the mean of 300 uniform samples of it (the other such point), and the default learner's
posterior mean (what ``learning.estimate`` returns for it), with the cosine of each estimate to ``w*``.

    .venv/bin/python -m benchmarks.estimates --trials 4 --workers 2
    .venv/bin/python -m benchmarks.estimates --synthetic 20 --trials 4 --workers 2
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from core import learning, planning
from core.cli import positive_int
from core.experiments.trial import ScenarioSpec, TrialSpec, start_session, strongest_plan, trial_user
from core.features import features
from core.io.geojson import CARDWELL, GBR_17
from core.users import USER_TYPES

KS = (2, 5, 10, 20)
COLUMNS = ("T_curr", "centre", "uniform mean", "posterior mean")


def _trial(job: tuple[ScenarioSpec, str, int, int, tuple[int, ...]]) -> dict[str, float]:
    sspec, user_type, trial, seed, ks = job
    spec = TrialSpec(
        sspec,
        user_type,
        list(USER_TYPES).index(user_type),
        trial,
        seed,
        ("default",),
        max(ks),
        learning.QUERY_SOLVER,
        "default",
    )
    sc, w_star, (s_learn, s_user, _) = trial_user(spec)
    r_star = strongest_plan(spec, sc, w_star).reward
    ratio = lambda tours: float(features(sc, tours) @ w_star) / r_star  # noqa: E731
    cosine = lambda w: float(w @ w_star / np.linalg.norm(w) / np.linalg.norm(w_star))  # noqa: E731
    state, user = start_session(spec, sc, w_star, s_learn, s_user, "default")
    out: dict[str, float] = {}
    cache: dict = {}
    for k in range(1, max(ks) + 1):
        q = learning.propose(sc, state, cache=cache)
        if q.converged:
            break  # never seen for default; the rows after it stay missing (NaN means)
        state = learning.record(sc, state, q, user.choose(q.phi_current, q.phi_new))
        if k not in ks:
            continue
        poly = state.polytope().consistent()
        centre = poly.chebyshev_centre()[0]
        uniform = poly.sample(300, np.random.default_rng([k, 12])).mean(axis=0)
        posterior = learning.estimate(sc, state)
        out[f"T_curr{k}"] = ratio(state.tours())
        for name, w in (("centre", centre), ("uniform mean", uniform), ("posterior mean", posterior)):
            out[f"{name}{k}"] = ratio(planning.solve(sc, w, "default").tours)
            out[f"cos {name}{k}"] = cosine(w)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", type=positive_int, metavar="N", help="N random regions (default: the 17 GBR zones)")
    ap.add_argument("--budget-factor", type=float, default=2.0)
    ap.add_argument("--trials", type=positive_int, default=4, help="users per user type (default 4)")
    ap.add_argument(
        "--answers",
        type=positive_int,
        default=max(KS),
        help=f"answers per user; estimates after {', '.join(map(str, KS))} of them (default {max(KS)})",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=positive_int, default=2)
    args = ap.parse_args()
    ks = tuple(k for k in KS if k <= args.answers) or (args.answers,)
    if args.budget_factor <= 0:
        ap.error("--budget-factor must be positive")
    gbr = args.synthetic is None
    sspec = ScenarioSpec(
        str(GBR_17) if gbr else None, CARDWELL if gbr else None, args.synthetic, 2 if gbr else 4, args.budget_factor, 0
    )
    jobs = [(sspec, t, i, args.seed, ks) for t in USER_TYPES for i in range(args.trials)]
    with ProcessPoolExecutor(args.workers) as pool:
        res = list(pool.map(_trial, jobs))
    half = lambda v: 1.96 * np.nanstd(v, ddof=1) / np.sqrt(np.sum(~np.isnan(v)))  # noqa: E731
    print(f"{len(res)} users; ratio of the tours (ILS-300) planned for each estimate, mean +- 95 %; cosine to w*")
    print(f"{'k':>3}" + "".join(f"{c:>18}" for c in COLUMNS) + "".join(f"{'cos ' + c:>20}" for c in COLUMNS[1:]))
    for k in ks:

        def col(key: str, k: int = k) -> np.ndarray:  # k bound as a default: this step's column, not the last one
            return np.array([r.get(f"{key}{k}", np.nan) for r in res])

        cells = "".join(f"{np.nanmean(col(c)):>11.3f} ±{half(col(c)):.3f}" for c in COLUMNS)
        cells += "".join(f"{np.nanmean(col('cos ' + c)):>20.3f}" for c in COLUMNS[1:])
        print(f"{k:>3}{cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
