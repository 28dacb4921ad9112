"""``tourpref bench gtop`` and ``bench exact``: the GTOP solvers' time and reward on the 17-zone GBR scenario
with random weights, and against the exact MILP on random small instances."""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from core import planning
from core.io.geojson import GBR_17, gbr17
from core.scenario import Region, Scenario, build

from .common import BenchError, check_solvers


def bench_gtop(args: argparse.Namespace) -> int:
    check_solvers(args.solver)
    path = args.data or GBR_17
    if not Path(path).is_file():
        raise BenchError(f"{path}: the 17-zone GBR file is not there (pass --data)")
    scen = gbr17(robots=args.robots, path=path)
    rng = np.random.default_rng(args.seed)
    weights = [rng.uniform(size=scen.n_features) for _ in range(args.runs)]
    print(
        f"{scen.name}: {scen.n_points} vertices, {scen.n_regions} regions, {scen.n_robots} robots, "
        f"budget {scen.budgets[0] / 1000:.1f} km each; {args.runs} solves per solver with random weights"
    )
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
        ratio = statistics.fmean(r / b for r, b in zip(rewards, base, strict=True) if b > 0)
        print(
            f"{s:<10}{statistics.median(ms):>11.2f}{float(np.percentile(ms, 95)):>9.2f}{max(ms):>9.2f}"
            f"{statistics.median(cpu):>15.2f}{ratio:>17.4f}"
        )
    return 0


def random_small(seed: int, points: int, robots: int) -> tuple[Scenario, np.ndarray]:
    """A random planar instance: 3-4 regions, distinct start and end, random budgets and access sets."""
    rng = np.random.default_rng(seed)
    n_regions = min(points, int(rng.integers(3, 5)))
    pts = rng.uniform(0, 10, size=(points, 2))
    region = np.concatenate([np.arange(n_regions), rng.integers(0, n_regions, points - n_regions)])
    scen = build(
        f"small-{seed}",
        [Region(f"r{i}") for i in range(n_regions)],
        pts,
        region,
        rng.uniform(0, 10, 2),
        end=rng.uniform(0, 10, 2),
        robots=robots,
        budget=list(rng.uniform(15, 30, robots)),
        access=rng.uniform(size=(robots, points)) < 0.8,
        geographic=False,
    )
    return scen, rng.uniform(size=scen.n_features)


def bench_exact(args: argparse.Namespace) -> int:
    check_solvers(args.solver)
    ratios: dict[str, list[float]] = {s: [] for s in args.solver}
    exact_s: list[float] = []
    for i in range(args.instances):
        scen, w = random_small(args.seed + i, args.points, args.robots)
        t0 = time.perf_counter()
        try:
            opt = planning.solve(
                scen, w, "exact", max_vertices=max(planning.EXACT_MAX_VERTICES, int(scen.access.sum()))
            )
        except ValueError as exc:
            raise BenchError(str(exc)) from None
        exact_s.append(time.perf_counter() - t0)
        for s in args.solver:
            r = planning.solve(scen, w, s, seed=args.seed).reward
            if r > opt.reward + 1e-9:
                raise BenchError(f"{s} beat the exact optimum on instance {i} ({r} > {opt.reward}): a bug")
            ratios[s].append(r / opt.reward if opt.reward > 0 else 1.0)
    print(
        f"{args.instances} random instances, {args.points} locations, {args.robots} robots; "
        f"exact MILP median {statistics.median(exact_s):.2f} s, max {max(exact_s):.2f} s"
    )
    print(f"{'solver':<10}{'mean reward / optimum':>23}{'worst':>8}{'optimal':>9}")
    for s, rs in ratios.items():
        print(f"{s:<10}{statistics.fmean(rs):>23.4f}{min(rs):>8.4f}{sum(x >= 1 - 1e-9 for x in rs):>6}/{len(rs)}")
    return 0
