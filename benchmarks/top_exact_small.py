"""Prove the optimum of a Chao TOP instance whose budget leaves only a few reachable vertices.

A vertex ``v`` can be in a feasible tour only if start -> v -> end fits the budget (triangle inequality), so
restricting every robot to those vertices loses nothing; when few remain, the exact MILP of
:func:`core.planning.exact` solves the instance. Used for instances where no solver reaches the table value.

    .venv/bin/python benchmarks/top_exact_small.py ../shared/data/top/chao/Set5/p5.3.e.txt --reference ../shared/data/top/chao_bks.txt
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from core import planning
from core.io import top


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("instance", type=Path)
    ap.add_argument("--reference", type=Path)
    ap.add_argument("--max-vertices", type=int, default=60, help="largest number of robot-vertex copies to accept")
    args = ap.parse_args()
    scen, w = top.load(args.instance)
    d = scen.dist
    single = d[scen.start_node, : scen.n_points] + d[: scen.n_points, scen.end_node]
    reach = single <= scen.budgets[0] * (1 + planning.BUDGET_RTOL)
    small = scen.with_fleet(access=np.broadcast_to(reach, scen.access.shape))
    t0 = time.perf_counter()
    plan = planning.solve(small, w, "exact", max_vertices=args.max_vertices)
    planning.check_feasible(scen, plan.tours)
    ref = top.read_reference(args.reference).get(args.instance.name) if args.reference else None
    print(f"{args.instance.name}: {int(reach.sum())} of {scen.n_points} vertices reachable, {scen.n_robots} robots, "
          f"tmax {scen.budgets[0]:g}")
    print(f"exact optimum {top.score(scen, list(plan.tours)):g} (reference {ref}) in {time.perf_counter() - t0:.1f} s")
    print("routes (file indices):", [top.file_route(scen, t) if len(t) else [] for t in plan.tours])
    print("lengths:", [round(float(x), 4) for x in plan.lengths])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
