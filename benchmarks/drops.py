"""How much of a learner's ratio is lost to noisy answers: the user taking a worse ``T_new``.

The reward ratio after k answers counts ``T_curr``, the tours the user holds. A Boltzmann user sometimes prefers
a worse proposal, and ``T_curr`` drops. For every run folder and method this prints, from ``results.csv`` alone,
the mean ratio of ``T_curr`` after k answers, the mean of the best ratio held up to k (``best held``: what a
user who never took a worse option would hold at most, on the same path), the mean number of drops per trial
up to k and the share of trials with at least one drop.

    .venv/bin/python -m benchmarks.drops /tmp/runs/gbr_f2 /tmp/runs/syn_f2 --methods default,random-uniform
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from core.experiments.report import read_csv
from core.learning.baselines import BASELINES

#: A ratio change below this is round-off, not a drop.
TOL = 1e-9


def trajectories(rows: list[dict]) -> dict[str, np.ndarray]:
    """Per method: the ratio after 0..K answers, one row per trial (sorted by user type and trial)."""
    by: dict[str, dict[tuple, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        by[r["method"]][(r["user_type"], r["trial"])][r["answers"]] = r["ratio"]
    out = {}
    for method, trials in by.items():
        ks = sorted(next(iter(trials.values())))
        out[method] = np.array([[trials[t][k] for k in ks] for t in sorted(trials)])
    return out


def summary(ratios: np.ndarray, k: int) -> tuple[float, float, float, float]:
    """For trajectories ``ratios`` (trials x answers 0..K) at ``k``: mean T_curr ratio, mean best ratio held up
    to k, mean drops per trial up to k, share of trials with at least one drop."""
    head = ratios[:, : k + 1]
    drops = (np.diff(head, axis=1) < -TOL).sum(axis=1)
    return float(head[:, -1].mean()), float(head.max(axis=1).mean()), float(drops.mean()), float((drops > 0).mean())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="experiment --out folders")
    ap.add_argument("--methods", default="default", help="comma list of learners (default: default)")
    ap.add_argument("--at", default="5,20", help="answer counts to report (default 5,20)")
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    if not methods or any(m in BASELINES for m in methods):
        ap.error("--methods: name learners; the richer-input baselines are fixed plans, they have no answers to drop")
    try:
        ats = [int(k) for k in args.at.split(",")]
    except ValueError:
        ap.error(f"--at: not a comma list of answer counts: {args.at!r}")
    lines = [
        f"{'run':<28}{'method':<16}{'k':>4}{'T_curr':>9}{'best held':>11}{'drops/trial':>13}{'trials w/ drop':>16}"
    ]
    for run in args.runs:
        try:
            traj = trajectories(read_csv(run / "results.csv"))
        except (OSError, ValueError) as exc:
            ap.error(f"{run}: {exc}")
        for m in methods:
            if m not in traj:
                ap.error(f"{run}: no rows for method {m!r} (has {', '.join(sorted(traj))})")
            for k in ats:
                if not 0 <= k < traj[m].shape[1]:
                    ap.error(f"--at {k}: {run} has answers 0..{traj[m].shape[1] - 1}")
                cur, held, drops, share = summary(traj[m], k)
                lines.append(f"{str(run):<28}{m:<16}{k:>4}{cur:>9.3f}{held:>11.3f}{drops:>13.2f}{share:>16.2f}")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
