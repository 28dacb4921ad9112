"""How far would a learner get that knows the population? Sessions of a learner with an exact belief over
people of the same kind, on an experiment's own people, paired with the default learner.

The clairvoyant question trees of :mod:`benchmarks.query_tree_bound` stop at 5 answers (a tree of depth k has
2^k - 1 questions). This follows one session per person instead, for as many answers as the experiment asks:

* a *population* of ``--population`` people of the same kind is drawn (its own seed stream, not the trials'),
  and each gets its ``T*`` (one run of ``--tstar-solver``): perfect plans for plausible people;
* the **population learner** knows that population and the person's beta, but not which person it asks: its
  belief is exact, each member weighted by the likelihood of the answers so far. At every question the tours
  planned for the belief's mean weights (the Bayes plan) join the pool (``T0`` and the members' ``T*``), and
  it proposes the pool tour with the largest expected improvement of the ratio over the belief, plus
  ``--info`` x the answer's mutual information with the member (bits) and ``--lookahead`` x the knowledge
  gradient over the pool's 20 best, the default learner's score with an exact belief;
* the person is the experiment's trial (the same ``w*``, ``T*`` and answer stream as ``tourpref experiment``
  with these flags), answering by the Boltzmann model; the learner of ``--methods`` (the default learner as
  shipped, or changed by ``--default-option``) runs on the same people, and the two are paired.

The population is finite: a person the population does not hold is matched to the members whose answers would
have been the same, so this is a better-informed learner to compare with, not a bound. ``--with-person`` adds
the person asked (``w*`` and its ``T*``) to the population: an exact belief that holds the truth among
``--population`` + 1 people, which tells apart what the population misses from what the answers cannot tell.

    .venv/bin/python -m benchmarks.population_learner --user-types focused --trials 80 --answers 20 --seed 1 \\
        --regions ../shared/data/gbr/green_zones.geojson --depot 146.82,-19.26 --nearest 40 --robots 4 \\
        --population 2000 --workers 1 [--info 0.1 --lookahead 2] [--with-person]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from core import learning, planning
from core.arguments import nonneg_float, positive_int
from core.experiments.runner import add_trial_arguments, run, trial_setup, trial_spec
from core.experiments.trial import TrialSpec, answer_steps, learner_options, start_session, strongest_plan, trial_user
from core.features import features
from core.scenario import Scenario
from core.users import USER_KINDS, BoltzmannUser, DeterministicUser, accept_probability, user_weights

#: Answer counts reported (those past ``--answers`` are left out).
REPORTED = (0, 1, 2, 5, 10, 20, 30, 40)
#: Candidates whose score gets the knowledge gradient (the best by expected improvement and information).
LOOKAHEAD_TOP = 20


def population(sc: Scenario, kind: str, n: int, seed: int) -> np.ndarray:
    """``n`` people of ``kind`` (weights, rows) from a stream of their own: the trials' streams are
    ``SeedSequence(seed, spawn_key=(kind index, trial))`` and their children, so a key that starts past every
    kind index is none of them."""
    key = len(USER_KINDS) + USER_KINDS.index(kind)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))
    return np.array([user_weights(sc, kind, rng) for _ in range(n)])


def mutual_information(mass: np.ndarray, p_take: np.ndarray) -> np.ndarray:
    """Bits the answer to each candidate carries about which member is asked: ``mass`` (members) is the belief,
    ``p_take[u, t]`` the probability that member ``u`` takes candidate ``t``."""
    pt = mass @ p_take
    with np.errstate(divide="ignore", invalid="ignore"):
        take = np.where(p_take > 0, p_take * np.log2(p_take / pt), 0.0)
        keep = np.where(p_take < 1, (1 - p_take) * np.log2((1 - p_take) / (1 - pt)), 0.0)
    return mass @ (take + keep)


def session(
    sc: Scenario,
    W: np.ndarray,
    phis: np.ndarray,
    user: BoltzmannUser | DeterministicUser,
    w_star: np.ndarray,
    r_star: float,
    answers: int,
    beta: float,
    info: float = 0.0,
    lookahead: float = 0.0,
    solver: str = "default",
) -> list[float]:
    """The population learner's session with ``user`` (its ``choose(phi_current, phi_new)``): ``T_curr``'s ratio
    ``R(T_curr, w*) / r_star`` after 0..``answers`` answers. ``W`` are the members' weights and ``phis`` the
    features of their ``T*``; the Bayes plans are planned with ``solver``."""
    pool = np.vstack([features(sc, learning.start(sc).tours())[None], phis])
    reward = W @ pool.T  # members x pool
    r_pop = np.maximum(np.einsum("ij,ij->i", W, phis), 1e-12)  # each member's T* reward
    log_mass = np.zeros(len(W))
    c = 0  # T_curr: a pool row
    out = [float(pool[c] @ w_star) / r_star]
    for _ in range(answers):
        mass = np.exp(log_mass - log_mass.max())
        mass /= mass.sum()
        bayes = planning.solve(sc, mass @ W, solver=solver, seed=0).features(sc)
        pool = np.vstack([pool, bayes])
        reward = np.hstack([reward, (W @ bayes)[:, None]])
        diff = reward - reward[:, [c]]
        p = accept_probability(diff, beta)
        score = (mass[:, None] * p * diff / r_pop[:, None]).sum(axis=0)
        if info:
            score += info * mutual_information(mass, p)
        score[c] = -np.inf
        t = int(np.argmax(score))
        if lookahead:
            values = reward / r_pop[:, None]
            now = float((mass @ values).max())
            top = np.argsort(-score)[:LOOKAHEAD_TOP]
            best = -np.inf
            for j in top:
                kg = 0.0
                for lik in (p[:, j], 1.0 - p[:, j]):
                    m = mass * lik
                    if m.sum() > 0:
                        kg += float((m @ values).max())
                total = float(score[j]) + lookahead * (kg - now)
                if total > best:
                    best, t = total, int(j)
        take = user.choose(pool[c], pool[t]) == 1
        log_mass += np.log(np.maximum(p[:, t] if take else 1.0 - p[:, t], 1e-300))
        if take:
            c = t
        out.append(float(pool[c] @ w_star) / r_star)
    return out


def _tstar(job: tuple[TrialSpec, np.ndarray], threads: int | None = None) -> np.ndarray:
    spec, w = job
    sc = spec.scenario.build()
    return planning.solve(sc, w, solver=spec.tstar_solver, seed=0).features(sc)


def _person(
    job: tuple[TrialSpec, np.ndarray, np.ndarray, float, float, bool],
    threads: int | None = None,
) -> tuple[list[float], list[float]]:
    """One trial's person through the population learner (whose population also holds the person with
    ``with_person``) and through the experiment's learner."""
    spec, W, phis, info, lookahead, with_person = job
    sc, w_star, (s_learn, s_user, _) = trial_user(spec)
    tstar = strongest_plan(spec, sc, w_star)
    r_star = float(tstar.reward)
    if with_person:
        W, phis = np.vstack([W, w_star]), np.vstack([phis, tstar.features(sc)])
    _, user = start_session(spec, sc, w_star, s_learn, s_user, spec.methods[0])
    pop = session(sc, W, phis, user, w_star, r_star, spec.answers, spec.beta, info, lookahead, spec.tstar_solver)
    state, user = start_session(spec, sc, w_star, s_learn, s_user, spec.methods[0])
    mine = [float(features(sc, state.tours()) @ w_star) / r_star]
    for step in answer_steps(sc, state, user, spec.answers, learner_options(spec.default_options), threads):
        if not step.converged:
            state = step.state
        mine.append(float(features(sc, state.tours()) @ w_star) / r_star)
    mine += mine[-1:] * (spec.answers + 1 - len(mine))  # a converged learner keeps its T_curr
    return pop, mine


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_trial_arguments(ap)
    ap.add_argument("--population", type=positive_int, default=2000, help="people the population learner knows")
    ap.add_argument("--info", type=nonneg_float, default=0.0, help="weight of the answer's information (bits)")
    ap.add_argument("--lookahead", type=nonneg_float, default=0.0, help="weight of the knowledge gradient")
    ap.add_argument(
        "--with-person", action="store_true", help="the population also holds the person asked (w*, its T*)"
    )
    ap.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    args = ap.parse_args(argv)
    sspec, types, methods = trial_setup(ap, args, one_learner=True)
    if sspec.synthetic is not None:
        ap.error("--synthetic draws a map per trial; the population is planned for one map: give --regions")
    if args.user != "boltzmann":
        ap.error("--user: the population learner's belief is the Boltzmann model's; give --user boltzmann")
    if args.tie_band:
        ap.error("--tie-band: the population learner reads forced choices only")
    t0 = time.perf_counter()
    sc = sspec.build()
    for kind in types:
        specs = [trial_spec(args, sspec, kind, i, methods) for i in range(args.trials)]
        W = population(sc, kind, args.population, args.seed)
        phis = np.array(run([(specs[0], w) for w in W], workers=args.workers, trial=_tstar, progress=False))
        jobs = [(s, W, phis, args.info, args.lookahead, args.with_person) for s in specs]
        res = run(jobs, workers=args.workers, trial=_person, progress=False)
        pop, mine = np.array([r[0] for r in res]), np.array([r[1] for r in res])
        print(
            f"{kind}: {args.trials} people, a population of {args.population} ({args.tstar_solver} T*)"
            f"{' and the person asked' if args.with_person else ''}, "
            f"information {args.info:g}, lookahead {args.lookahead:g}; {time.perf_counter() - t0:.0f} s"
        )
        what = ", ".join(f"{k}={v}" for k, v in args.default_option) or "as shipped"
        print(f"| answers k | population learner | {methods[0]} ({what}) | difference (paired) | below 0.9 |")
        print("|---|---|---|---|---|")
        for k in (k for k in REPORTED if k <= args.answers):
            d = pop[:, k] - mine[:, k]
            ci = 1.96 * d.std(ddof=1) / math.sqrt(len(d)) if len(d) > 1 else float("nan")
            below = f"{int((pop[:, k] < 0.9).sum())} / {int((mine[:, k] < 0.9).sum())}"
            print(f"| {k} | {pop[:, k].mean():.3f} | {mine[:, k].mean():.3f} | {d.mean():+.3f} ± {ci:.3f} | {below} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
