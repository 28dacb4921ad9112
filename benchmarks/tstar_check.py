"""How much the reward ratios of an experiment run depend on the T* solver's seed.

``tourpref experiment`` computes ``T* = GTOP(w*)`` once per trial with the ``--tstar-solver`` (the iterated
local search), the best of ``--tstar-seeds`` S runs (seeds 0..S-1; runs made before that option: S = 1). A ratio
above 1 means that solve was weak for that ``w*``. This rebuilds every trial's ``w*`` from the run's seed
(``core.experiments.trial.trial_user``), checks that seeds 0..S-1 reproduce the stored T* reward, solves with seeds up
to K-1, and prints every method's mean ratio against the stored T* and against the best of the K seeds.

    .venv/bin/python -m benchmarks.tstar_check /tmp/runs/gbr_f2 --seeds 4 --workers 2
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from core import planning
from core.experiments.report import read_csv
from core.experiments.trial import ScenarioSpec, TrialSpec, trial_user
from core.io.geojson import CARDWELL, GBR_17
from core.users import USER_TYPES

KS = (0, 2, 5, 10, 20)


def _spec(run: dict, user_type: str, trial: int) -> TrialSpec:
    name = run["scenario"]
    synthetic = int(name.split("-")[1].split()[0]) if name.startswith("synthetic-") else None
    scen = ScenarioSpec(None if synthetic else str(GBR_17), None if synthetic else CARDWELL, synthetic,
                        run["robots"], run["budget_factor"], 0)
    return TrialSpec(scen, user_type, list(USER_TYPES).index(user_type), trial, run["seed"], (), 0,
                     run["solver"], run["tstar_solver"])


def _tstar_rewards(job: tuple[TrialSpec, int]) -> list[float]:
    spec, seeds = job
    sc, w_star, _ = trial_user(spec)
    return [planning.solve(sc, w_star, spec.tstar_solver, seed=s).reward for s in range(seeds)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="an experiment --out folder (results.csv, summary.json)")
    ap.add_argument("--seeds", type=int, default=4, help="T* solves per trial, seeds 0..K-1 (default 4)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    try:
        run = json.loads((args.run / "summary.json").read_text())["run"]
        rows = read_csv(args.run / "results.csv")
    except (OSError, KeyError, ValueError) as exc:
        ap.error(f"{args.run}: not an experiment output folder ({exc})")
    used = int(run.get("tstar_seeds", 1))
    if args.seeds <= used:
        ap.error(f"--seeds must exceed the {used} seed(s) the run's T* already used")
    if not run["scenario"].startswith("synthetic-") and not GBR_17.is_file():
        ap.error(f"the 17-zone GBR data is absent ({GBR_17})")
    trials = sorted({(r["user_type"], r["trial"]) for r in rows})
    stored = {(r["user_type"], r["trial"]): r["tstar_reward"] for r in rows}
    with ProcessPoolExecutor(args.workers) as pool:
        solved = dict(zip(trials, pool.map(_tstar_rewards, [(_spec(run, t, i), args.seeds) for t, i in trials])))
    worst = max(abs(max(solved[k][:used]) - stored[k]) / stored[k] for k in trials)
    if worst > 1e-9:
        raise SystemExit(f"seeds 0..{used - 1} do not reproduce the stored T* (relative difference {worst:.2e})")
    best = {k: max(v) for k, v in solved.items()}
    gain = np.array([best[k] / stored[k] for k in trials])
    print(f"{args.run}: {len(trials)} trials; best of {args.seeds} T* seeds beats the stored T* ({used} seed(s)) in "
          f"{int((gain > 1 + 1e-9).sum())} (median gain {np.median(gain[gain > 1 + 1e-9]) - 1 if (gain > 1 + 1e-9).any() else 0:.3f}, "
          f"max {gain.max() - 1:.3f})")
    ks = [k for k in KS if k <= run["answers"]]
    by = defaultdict(list)
    for r in rows:
        key = (r["user_type"], r["trial"])
        by[(r["method"], r["answers"])].append((r["ratio"], r["reward"] / best[key]))
    print(f"{'method':<18}" + "".join(f"{'k=' + str(k) + ' stored/best':>22}" for k in ks) + f"{'>1 at k=' + str(ks[-1]):>12}")
    for m in dict.fromkeys(r["method"] for r in rows):
        cells = ""
        for k in ks:
            a = np.array(by[(m, k)])
            cells += f"{a[:, 0].mean():>14.3f} / {a[:, 1].mean():.3f}"
        last = np.array(by[(m, ks[-1])])[:, 1]
        cells += f"{(last > 1 + 1e-9).mean():>12.2f}"
        print(f"{m:<18}{cells}")
    r0 = np.mean([b for _, b in by[("default", 0)]])
    if r0 < 1:
        for k in sorted({min(5, ks[-1]), ks[-1]}):
            mk = np.mean([b for _, b in by[("default", k)]])
            print(f"default: share of the initial shortfall closed after {k} against the best T*: {(mk - r0) / (1 - r0):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
