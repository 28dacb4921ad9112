"""``tourpref bench scale``: how solve and question times grow with the map, on the real reef.

The scenarios are the GBR Green Zones nearest Townsville (:func:`core.io.geojson.green_zones`, depot at
146.82 E, 19.26 S): ``--sizes`` regions (default 17, 40, 80 and all 161), fleets of ``--robots`` robots
(default 2 and 4) with ``--budgets-km`` each (default 400 and 1500 km). For every combination it prints one
row of a Markdown table:

* ``greedy``, ``local`` and ILS-30 (``ils`` with 30 iterations): the median time of one solve over
  ``--solves`` uniform random weight vectors;
* for each of ``--methods`` (default ``default`` and ``max-regret``): the median and 95th percentile of one
  question (``core.learning.propose``, the learner's whole step, planner ``local``) over ``--users`` simulated
  Boltzmann users of the experiments' design answering ``--questions`` questions each; the first question
  of a session is included; each question plans on ``--plan-threads`` threads (default every core);
* with ``default`` among the methods: the seconds its plan library (:mod:`core.learning.library`, planned
  once per map and fleet, before the first question) takes to plan on one thread and on every core.

``--synthetic`` replaces the reef by random regions (:func:`core.scenario.synthetic`, geographic, in a
600 km square around the depot): maps larger than the reef, up to the app's 500-region cap.

All kernels are compiled before the first timing (:func:`core.warm_up`). Times are wall-clock on this
machine; run on an idle machine and compare rows of the same run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from core import learning, planning
from core.io.geojson import GREEN_ZONES, TOWNSVILLE, green_zones
from core.learning import library
from core.scenario import ScenarioError, synthetic
from core.users import USER_TYPES, BoltzmannUser, design_weights

from .common import BenchError

#: Side of the square the ``--synthetic`` regions are drawn in (km).
SYNTHETIC_EXTENT_KM = 600.0

SOLVERS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("greedy", "greedy", {}),
    ("local", "local", {}),
    ("ILS-30", "ils", {"iterations": 30}),
)


def _int_list(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}") from None
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}")
    return out


def _float_list(text: str) -> list[float]:
    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive numbers, got {text!r}") from None
    if not out or not all(x > 0 and np.isfinite(x) for x in out):
        raise argparse.ArgumentTypeError(f"expected comma-separated positive numbers, got {text!r}")
    return out


def add_parser(bsub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from core.arguments import positive_int

    s = bsub.add_parser("scale", help="solve and question times on the Green Zones nearest Townsville, by size")
    s.add_argument(
        "--sizes",
        type=_int_list,
        default=[17, 40, 80, 161],
        metavar="LIST",
        help="numbers of regions (default 17,40,80,161)",
    )
    s.add_argument("--robots", type=_int_list, default=[2, 4], metavar="LIST", help="fleet sizes (default 2,4)")
    s.add_argument(
        "--budgets-km",
        type=_float_list,
        default=[400.0, 1500.0],
        metavar="LIST",
        help="budget of every robot in km (default 400,1500)",
    )
    s.add_argument("--solves", type=positive_int, default=20, help="random weight vectors per solver (default 20)")
    s.add_argument(
        "--methods",
        default="default,max-regret",
        metavar="NAMES",
        help="query methods timed (default default,max-regret; 'none' for solvers only)",
    )
    s.add_argument("--users", type=positive_int, default=2, help="simulated users per method (default 2)")
    s.add_argument("--questions", type=positive_int, default=10, help="questions per user (default 10)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument(
        "--plan-threads",
        type=positive_int,
        default=None,
        metavar="N",
        help="threads each question plans on (default: every core, as the app's questions do)",
    )
    s.add_argument(
        "--data",
        type=Path,
        default=GREEN_ZONES,
        metavar="GEOJSON",
        help="the Green Zones file (default: the shared data folder)",
    )
    s.add_argument(
        "--synthetic",
        action="store_true",
        help="random regions in a 600 km square instead of the Green Zones (maps beyond 161 regions)",
    )
    s.add_argument("--json", type=Path, default=None, metavar="OUT", help="also write every timing here")
    return s


def _median_ms(xs: list[float]) -> float:
    return 1e3 * statistics.median(xs)


def _p95_ms(xs: list[float]) -> float:
    return 1e3 * float(np.percentile(xs, 95))


def solve_times(sc: Any, solves: int, seed: int) -> dict[str, list[float]]:
    rng = np.random.default_rng(seed)
    weights = [rng.uniform(size=sc.n_features) for _ in range(solves)]
    out: dict[str, list[float]] = {}
    for label, name, opts in SOLVERS:
        ts = []
        for w in weights:
            t0 = time.perf_counter()
            planning.solve(sc, w, name, **opts)
            ts.append(time.perf_counter() - t0)
        out[label] = ts
    return out


def library_seconds(sc: Any, threads: int) -> float:
    """Seconds to plan the shipped learner's plan library for ``sc`` (uncached) on ``threads`` threads."""
    t0 = time.perf_counter()
    library.build(sc, learning.options_of("default").library, threads=threads)
    return time.perf_counter() - t0


