"""Chao TOP files whose budget is a rounded fraction, solved again with the exact one.

Chao, Golden & Wasil give every instance of a set and budget letter one total travel budget ``T``, shared
equally by the fleet: ``tmax_m = T / m`` for ``m`` = 2, 3 and 4 vehicles. The files print ``tmax`` with one
decimal, so for three and four vehicles it is often ``T / m`` rounded (p5.3.e: ``T = 25``, ``25 / 3 = 8.333``
printed as 8.3). ``T`` is read from the two-vehicle file of the same set and letter (``2 x tmax``; those
budgets are whole or half numbers, exact with one decimal). For every file whose ``tmax`` differs from
``T / m`` this solves the instance with the file's budget (the iterated local search under a CPU-time cap)
and, when the budget is below ``T / m`` (truncated) and the score below the reference value, again with
``T / m``. The verdict: ``closes`` when the score with ``T / m`` equals the reference (as if the reference was
computed for the untruncated budget), ``over`` when it exceeds it (``T / m`` allows more than the reference,
which so belongs to the file's budget: the gap is the solver's), ``short`` when it stays below. A file whose
budget was rounded up is only reported.

    .venv/bin/python -m benchmarks.top_budgets ../shared/data/top/chao --reference ../shared/data/top/chao_bks.txt
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from core import planning
from core.io import top


def total_budgets(files: list[Path]) -> dict[tuple[int, str], float]:
    """``T`` per (set, letter), from the two-vehicle file's ``tmax``."""
    out = {}
    for f in files:
        key = top.instance_key(f)
        if key is not None and key[1] == 2:
            out[key[0], key[2]] = 2 * float(top.read_instance(f).budgets[0])
    return out


def best_score(scen, w, cpu_time_limit: float, seed: int) -> float:
    plan = planning.solve(scen, w, "default", cpu_time_limit=cpu_time_limit, seed=seed)
    planning.check_feasible(scen, plan.tours)
    return top.score(scen, list(plan.tours))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path, help="folder with the Chao instance files (searched recursively)")
    ap.add_argument("--reference", type=Path, required=True, help="best-known values, '<file> <value>' per line")
    ap.add_argument("--sets", type=lambda s: {int(x) for x in s.split(",")}, default=None, help="e.g. 4,5")
    ap.add_argument("--cpu-time-limit", type=float, default=1.0, help="CPU seconds per solve (default 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--instances",
        type=lambda s: set(s.split(",")),
        default=None,
        help="only these files, e.g. p5.3.e.txt,p1.3.h.txt",
    )
    args = ap.parse_args(argv)
    files = sorted(
        (f for f in args.dir.rglob("*.txt") if top.instance_key(f) is not None), key=lambda f: top.instance_key(f)
    )
    totals = total_budgets(files)  # from every file: a two-vehicle file gives its set and letter's T
    if args.sets is not None:
        files = [f for f in files if top.instance_key(f)[0] in args.sets]
    if args.instances is not None:
        files = [f for f in files if f.name in args.instances]
    if not files:
        ap.error(f"{args.dir}: no Chao instance files")
    reference = top.read_reference(args.reference)
    t0 = time.process_time()
    count = {"truncated": 0, "rounded up": 0, "above": 0, "below, rounded up": 0}
    verdicts = {"closes": 0, "over": 0, "short": 0}
    print(f"{'instance':<14}{'tmax':>7}{'T/m':>9}{'ref':>6}{'score':>7}{'at T/m':>8}  verdict")
    for f in files:
        s, m, letter = top.instance_key(f)
        scen, w = top.load(f)
        tmax, total = float(scen.budgets[0]), totals.get((s, letter))
        if total is None or abs(tmax - total / m) < 1e-9 or f.name not in reference:
            continue
        truncated = tmax < total / m
        count["truncated" if truncated else "rounded up"] += 1
        ref = reference[f.name]
        got = best_score(scen, w, args.cpu_time_limit, args.seed)
        count["above"] += got > ref
        again = verdict = ""
        if got < ref and truncated:
            exact = best_score(scen.with_fleet(budgets=total / m), w, args.cpu_time_limit, args.seed)
            verdict = "closes" if exact == ref else "over" if exact > ref else "short"
            verdicts[verdict] += 1
            again = f"{exact:g}"
        elif got < ref:
            count["below, rounded up"] += 1
            verdict = "(rounded up)"
        print(f"{f.name:<14}{tmax:>7g}{total / m:>9.4f}{ref:>6g}{got:>7g}{again:>8}  {verdict}", flush=True)
    print(
        f"{count['truncated']} files with a truncated budget, {count['rounded up']} rounded up; "
        f"{count['above']} above the reference; below it: {sum(verdicts.values())} truncated, solved again "
        f"with T/m ("
        + ", ".join(f"{n} {v}" for v, n in verdicts.items())
        + f"), {count['below, rounded up']} rounded up; {time.process_time() - t0:.0f} CPU s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
