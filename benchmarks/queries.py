"""``tourpref bench queries``: the time of one query per learning method on the 17-zone GBR scenario (or the
regions of a file nearest a depot), and the reward ratio it reaches, so a faster method is not mistaken for an
equally good one; with ``--marks K`` each session also runs with the person's marks, interleaved."""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from core import learning, planning
from core.features import features
from core.io.geojson import GBR_17, from_geojson, gbr17, nearest_features
from core.users import USER_TYPES, BoltzmannUser, choose_marks, design_weights

from .common import BenchError


def bench_queries(args: argparse.Namespace) -> int:
    for m in args.methods:
        if m not in learning.GENERATORS:
            raise BenchError(f"unknown query method {m!r}; choose from {', '.join(sorted(learning.GENERATORS))}")
    path = args.data or GBR_17
    if not Path(path).is_file():
        raise BenchError(f"{path}: the 17-zone GBR file is not there (pass --data)")
    nearest, depot = getattr(args, "nearest", None), getattr(args, "depot", None)
    if (nearest is None) != (depot is None) or (nearest is not None and args.data is None):
        raise BenchError("--nearest N needs --data GEOJSON and --depot LON,LAT (and --depot needs --nearest)")
    if nearest is None:
        scen = gbr17(path=path)
    else:
        scen = from_geojson(nearest_features(path, depot, nearest), depot, robots=4, seed=0, budget_factor=2.0)
    marks_k = int(getattr(args, "marks", 0))
    types = list(USER_TYPES.values())
    users = []
    for i in range(args.sessions):
        ut = types[i % len(types)]
        w = design_weights(scen, ut.sigma, ut.p, np.random.default_rng([args.seed, i]))
        users.append((w, planning.solve(scen, w, "default", seed=0).reward))
    print(
        f"{scen.name}: {scen.n_regions} regions, {scen.n_robots} robots; {args.sessions} Boltzmann users x "
        f"{args.answers} answers per method, queries planned with {learning.QUERY_SOLVER!r}"
    )
    print(f"{'method':<26}{'queries':>8}{'median ms':>11}{'p90 ms':>9}{'max ms':>9}{'median CPU ms':>15}{'ratio':>8}")
    for m in args.methods:
        variants = [0, marks_k] if marks_k else [0]
        ms: dict[int, list[float]] = {k: [] for k in variants}
        cpu: dict[int, list[float]] = {k: [] for k in variants}
        ratios: dict[int, list[float]] = {k: [] for k in variants}
        for i, (w, r_star) in enumerate(users):
            for k in variants:  # the same session with and without marks, one after the other
                state = learning.start(scen, m, seed=args.seed + i)
                for region, word in choose_marks(scen, w, k, np.random.default_rng([args.seed, i, 1])):
                    state = learning.mark(scen, state, region, word)
                user = BoltzmannUser(w, seed=[args.seed, i])
                for _ in range(args.answers):
                    t0, c0 = time.perf_counter(), time.process_time()
                    q = learning.propose(scen, state)
                    ms[k].append(1e3 * (time.perf_counter() - t0))
                    cpu[k].append(1e3 * (time.process_time() - c0))
                    if q.converged or q.phi_new is None:  # the same per the learner contract
                        break
                    state = learning.record(scen, state, q, user.choose(q.phi_current, q.phi_new))
                ratios[k].append(float(features(scen, state.tours()) @ w) / r_star)
        for k in variants:
            name = m if not k else f"{m}, {k} marks"
            print(
                f"{name:<26}{len(ms[k]):>8}{statistics.median(ms[k]):>11.1f}{float(np.percentile(ms[k], 90)):>9.1f}"
                f"{max(ms[k]):>9.1f}{statistics.median(cpu[k]):>15.1f}{statistics.fmean(ratios[k]):>8.3f}"
            )
        if marks_k:
            print(
                f"{m}: median CPU ms with {marks_k} marks / without: "
                f"{statistics.median(cpu[marks_k]) / statistics.median(cpu[0]):.2f}"
            )
    return 0
