"""The default learner with people its prior does not describe (a robustness check in docs/diagnostics.md).

The default learner's prior is the paper's user model: each region's value follows one decay. This runs the
17-zone scenario (2 robots) with simulated Boltzmann users (beta = 20) whose hidden weights break that model,
and compares the default learner, the same learner with the uniform simplex prior and random-uniform on the
same users and answers:

* ``dense``: ``w*`` uniform on the simplex of all 51 basis functions (every region mixes all three decays);
* ``two-decays``: a user of the experiments' design (sigma = 10, uniform decay probabilities) whose region weight
  is split evenly over two different decays.

    .venv/bin/python -m benchmarks.off_model --users 16 --workers 2
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from core import learning, planning
from core.features import features
from core.io.geojson import gbr17
from core.learning import bayes
from core.users import BoltzmannUser, design_weights

VARIANTS: dict[str, tuple[str, dict]] = {
    "default": ("default", {}),
    "default, simplex prior": ("default", {"prior": "simplex"}),
    "random-uniform": ("random-uniform", {}),
}
KS = (0, 2, 5, 10, 20)


def hidden_weights(kind: str, scen, rng: np.random.Generator) -> np.ndarray:
    if kind == "dense":
        return rng.dirichlet(np.ones(scen.n_features))
    w = design_weights(scen, 10.0, (1 / 3, 1 / 3, 1 / 3), rng).reshape(scen.n_regions, -1)
    for i, row in enumerate(w):
        j = int(row.argmax())
        other = (j + 1 + rng.integers(len(row) - 1)) % len(row)
        w[i, j], w[i, other] = row[j] / 2, row[j] / 2
    return w.reshape(-1) / w.sum()


def one_user(job: tuple[str, int, int, int]) -> dict[str, list[float]]:
    kind, index, seed, answers = job
    scen = gbr17()
    w_star = hidden_weights(kind, scen, np.random.default_rng([seed, index]))
    r_star = planning.solve(scen, w_star, "default", seed=0).reward
    out = {}
    for name, (method, options) in VARIANTS.items():
        opts = bayes.DEFAULT_OPTIONS.replace(**options)
        state = learning.start(scen, method, seed=index)
        user = BoltzmannUser(w_star, seed=[seed, index, 1])
        ratios = [float(features(scen, state.tours()) @ w_star) / r_star]
        for _ in range(answers):
            q = learning.propose(scen, state, options=opts)
            if not q.converged:
                state = learning.record(scen, state, q, user.choose(q.phi_current, q.phi_new))
            ratios.append(float(features(scen, state.tours()) @ w_star) / r_star)
        out[name] = ratios
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--users", type=int, default=16, help="simulated users per kind (default 16)")
    ap.add_argument("--answers", type=int, default=20)
    ap.add_argument("--kinds", default="dense,two-decays")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    kinds = [k.strip() for k in args.kinds.split(",")]
    bad = [k for k in kinds if k not in ("dense", "two-decays")]
    if bad or args.users < 2 or args.answers < 1:
        ap.error(f"--kinds: unknown {bad}" if bad else "--users must be >= 2 and --answers >= 1")
    ks = [k for k in KS if k <= args.answers]
    t0 = time.perf_counter()
    for kind in kinds:
        jobs = [(kind, i, args.seed, args.answers) for i in range(args.users)]
        with ProcessPoolExecutor(args.workers) as pool:
            res = list(pool.map(one_user, jobs))
        print(f"\n{kind}: {args.users} users, mean reward ratio ± 95% half-interval (normal) after k answers")
        print(f"{'method':<26}" + "".join(f"{'k=' + str(k):>15}" for k in ks))
        for name in VARIANTS:
            r = np.array([x[name] for x in res])
            cells = "".join(f"{r[:, k].mean():>8.3f} ±{1.96 * r[:, k].std(ddof=1) / math.sqrt(len(r)):.3f}" for k in ks)
            print(f"{name:<26}{cells}")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
