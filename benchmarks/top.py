"""``tourpref bench top``: the Chao, Golden & Wasil (1996) team orienteering instances, solved by the planner
and optionally by vroom (the pyvroom peer): score, gap to the best-known value, wall-clock and CPU seconds."""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import shlex
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from core import planning
from core.features import tour_lengths
from core.io import top
from core.scenario import Scenario

from .common import BenchError, check_solvers

#: Scale from Chao's float distances to the integer durations vroom needs (1/1000 of a distance unit).
VROOM_SCALE = 1000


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


def solve_top(
    scen: Scenario,
    w: np.ndarray,
    solver: str,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    cpu_time_limit: float | None = None,
    iterations: int | None = None,
    exploration: int = 5,
) -> list[np.ndarray]:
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


def vroom_tours(
    scen: Scenario, w: np.ndarray, *, exploration: int = 5, time_limit: float | None = None
) -> list[np.ndarray]:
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
    inp.add_vehicle(
        [
            vroom.Vehicle(
                k + 1,
                start=int(scen.start_nodes[k]),
                end=int(scen.end_nodes[k]),
                max_travel_time=int(math.floor(float(b) * VROOM_SCALE)),
            )
            for k, b in enumerate(scen.budgets)
        ]
    )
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
    check_solvers(args.solver, extra=("vroom",))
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
        key = top.instance_key(f)
        assert key is not None  # find_instances keeps only files with a Chao instance name
        row: dict[str, Any] = {
            "instance": f.name,
            "set": key[0],
            "vertices": scen.n_points + 2,
            "vehicles": scen.n_robots,
            "tmax": float(scen.budgets[0]),
            "reference": ref,
            "results": {},
        }
        line = f"{f.name:<14}{'-' if ref is None else f'{ref:g}':>7}"
        for s in args.solver:
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                tours = solve_top(
                    scen,
                    w,
                    s,
                    seed=args.seed,
                    time_limit=args.time_limit,
                    cpu_time_limit=args.cpu_time_limit,
                    iterations=args.iterations,
                    exploration=args.vroom_exploration,
                )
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
                "score": score,
                "gap": gap,
                "seconds": secs,
                "cpu_seconds": cpu,
                "feasible": feasible,
                "lengths": [float(x) if len(t) else 0.0 for x, t in zip(tour_lengths(scen, tours), tours, strict=True)],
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
        "settings": {
            "dir": str(args.dir),
            "reference": str(args.reference),
            "solvers": args.solver,
            "time_limit": args.time_limit,
            "cpu_time_limit": args.cpu_time_limit,
            "iterations": args.iterations,
            "every": args.every,
            "sets": args.sets,
            "seed": args.seed,
            "vroom_exploration": args.vroom_exploration,
        },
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

    lines = [
        "| solver | instances (ref > 0) | mean gap | median gap | max gap | = ref | > ref | infeasible "
        "| mean s | median s | max s | mean CPU s | max CPU s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s, v in summary.items():
        lines.append(
            f"| {s} | {v['instances']} ({v['with_reference']}) | {pct(v['mean_gap'])} | {pct(v['median_gap'])} | "
            f"{pct(v['max_gap'])} | {v['matched']} | {v['beat']} | {v['infeasible']} | {v['mean_seconds']:.3f} | "
            f"{v['median_seconds']:.3f} | {v['max_seconds']:.3f} | {v['mean_cpu_seconds']:.3f} | "
            f"{v['max_cpu_seconds']:.3f} |"
        )
    return "\n".join(lines)
