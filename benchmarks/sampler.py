"""How uniform are the hit-and-run draws of ``Polytope.sample``, and what does a draw cost?

For a sampler setting (chains, burn-in, thinning) this prints, on the plain simplex of dimension ``--dim``:
the lag-1 autocorrelation of consecutive draws (mean over coordinates) and the ratio of the exact Dirichlet(1)
per-coordinate variance to the sampled one (1 is right), next to the same figures for independent Dirichlet
draws; on a simplex of dimension 4 with three cuts: the largest difference of a coordinate's mean and standard
deviation from rejection sampling; and the wall time per draw of 300 draws with 8 cuts in ``--dim``.

    .venv/bin/python -m benchmarks.sampler
    .venv/bin/python -m benchmarks.sampler --chains 1 --burn 255 --thin 2     # the first sampler's setting
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from core.arguments import positive_int
from core.learning.polytope import CHAINS, Polytope


def lag1(draws: np.ndarray) -> float:
    """Mean over coordinates of the correlation between consecutive rows."""
    x = draws - draws.mean(axis=0)
    return float(np.mean((x[1:] * x[:-1]).sum(axis=0) / (x * x).sum(axis=0)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=positive_int, default=51, help="dimension of the plain simplex (default 51)")
    ap.add_argument("--draws", type=positive_int, default=300, help="draws per call (default 300, as information gain)")
    ap.add_argument(
        "--calls", type=positive_int, default=10, help="calls the plain-simplex figures average (default 10)"
    )
    ap.add_argument("--chains", type=positive_int, default=CHAINS)
    ap.add_argument("--burn", type=int, default=None, help="burn-in steps per chain (default dim^2)")
    ap.add_argument("--thin", type=positive_int, default=None, help="steps between draws (default dim)")
    args = ap.parse_args()
    D, n = args.dim, args.draws
    kw = dict(chains=args.chains, burn=args.burn, thin=args.thin)
    rng = np.random.default_rng(0)
    exact_var = (D - 1) / (D * D * (D + 1))
    figures = {"hit-and-run": [], "Dirichlet": []}
    for _ in range(args.calls):
        for name, draws in (
            ("hit-and-run", Polytope(D).sample(n, rng, **kw)),
            ("Dirichlet", rng.dirichlet(np.ones(D), size=n)),
        ):
            figures[name].append((lag1(draws), exact_var / draws.var(axis=0).mean()))
    (h_lag, h_var), (d_lag, d_var) = (np.mean(figures[k], axis=0) for k in ("hit-and-run", "Dirichlet"))
    print(f"plain {D}-simplex, {args.calls} calls of {n} draws (means over calls):")
    print(f"  lag-1 autocorrelation {h_lag:.3f} (independent Dirichlet draws {d_lag:.3f})")
    print(f"  exact / sampled per-coordinate variance {h_var:.2f} (Dirichlet draws {d_var:.2f})")
    cuts = np.array([[1.0, -1.0, 0.0, 0.0], [0.0, 1.0, -0.5, -0.2], [-0.3, 0.0, 1.0, -1.0]])
    small = Polytope(4, cuts).sample(10 * n, rng, **kw)
    prop = rng.dirichlet(np.ones(4), size=4000 * n)
    accepted = prop[np.all(prop @ cuts.T >= 0, axis=1)]
    print(
        f"4-simplex with 3 cuts ({len(accepted)} rejection draws): largest |mean difference| "
        f"{np.abs(small.mean(axis=0) - accepted.mean(axis=0)).max():.4f}, largest |std difference| "
        f"{np.abs(small.std(axis=0) - accepted.std(axis=0)).max():.4f} "
        f"(coordinate std ~{accepted.std(axis=0).mean():.3f})"
    )
    g = np.random.default_rng(1).normal(size=(8, D))
    poly = Polytope(D, g - g.mean(axis=1, keepdims=True) + 0.05)  # eight cuts the centre of the simplex satisfies
    poly.sample(10, rng, **kw)  # compiled before timing
    t0 = time.perf_counter()
    reps = 5
    for _ in range(reps):
        poly.sample(300, rng, **kw)
    per = (time.perf_counter() - t0) / (reps * 300)
    print(f"300 draws with 8 cuts in dimension {D}: {1e6 * per:.1f} us per draw, {300e3 * per:.1f} ms per call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
