"""Prove the optimum of a Chao TOP instance whose budget leaves only a few reachable vertices.

The exact MILP (:mod:`core.planning.exact`) leaves out every vertex no robot can reach within its budget, so
a tight instance is small enough to solve although its file has many vertices; this raises its size cap.
Used for instances where no solver reaches the table value.

    .venv/bin/python -m benchmarks.top_exact_small ../shared/data/top/chao/Set5/p5.3.e.txt \
        --reference ../shared/data/top/chao_bks.txt
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from core import planning
from core.io import top
from core.planning.exact import reachable


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("instance", type=Path)
    ap.add_argument("--reference", type=Path)
    ap.add_argument("--max-vertices", type=int, default=60, help="largest number of robot-vertex copies to accept")
    args = ap.parse_args(argv)
    scen, w = top.load(args.instance)
    t0 = time.perf_counter()
    plan = planning.solve(scen, w, "exact", max_vertices=args.max_vertices)
    planning.check_feasible(scen, plan.tours)
    ref = top.read_reference(args.reference).get(args.instance.name) if args.reference else None
    print(
        f"{args.instance.name}: {int(reachable(scen).any(axis=0).sum())} of {scen.n_points} vertices reachable, "
        f"{scen.n_robots} robots, tmax {scen.budgets[0]:g}"
    )
    print(f"exact optimum {top.score(scen, list(plan.tours)):g} (reference {ref}) in {time.perf_counter() - t0:.1f} s")
    print("routes (file indices):", [top.file_route(scen, t) if len(t) else [] for t in plan.tours])
    print("lengths:", [round(float(x), 4) for x in plan.lengths])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
