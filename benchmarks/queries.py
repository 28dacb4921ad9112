"""``tourpref bench queries``: the time of one query per learning method on the 17-zone GBR scenario, and the
reward ratio it reaches, so a faster method is not mistaken for an equally good one."""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from core import learning, planning
from core.features import features
from core.io.geojson import GBR_17, gbr17
from core.users import USER_TYPES, BoltzmannUser, design_weights

from .common import BenchError


def bench_queries(args: argparse.Namespace) -> int:
    for m in args.methods:
        if m not in learning.GENERATORS:
            raise BenchError(f"unknown query method {m!r}; choose from {', '.join(sorted(learning.GENERATORS))}")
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
    print(
        f"{scen.name}: {scen.n_regions} regions, {scen.n_robots} robots; {args.sessions} Boltzmann users x "
        f"{args.answers} answers per method, queries planned with {learning.QUERY_SOLVER!r}"
    )
    print(f"{'method':<26}{'queries':>8}{'median ms':>11}{'p90 ms':>9}{'max ms':>9}{'median CPU ms':>15}{'ratio':>8}")
    for m in args.methods:
        ms, cpu, ratios = [], [], []
        for i, (w, r_star) in enumerate(users):
            state = learning.start(scen, m, seed=args.seed + i)
            user = BoltzmannUser(w, seed=[args.seed, i])
            for _ in range(args.answers):
                t0, c0 = time.perf_counter(), time.process_time()
                q = learning.propose(scen, state)
                ms.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
                if q.converged or q.phi_new is None:  # the same per the learner contract
                    break
                state = learning.record(scen, state, q, user.choose(q.phi_current, q.phi_new))
            ratios.append(float(features(scen, state.tours()) @ w) / r_star)
        print(
            f"{m:<26}{len(ms):>8}{statistics.median(ms):>11.1f}{float(np.percentile(ms, 90)):>9.1f}{max(ms):>9.1f}"
            f"{statistics.median(cpu):>15.1f}{statistics.fmean(ratios):>8.3f}"
        )
    return 0