def question_times(sc: Any, method: str, users: int, questions: int, seed: int, threads: int) -> list[float]:
    """Seconds per ``propose`` over ``users`` simulated people answering ``questions`` questions each, each
    question planning on ``threads`` threads (``propose(..., threads=)``)."""
    types = list(USER_TYPES.values())
    ts = []
    for u in range(users):
        ut = types[u % len(types)]
        w_star = design_weights(sc, ut.sigma, ut.p, np.random.default_rng([seed, u]))
        user = BoltzmannUser(w_star, seed=[seed, u])
        state = learning.start(sc, method, seed=seed + u)
        for _ in range(questions):
            t0 = time.perf_counter()
            q = learning.propose(sc, state, threads=threads)
            ts.append(time.perf_counter() - t0)
            if q.converged or q.phi_new is None:  # the same per the learner contract
                break
            state = learning.record(sc, state, q, user.choose(q.phi_current, q.phi_new))
    return ts


def run(args: argparse.Namespace) -> int:
    import core

    methods = [] if args.methods.strip() == "none" else [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in learning.GENERATORS:
            raise BenchError(f"unknown query method {m!r}; choose from {', '.join(sorted(learning.GENERATORS))}")
    if not args.synthetic and not args.data.is_file():
        raise BenchError(f"{args.data}: the Green Zones file is not there (pass --data)")
    if args.json is not None and not args.json.parent.is_dir():
        raise BenchError(f"{args.json.parent}: the folder for --json does not exist")
    core.warm_up()
    head = "| regions | vertices | robots | km | greedy ms | local ms | ILS-30 ms |"
    rule = "|---|---|---|---|---|---|---|"
    threads = sorted({1, planning.CORES})  # one column on a one-core machine
    if "default" in methods:
        head += "".join(f" library s, {n} thread{'s' * (n > 1)} |" for n in threads)
        rule += "---|" * len(threads)
    for m in methods:
        head += f" {m} median ms | {m} p95 ms |"
        rule += "---|---|"
    where = (
        f"random regions in a {SYNTHETIC_EXTENT_KM:g} km square"
        if args.synthetic
        else f"GBR Green Zones nearest Townsville {TOWNSVILLE}"
    )
    plan_threads = args.plan_threads or planning.CORES
    print(
        f"{where}; {args.solves} solves per solver, {args.users} users x {args.questions} questions per method, "
        f"each question planning on {plan_threads} thread{'s' * (plan_threads > 1)}"
    )
    print(head)
    print(rule, flush=True)
    rows = []
    for n in args.sizes:
        for m_ in args.robots:
            for km in args.budgets_km:
                try:
                    if args.synthetic:
                        sc = synthetic(
                            n, robots=m_, seed=args.seed, geographic=True, extent=SYNTHETIC_EXTENT_KM, centre=TOWNSVILLE
                        ).with_fleet(budgets=km * 1000.0)
                    else:
                        sc = green_zones(n, robots=m_, budget_km=km, path=args.data)
                except ScenarioError as exc:
                    raise BenchError(str(exc)) from None
                st = solve_times(sc, args.solves, args.seed)
                row: dict[str, Any] = {
                    "regions": sc.n_regions,
                    "vertices": sc.n_points,
                    "robots": m_,
                    "km": km,
                    "solve_s": st,
                    "question_s": {},
                }
                line = (
                    f"| {sc.n_regions} | {sc.n_points} | {m_} | {km:g} | "
                    + " | ".join(f"{_median_ms(st[label]):.2f}" for label, _, _ in SOLVERS)
                    + " |"
                )
                if "default" in methods:
                    row["library_s"] = {n_: library_seconds(sc, n_) for n_ in threads}
                    line += " " + " | ".join(f"{t:.2f}" for t in row["library_s"].values()) + " |"
                for method in methods:
                    qt = question_times(sc, method, args.users, args.questions, args.seed, plan_threads)
                    row["question_s"][method] = qt
                    line += f" {_median_ms(qt):.1f} | {_p95_ms(qt):.1f} |"
                rows.append(row)
                print(line, flush=True)
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {
                    "settings": {
                        k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k != "func"
                    },
                    "rows": rows,
                },
                indent=1,
            ),
            encoding="utf-8",
        )
        print(f"\nwrote {args.json}")
    return 0
