"""``tourpref bench``: solver benchmarks that print measured figures (speed is measured here, never in tests).

Subcommands:

``bench top DIR --reference FILE [--solver NAMES] [--time-limit S] [--cpu-time-limit S] [--iterations N] [--every K] [--sets 4,5,6,7] --json OUT``
    The Chao, Golden & Wasil (1996) team orienteering instances under ``DIR`` (searched recursively for
    ``p<set>.<m>.<letter>.txt``), read with :mod:`core.top`. Per set the files are sorted by (vehicles, letter)
    and every ``K``-th is kept, starting with the first. ``NAMES`` is a comma-separated list of planner
    solvers and/or ``vroom`` (the pyvroom peer, optional extra ``bench``). Per instance: the routes (vertex
    indices in file order, start and end included; a robot that is not used has an empty route), score,
    reference value, gap = (reference - score) / reference (instances with reference > 0; negative = better
    than the table), wall-clock seconds and CPU seconds of this process (on a shared machine the wall time
    includes waiting for a core). The summary gives mean/median/max gap and seconds per solver.

``bench gtop [--runs N] [--robots M] [--solver NAMES] [--iterations N]``
    One GTOP solve of the 17-zone GBR scenario (depot Cardwell) with random weights, repeated: median and
    95th-percentile milliseconds and the mean reward relative to the greedy, per solver.

``bench queries [--methods NAMES] [--sessions N] [--answers K] [--data GEOJSON]``
    The time of one query (``core.queries.propose``) on the 17-zone GBR scenario, per learning method: ``N``
    simulated Boltzmann users (one per user type in turn) answer ``K`` queries each; median, 90th percentile
    and max milliseconds, wall-clock and CPU, and the reward ratio after the last answer (against ``T*`` of
    the ``default`` solver), so a faster method is not mistaken for an equally good one.

``bench exact [--instances N] [--points P] [--robots M]``
    The heuristics against the exact MILP on random small instances: how close they get, how often optimal.

``bench scale [--sizes 17,40,80,161] [--robots 2,4] [--budgets-km 400,1500] ...``
    Solve and question times on the GBR Green Zones nearest Townsville, by map size (:mod:`core.bench_scale`).

Exit code 2 with a message naming the problem for bad flags, missing directories or files.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import shlex
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import planning, top
from .cli import positive_float, positive_int
from .features import tour_lengths
from .scenario import Scenario, ScenarioError

#: Scale from Chao's float distances to the integer durations vroom needs (1/1000 of a distance unit).
VROOM_SCALE = 1000


class BenchError(Exception):
    """A benchmark cannot run; the message says why. The command exits with code 2."""


# -- argument types ------------------------------------------------------------------------------------------


def _int_list(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated set numbers such as 4,5,6,7, got {text!r}") from None
    if not out:
        raise argparse.ArgumentTypeError("expected at least one set number")
    return out


def _names(text: str) -> list[str]:
    out = [x.strip() for x in text.split(",") if x.strip()]
    if not out:
        raise argparse.ArgumentTypeError("expected at least one solver name")
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="solver benchmarks (print measured figures)")
    bsub = p.add_subparsers(dest="bench", required=True, metavar="BENCH")

    t = bsub.add_parser("top", help="Chao TOP instances: score, gap to the reference, seconds")
    t.add_argument("dir", type=Path, metavar="DIR", help="folder with the Chao instance files (searched recursively)")
    t.add_argument("--reference", type=Path, required=True, metavar="FILE", help="best-known values, '<file> <value>' per line")
    t.add_argument("--solver", type=_names, default=["default"], metavar="NAMES",
                   help="comma-separated solvers: planner solvers and/or 'vroom' (default: default)")
    t.add_argument("--time-limit", type=positive_float, default=None, metavar="S", help="per-instance cap in seconds for solvers that take one")
    t.add_argument("--cpu-time-limit", type=positive_float, default=None, metavar="S",
                   help="per-instance cap in CPU seconds of this process (robust on a shared machine)")
    t.add_argument("--iterations", type=positive_int, default=None, metavar="N", help="iteration budget for the iterated local search")
    t.add_argument("--every", type=positive_int, default=1, metavar="K", help="keep every K-th instance of each set (default 1)")
    t.add_argument("--sets", type=_int_list, default=None, metavar="LIST", help="comma-separated set numbers, e.g. 4,5,6,7")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--vroom-exploration", type=int, choices=range(1, 6), default=5, metavar="1-5", help="vroom exploration level (default 5)")
    t.add_argument("--json", type=Path, required=True, metavar="OUT", help="write per-instance results and the summary here")
    t.set_defaults(func=_run(bench_top))

    g = bsub.add_parser("gtop", help="median time of one GTOP solve on the 17-zone GBR scenario")
    g.add_argument("--runs", type=positive_int, default=50, help="solves per solver, each with new random weights (default 50)")
    g.add_argument("--robots", type=positive_int, default=2)
    g.add_argument("--solver", type=_names, default=["greedy", "local", "default"], metavar="NAMES")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--iterations", type=positive_int, default=None, metavar="N",
                   help="iteration budget passed to the solvers (the iterated local search uses it)")
    g.add_argument("--data", type=Path, default=None, metavar="GEOJSON", help="the 17-zone file (default: shared data folder)")
    g.set_defaults(func=_run(bench_gtop))

    q = bsub.add_parser("queries", help="median time of one query per learning method on the 17-zone GBR scenario")
    q.add_argument("--methods", type=_names, default=["default", "max-regret"], metavar="NAMES",
                   help="comma-separated query methods (default: default,max-regret)")
    q.add_argument("--sessions", type=positive_int, default=8, help="simulated users per method (default 8)")
    q.add_argument("--answers", type=positive_int, default=20, help="answers per session (default 20)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--data", type=Path, default=None, metavar="GEOJSON", help="the 17-zone file (default: shared data folder)")
    q.set_defaults(func=_run(bench_queries))

    e = bsub.add_parser("exact", help="heuristics against the exact MILP on random small instances")
    e.add_argument("--instances", type=positive_int, default=20)
    e.add_argument("--points", type=positive_int, default=10, help="locations per instance (default 10)")
    e.add_argument("--robots", type=positive_int, default=2)
    e.add_argument("--solver", type=_names, default=["greedy", "local", "default"], metavar="NAMES")
    e.add_argument("--seed", type=int, default=0)
    e.set_defaults(func=_run(bench_exact))

    from . import bench_scale

    bench_scale.add_parser(bsub).set_defaults(func=_run(bench_scale.run))


def _run(fn: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    def go(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except (BenchError, ScenarioError) as exc:
            print(f"tourpref bench {args.bench}: error: {exc}", file=sys.stderr)
            return 2

    return go


def _check_solvers(names: Sequence[str], extra: Sequence[str] = ()) -> None:
    known = sorted({*planning.SOLVERS, *extra})
    for n in names:
        if n not in known:
            raise BenchError(f"unknown solver {n!r}; choose from {', '.join(known)}")


# -- bench top -----------------------------------------------------------------------------------------------
def find_instances(root: Path, *, sets: Sequence[int] | None = None, every: int = 1) -> list[Path]:
    """Chao instance files under ``root``, per set sorted by (vehicles, letter), every ``every``-th kept."""
    if not root.is_dir():
        raise BenchError(f"{root}: no such directory")
    by_set: dict[int, list[tuple[tuple[int, int, str], Path]]] = {}
    for f in root.rglob("*.txt"):
        key = top.instance_key(f)
        if key is not None and (sets is None or key[0] in sets):
            by_set.setdefault(key[0], []).append((key, f))
    out: list[Path] = []
    for s in sorted(by_set):
        files = [f for _, f in sorted(by_set[s], key=lambda kf: (kf[0], kf[1].name))]
        out.extend(files[::every])
    if not out:
        wanted = f" of sets {','.join(map(str, sets))}" if sets else ""
        raise BenchError(f"{root}: no Chao instance files (p<set>.<m>.<letter>.txt){wanted}")
    return out


def solve_top(scen: Scenario, w: np.ndarray, solver: str, *, seed: int = 0, time_limit: float | None = None,
              cpu_time_limit: float | None = None, iterations: int | None = None,
              exploration: int = 5) -> list[np.ndarray]:
    """Tours (location indices) of one TOP instance by a planner solver or by the vroom peer."""
    if solver == "vroom":
        return vroom_tours(scen, w, exploration=exploration, time_limit=time_limit)
    opts: dict[str, Any] = {}
    if time_limit is not None:
        opts["time_limit"] = time_limit
    if cpu_time_limit is not None:
        opts["cpu_time_limit"] = cpu_time_limit
    if iterations is not None:
        opts["iterations"] = iterations
    return list(planning.solve(scen, w, solver, seed=seed, **opts).tours)


def vroom_tours(scen: Scenario, w: np.ndarray, *, exploration: int = 5, time_limit: float | None = None) -> list[np.ndarray]:
    """The pyvroom peer: the TOP as a prize-collecting VRP (job priority = score, max travel time = budget).

    vroom needs integer durations: distances are scaled by :data:`VROOM_SCALE` and rounded UP, and the budget
    rounded down, so every route vroom accepts is within the budget in the unscaled Euclidean distances
    (checked by the caller). vroom maximises the total priority of the served jobs first, then minimises
    cost; priorities are integers 0-100, which holds for the Chao scores. One thread, like our solvers.
    """
    try:
        import vroom
    except ImportError:
        raise BenchError("the vroom peer needs pyvroom: pip install '.[bench]'") from None
    if np.any(w != np.round(w)) or np.any(w > 100):
        raise BenchError(f"{scen.name}: vroom priorities must be integers 0-100, the scores are not")
    L = scen.n_points
    durations = np.ceil(np.asarray(scen.dist) * VROOM_SCALE).astype(np.int64)
    inp = vroom.Input()
    inp.set_durations_matrix("car", durations)
    inp.add_vehicle([
        vroom.Vehicle(k + 1, start=scen.start_node, end=scen.end_node,
                      max_travel_time=int(math.floor(float(b) * VROOM_SCALE)))
        for k, b in enumerate(scen.budgets)
    ])
    inp.add_job([vroom.Job(v + 1, location=v, priority=int(w[scen.point_region[v]])) for v in range(L)])
    kwargs: dict[str, Any] = {"exploration_level": exploration, "nb_threads": 1}
    if time_limit is not None:
        from datetime import timedelta

        kwargs["timeout"] = timedelta(seconds=time_limit)
    sol = inp.solve(**kwargs)
    routes = sol.routes
    tours = []
    for k in range(scen.n_robots):
        r = routes[(routes["vehicle_id"] == k + 1) & (routes["type"] == "job")]
        tours.append(np.asarray(r["location_index"], dtype=np.int64))
    return tours


def bench_top(args: argparse.Namespace) -> int:
    _check_solvers(args.solver, extra=("vroom",))
    if not args.reference.is_file():
        raise BenchError(f"{args.reference}: no such reference file")
    if not args.json.parent.is_dir():
        raise BenchError(f"{args.json.parent}: the folder for --json does not exist")
    reference = top.read_reference(args.reference)
    files = find_instances(args.dir, sets=args.sets, every=args.every)
    if "vroom" in args.solver and importlib.util.find_spec("vroom") is None:
        raise BenchError("the vroom peer needs pyvroom: pip install '.[bench]'")
    rows = []
    header = f"{'instance':<14}{'ref':>7}" + "".join(f"{s[:16]:>26}" for s in args.solver)
    print(header)
    for f in files:
        scen, w = top.load(f)
        ref = reference.get(f.name)
        row: dict[str, Any] = {"instance": f.name, "set": top.instance_key(f)[0], "vertices": scen.n_points + 2,
                               "vehicles": scen.n_robots, "tmax": float(scen.budgets[0]), "reference": ref, "results": {}}
        line = f"{f.name:<14}{'-' if ref is None else f'{ref:g}':>7}"
        for s in args.solver:
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                tours = solve_top(scen, w, s, seed=args.seed, time_limit=args.time_limit,
                                  cpu_time_limit=args.cpu_time_limit, iterations=args.iterations,
                                  exploration=args.vroom_exploration)
                secs, cpu = time.perf_counter() - t0, time.process_time() - c0
                planning.check_feasible(scen, tours)
                feasible = True
            except planning.InfeasiblePlan as exc:
                feasible, why = False, str(exc)
            except (ValueError, RuntimeError) as exc:  # e.g. the exact MILP refusing a big instance
                secs, cpu = time.perf_counter() - t0, time.process_time() - c0
                tours, feasible, why = [np.empty(0, dtype=np.int64)] * scen.n_robots, False, str(exc)
            score = top.score(scen, tours) if feasible else 0.0
            gap = (ref - score) / ref if ref is not None and ref > 0 else None
            res = {
                "routes": [top.file_route(scen, t) if len(t) else [] for t in tours],
                "score": score, "gap": gap, "seconds": secs, "cpu_seconds": cpu, "feasible": feasible,
                "lengths": [float(x) if len(t) else 0.0 for x, t in zip(tour_lengths(scen, tours), tours)],
            }
            if not feasible:
                res["error"] = why
            row["results"][s] = res
            g = "-" if gap is None else f"{100 * gap:.2f}%"
            line += f"{score:>9g}{g:>9}{secs:>7.3f}s" + ("!" if not feasible else " ")
        rows.append(row)
        print(line, flush=True)
    summary = {s: _summary([r["results"][s] for r in rows]) for s in args.solver}
    out = {
        "command": shlex.join(["tourpref", *sys.argv[1:]]) if sys.argv[1:2] == ["bench"] else None,
        "settings": {"dir": str(args.dir), "reference": str(args.reference), "solvers": args.solver,
                     "time_limit": args.time_limit, "cpu_time_limit": args.cpu_time_limit,
                     "iterations": args.iterations, "every": args.every,
                     "sets": args.sets, "seed": args.seed, "vroom_exploration": args.vroom_exploration},
        "instances": rows,
        "summary": summary,
    }
    args.json.write_text(json.dumps(out, indent=1), encoding="utf-8")
    print()
    print(summary_table(summary))
    print(f"\nwrote {args.json}")
    return 0


def _summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    gaps = [r["gap"] for r in results if r["gap"] is not None]
    secs = [r["seconds"] for r in results]
    cpu = [r["cpu_seconds"] for r in results]
    return {
        "instances": len(results),
        "with_reference": len(gaps),
        "mean_gap": statistics.fmean(gaps) if gaps else None,
        "median_gap": statistics.median(gaps) if gaps else None,
        "max_gap": max(gaps) if gaps else None,
        "matched": sum(abs(g) <= 1e-9 for g in gaps),
        "beat": sum(g < -1e-9 for g in gaps),
        "infeasible": sum(not r["feasible"] for r in results),
        "mean_seconds": statistics.fmean(secs),
        "median_seconds": statistics.median(secs),
        "max_seconds": max(secs),
        "mean_cpu_seconds": statistics.fmean(cpu),
        "max_cpu_seconds": max(cpu),
    }


def summary_table(summary: dict[str, dict[str, Any]]) -> str:
    """The summary as a Markdown table (pasted into docs/benchmarks.md)."""
    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:.2f}%"

    lines = ["| solver | instances (ref > 0) | mean gap | median gap | max gap | = ref | > ref | infeasible "
             "| mean s | median s | max s | mean CPU s | max CPU s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s, v in summary.items():
        lines.append(
            f"| {s} | {v['instances']} ({v['with_reference']}) | {pct(v['mean_gap'])} | {pct(v['median_gap'])} | "
            f"{pct(v['max_gap'])} | {v['matched']} | {v['beat']} | {v['infeasible']} | {v['mean_seconds']:.3f} | "
            f"{v['median_seconds']:.3f} | {v['max_seconds']:.3f} | {v['mean_cpu_seconds']:.3f} | {v['max_cpu_seconds']:.3f} |"
        )
    return "\n".join(lines)


# -- bench gtop ----------------------------------------------------------------------------------------------
def bench_gtop(args: argparse.Namespace) -> int:
    from .scenario import GBR_17, gbr17

    _check_solvers(args.solver)
    path = args.data or GBR_17
    if not Path(path).is_file():
        raise BenchError(f"{path}: the 17-zone GBR file is not there (pass --data)")
    scen = gbr17(robots=args.robots, path=path)
    rng = np.random.default_rng(args.seed)
    weights = [rng.uniform(size=scen.n_features) for _ in range(args.runs)]
    print(f"{scen.name}: {scen.n_points} vertices, {scen.n_regions} regions, {scen.n_robots} robots, "
          f"budget {scen.budgets[0] / 1000:.1f} km each; {args.runs} solves per solver with random weights")
    base = [planning.solve(scen, w, "greedy").reward for w in weights]
    opts: dict[str, Any] = {} if args.iterations is None else {"iterations": args.iterations}
    # Wall-clock times include waiting for a core on a shared machine; CPU time (this process) does not.
    print(f"{'solver':<10}{'median ms':>11}{'p95 ms':>9}{'max ms':>9}{'median CPU ms':>15}{'reward / greedy':>17}")
    for s in args.solver:
        planning.solve(scen, weights[0], s)  # warm-up: imports, caches
        ms, cpu, rewards = [], [], []
        for w in weights:
            t0, c0 = time.perf_counter(), time.process_time()
            plan = planning.solve(scen, w, s, seed=args.seed, **opts)
            ms.append(1e3 * (time.perf_counter() - t0))
            cpu.append(1e3 * (time.process_time() - c0))
            planning.check_feasible(scen, plan.tours)
            rewards.append(plan.reward)
        ratio = statistics.fmean(r / b for r, b in zip(rewards, base) if b > 0)
        print(f"{s:<10}{statistics.median(ms):>11.2f}{float(np.percentile(ms, 95)):>9.2f}{max(ms):>9.2f}"
              f"{statistics.median(cpu):>15.2f}{ratio:>17.4f}")
    return 0


# -- bench queries -------------------------------------------------------------------------------------------
def bench_queries(args: argparse.Namespace) -> int:
    from . import queries
    from .features import features
    from .scenario import GBR_17, gbr17
    from .users import USER_TYPES, BoltzmannUser, design_weights

    for m in args.methods:
        if m not in queries.GENERATORS:
            raise BenchError(f"unknown query method {m!r}; choose from {', '.join(sorted(queries.GENERATORS))}")
    path = args.data or GBR_17
    if not Path(path).is_file():
        raise BenchError(f"{path}: the 17-zone GBR file is not there (pass --data)")
    scen = gbr17(path=path)
    types = list(USER_TYPES.values())
    users = []
    for i in range(args.sessions):
        ut = types[i % len(types)]
        w = design_weights(scen, ut.sigma, ut.p, np.random.default_rng([args.seed, i]))
        users.append((w, planning.solve(scen, w, "default", seed=0).reward))
    print(f"{scen.name}: {scen.n_regions} regions, {scen.n_robots} robots; {args.sessions} Boltzmann users x "
          f"{args.answers} answers per method, queries planned with {queries.QUERY_SOLVER!r}")
    print(f"{'method':<26}{'queries':>8}{'median ms':>11}{'p90 ms':>9}{'max ms':>9}{'median CPU ms':>15}{'ratio':>8}")
    for m in args.methods:
        ms, cpu, ratios = [], [], []
        for i, (w, r_star) in enumerate(users):
            state = queries.start(scen, m, seed=args.seed + i)
            user = BoltzmannUser(w, seed=[args.seed, i])
            for _ in range(args.answers):
                t0, c0 = time.perf_counter(), time.process_time()
                q = queries.propose(scen, state)
                ms.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
                if q.converged:
                    break
                state = queries.record(scen, state, q, user.choose(q.phi_current, q.phi_new))
            ratios.append(float(features(scen, state.tours()) @ w) / r_star)
        print(f"{m:<26}{len(ms):>8}{statistics.median(ms):>11.1f}{float(np.percentile(ms, 90)):>9.1f}{max(ms):>9.1f}"
              f"{statistics.median(cpu):>15.1f}{statistics.fmean(ratios):>8.3f}")
    return 0


# -- bench exact ---------------------------------------------------------------------------------------------
def random_small(seed: int, points: int, robots: int) -> tuple[Scenario, np.ndarray]:
    """A random planar instance: 3-4 regions, distinct start and end, random budgets and access sets."""
    from .scenario import Region, build

    rng = np.random.default_rng(seed)
    n_regions = min(points, int(rng.integers(3, 5)))
    pts = rng.uniform(0, 10, size=(points, 2))
    region = np.concatenate([np.arange(n_regions), rng.integers(0, n_regions, points - n_regions)])
    scen = build(f"small-{seed}", [Region(f"r{i}") for i in range(n_regions)], pts, region, rng.uniform(0, 10, 2),
                 end=rng.uniform(0, 10, 2), robots=robots, budget=list(rng.uniform(15, 30, robots)),
                 access=rng.uniform(size=(robots, points)) < 0.8, geographic=False)
    return scen, rng.uniform(size=scen.n_features)


def bench_exact(args: argparse.Namespace) -> int:
    _check_solvers(args.solver)
    ratios: dict[str, list[float]] = {s: [] for s in args.solver}
    exact_s: list[float] = []
    for i in range(args.instances):
        scen, w = random_small(args.seed + i, args.points, args.robots)
        t0 = time.perf_counter()
        try:
            opt = planning.solve(scen, w, "exact", max_vertices=max(planning.EXACT_MAX_VERTICES, int(scen.access.sum())))
        except ValueError as exc:
            raise BenchError(str(exc)) from None
        exact_s.append(time.perf_counter() - t0)
        for s in args.solver:
            r = planning.solve(scen, w, s, seed=args.seed).reward
            if r > opt.reward + 1e-9:
                raise BenchError(f"{s} beat the exact optimum on instance {i} ({r} > {opt.reward}): a bug")
            ratios[s].append(r / opt.reward if opt.reward > 0 else 1.0)
    print(f"{args.instances} random instances, {args.points} locations, {args.robots} robots; "
          f"exact MILP median {statistics.median(exact_s):.2f} s, max {max(exact_s):.2f} s")
    print(f"{'solver':<10}{'mean reward / optimum':>23}{'worst':>8}{'optimal':>9}")
    for s, r in ratios.items():
        print(f"{s:<10}{statistics.fmean(r):>23.4f}{min(r):>8.4f}{sum(x >= 1 - 1e-9 for x in r):>6}/{len(r)}")
    return 0
