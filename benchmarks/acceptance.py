"""Why the first answers are hard: is the default learner's belief calibrated, and what limits T_curr after k?

Runs the experiment's design users (the same ``trial_user`` streams as ``tourpref experiment --seed S``) through
the default learner and prints, per answer k:

* ``P(acc) pred`` the learner's predicted probability that the user takes the proposed tours (the mean Boltzmann
  acceptance over its posterior samples) next to ``taken``, the share actually taken: a calibrated belief gives
  equal columns;
* ``E[g] pred`` the predicted gain of the proposal over T_curr next to ``g true`` (reward under ``w*`` divided by
  the T* reward);
* ``E[dT] pred`` the change of T_curr the learner expects from the answer (``E[g P(accept)]`` over its belief,
  the expected-improvement part of its score) next to ``dT true``, the change that happened (ratio units);
* ``T_curr`` the reward ratio of T_curr after the answer, and, after answer k, ``mean plan`` the ratio of the
  tours planned for the learner's posterior mean (ILS-30, and ILS-300 as T* is): what the learner believes is
  best, given what it knows.

With ``--variant`` a default-learner option is changed (``KEY=JSON``, as ``tourpref experiment
--default-option``), so the same users can be compared with and without it.

    .venv/bin/python -m benchmarks.acceptance --synthetic 20 --trials 8 --answers 5
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from core import planning
from core.experiments.runner import parse_default_option, run
from core.experiments.trial import TrialSpec, answer_steps, learner_options, start_session, trial_user
from core.features import features
from core.learning import bayes
from core.users import accept_probability

from ._design import add_design_arguments, design_specs

COLUMNS = ("pacc", "taken", "eg", "g", "edt", "dt", "curr", "mean30", "mean300")


def one_user(spec: TrialSpec, threads: int | None = None) -> dict[str, list[float]]:
    sc, w_star, (s_learn, s_user, _) = trial_user(spec)
    r_star = planning.solve(sc, w_star, solver="default", seed=0).reward
    ratio = lambda phi: float(phi @ w_star) / r_star  # noqa: E731
    out: dict[str, list[float]] = {c: [] for c in COLUMNS}
    opts = learner_options(spec.default_options)
    before_answer, user = start_session(spec, sc, w_star, s_learn, s_user, "default")
    for step in answer_steps(sc, before_answer, user, spec.answers, opts, threads):
        if step.converged:
            break
        q = step.query
        # The belief the proposal was scored on, drawn with another seed (same posterior, other particles).
        samples, betas = bayes.posterior_samples(sc, before_answer.polytope().cuts, 99, opts)
        gain = samples @ (q.phi_new - q.phi_current)
        after = bayes.posterior_samples(sc, step.state.polytope().cuts, 98, opts)[0].mean(axis=0)
        out["pacc"].append(float(accept_probability(gain, betas).mean()))
        out["taken"].append(float(step.choice))
        out["eg"].append(float(gain.mean()) / r_star)
        before, now = ratio(q.phi_current), ratio(features(sc, step.state.tours()))
        out["g"].append(ratio(q.phi_new) - before)
        out["edt"].append(bayes.expected_improvement(gain, betas) / r_star)
        out["dt"].append(now - before)
        out["curr"].append(now)
        for col, its in (("mean30", 30), ("mean300", 300)):
            out[col].append(ratio(planning.solve(sc, after, solver="ils", seed=0, iterations=its).features(sc)))
        before_answer = step.state
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_design_arguments(ap, answers=5, seed=1)
    ap.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="KEY=JSON",
        type=parse_default_option,
        help="a default-learner option to change (repeatable)",
    )
    args = ap.parse_args()
    options = {key: json.loads(value) for key, value in args.variant}
    specs = design_specs(args, solver="local", default_options=tuple(args.variant))
    t0 = time.perf_counter()
    res = run(specs, workers=args.workers, trial=one_user)
    n = len(res)
    print(
        f"{n} users, default learner{' with ' + json.dumps(options) if options else ''}; "
        f"means over users (± 95% half-interval, normal)"
    )
    print(
        f"{'k':>3}{'P(acc) pred':>13}{'taken':>8}{'E[g] pred':>11}{'g true':>9}{'E[dT] pred':>12}{'dT true':>9}"
        f"{'T_curr':>15}{'mean plan ILS-30':>19}{'ILS-300':>9}"
    )
    for k in range(args.answers):
        col = {c: np.array([r[c][k] for r in res if len(r[c]) > k]) for c in COLUMNS}
        half = 1.96 * col["curr"].std(ddof=1) / math.sqrt(len(col["curr"])) if len(col["curr"]) > 1 else float("nan")
        print(
            f"{k + 1:>3}{col['pacc'].mean():>13.3f}{col['taken'].mean():>8.3f}{col['eg'].mean():>11.3f}"
            f"{col['g'].mean():>9.3f}{col['edt'].mean():>12.4f}{col['dt'].mean():>9.4f}"
            f"{col['curr'].mean():>9.3f} ±{half:.3f}{col['mean30'].mean():>19.3f}"
            f"{col['mean300'].mean():>9.3f}"
        )
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
