"""Which weights to show and export: how good are the tours planned for a session's weight estimate?

A scientist's learned weights leave the app (``/admin/export``, ``weights.json``) to plan the fleet. For simulated
users of the experiment design answering the ``default`` learner's questions, this prints after k answers the
reward ratio (against ``T*``, the best of four ILS-300 seeds) of ``T_curr`` and of the ILS-300 tours planned for
three estimates: the Chebyshev centre of the consistent polytope (the paper's methods' estimate, a point
inside the polytope), the mean of 300 uniform samples of it (the other such point), and the default learner's
posterior mean (what ``learning.estimate`` returns for it), with the cosine of each estimate to ``w*``.

    .venv/bin/python -m benchmarks.estimates --trials 4 --workers 2
    .venv/bin/python -m benchmarks.estimates --synthetic 20 --trials 4 --workers 2
"""

from __future__ import annotations

import argparse

import numpy as np

from core import learning, planning
from core.experiments.runner import run
from core.experiments.trial import TrialSpec, answer_steps, start_session, strongest_plan, trial_user
from core.features import features

from ._design import add_design_arguments, design_specs

KS = (2, 5, 10, 20)
COLUMNS = ("T_curr", "centre", "uniform mean", "posterior mean")


def _trial(spec: TrialSpec, threads: int | None = None) -> dict[str, float]:
    sc, w_star, (s_learn, s_user, _) = trial_user(spec)
    r_star = strongest_plan(spec, sc, w_star).reward
    ratio = lambda tours: float(features(sc, tours) @ w_star) / r_star  # noqa: E731
    cosine = lambda w: float(w @ w_star / np.linalg.norm(w) / np.linalg.norm(w_star))  # noqa: E731
    ks = _ks(spec.answers)
    state, user = start_session(spec, sc, w_star, s_learn, s_user, "default")
    out: dict[str, float] = {}
    for step in answer_steps(sc, state, user, spec.answers, threads=threads):
        if step.converged:
            break  # never seen for default; the rows after it stay missing (NaN means)
        if step.k not in ks:
            continue
        k, state = step.k, step.state
        poly = state.polytope().consistent()
        centre = poly.chebyshev_centre()[0]
        uniform = poly.sample(300, np.random.default_rng([k, 12])).mean(axis=0)
        posterior = learning.estimate(sc, state)
        out[f"T_curr{k}"] = ratio(state.tours())
        for name, w in (("centre", centre), ("uniform mean", uniform), ("posterior mean", posterior)):
            out[f"{name}{k}"] = ratio(planning.solve(sc, w, "default").tours)
            out[f"cos {name}{k}"] = cosine(w)
    return out


def _ks(answers: int) -> tuple[int, ...]:
    """The answer counts with an estimate row: those of :data:`KS` within ``answers``, else ``answers``."""
    return tuple(k for k in KS if k <= answers) or (answers,)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_design_arguments(ap, answers=max(KS), seed=0)
    args = ap.parse_args()
    ks = _ks(args.answers)
    res = run(design_specs(args, solver=learning.QUERY_SOLVER), workers=args.workers, trial=_trial)
    half = lambda v: 1.96 * np.nanstd(v, ddof=1) / np.sqrt(np.sum(~np.isnan(v)))  # noqa: E731
    print(f"{len(res)} users; ratio of the tours (ILS-300) planned for each estimate, mean +- 95 %; cosine to w*")
    print(f"{'k':>3}" + "".join(f"{c:>18}" for c in COLUMNS) + "".join(f"{'cos ' + c:>20}" for c in COLUMNS[1:]))
    for k in ks:

        def col(key: str, k: int = k) -> np.ndarray:  # k bound as a default: this step's column, not the last one
            return np.array([r.get(f"{key}{k}", np.nan) for r in res])

        cells = "".join(f"{np.nanmean(col(c)):>11.3f} ±{half(col(c)):.3f}" for c in COLUMNS)
        cells += "".join(f"{np.nanmean(col('cos ' + c)):>20.3f}" for c in COLUMNS[1:])
        print(f"{k:>3}{cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
