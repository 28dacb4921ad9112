"""How far could a learner get after k answers? Question trees of a clairvoyant learner, on the experiments' users.

Every learner of the experiments asks "T_curr or T_new?" and keeps the preferred tours as T_curr. For a given
scenario a learner (its seed fixed) is a binary tree of questions: after k answers it has asked at most
``2^k - 1`` different proposals, and T_curr is one of them or the start tours T0 (the w = 1 plan). This
benchmark builds such trees for a learner that knows more than any real one, on the experiment's own user
design (the 8 user types in equal shares), and reports their mean reward ratio after k answers:

* users are drawn in two halves; the candidate tours (the pool) are T0 and the ``T*`` of every user of the
  first half (the experiments' strongest solver, ILS-300): perfect plans for plausible people;
* **best set of 2^k tours**: the mean over the held-out half of the best tour in a set of 2^k pool tours
  (greedy facility location on the first half, starting from {T0}). Any learner's T_curr after k answers lies
  in its tree's 2^k tours, so a set's value bounds every tree built from it; greedy selection and a finite
  pool can miss better sets, so this is an estimate of that bound, not a proof;
* **tree**: the questions of a clairvoyant learner that knows the user *population* exactly (the first half,
  with their rewards for every pool tour), but not which person it is asking. At each node its belief is
  exact: the users who can have reached it, weighted by the probability of the answers so far. The tours
  planned (ILS-300) for their mean weights, the Bayes plan, join the pool, and the question is the pool tour
  with the largest expected improvement; "two-step" rescores the 20 best by the best next question after
  either answer. Deterministic users take the better option; Boltzmann users (beta = 20) are
  routed through the tree with the probability of each answer, so the figures are exact expectations;
* the figures are for the held-out half: people the tree was not built on, as the learner meets them;
* with ``--learner N`` the default learner (as shipped, or changed by ``--default-option KEY=JSON``) also runs
  on the first N held-out users of every type of every instance, answered by Boltzmann users (beta = 20), and
  is paired with the tree on the same people and maps: the comparison the learner's target asks for, free of
  which random instances the experiments draw;
* with ``--population prior`` the first half is drawn from the default learner's own prior (one decay per
  region, the concentration of the region weights log-uniform) instead of the design: a clairvoyant that knows
  what that prior knows, evaluated on the same held-out design users.

The tree is a reference, not a learner: it asks the default learner's kind of question (expected improvement,
Bayes plans) with the true prior instead of the decay prior (with ``--population prior``, a finite population
of the decay prior itself), an exact posterior instead of MCMC, and hundreds
of ILS-300 plans of plausible people instead of about 20 fast ones. A target above the tree's figures asks for
more than a better-informed Bayesian can get from one question at a time.

    .venv/bin/python -m benchmarks.query_tree_bound --users 100                     # 17 GBR zones, budget 2x
    .venv/bin/python -m benchmarks.query_tree_bound --synthetic 20 --instances 6 --users 25
    .venv/bin/python -m benchmarks.query_tree_bound --synthetic 20 --instances 4 --users 25 --learner 10 \
        --population prior
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np

from core import learning, planning
from core.experiments.runner import parse_default_option, run
from core.experiments.trial import ScenarioSpec, answer_steps, learner_options
from core.features import features
from core.io.geojson import CARDWELL, GBR_17
from core.learning.bayes import BAYES_OPTIONS, BayesOptions
from core.learning.library import prior_draws
from core.users import BETA, USER_TYPES, BoltzmannUser, accept_probability, design_weights

#: Answer counts reported (the tree after k answers holds 2^k tours).
DEPTHS = (0, 1, 2, 3, 4, 5)
#: The users the trees are built for and evaluated on: deterministic, and Boltzmann with the experiments' beta.
BETAS: dict[str, float | None] = {"det": None, "noisy": BETA, "noisy2": BETA}
#: The trees reported and their lookahead (0: myopic; M: two steps over the M best proposals).
TREES: dict[str, int] = {"det": 0, "noisy": 0, "noisy2": 20}


def _user_tours(job: tuple[ScenarioSpec, int | None, np.ndarray, int], threads: int | None = None) -> np.ndarray:
    """Features of the experiment's T* for one user's weights: the best of ``seeds`` ILS-300 runs."""
    spec, scen_seed, w, seeds = job
    sc = spec.build(scen_seed)
    return planning.best_of(sc, w, "default", seeds=seeds).features(sc)


def _learner_ratios(
    job: tuple[ScenarioSpec, int | None, np.ndarray, float, int, BayesOptions], threads: int | None = None
) -> np.ndarray:
    """The default learner's (with ``options``) ratio to ``r_star`` after 0..max(DEPTHS) answers of one
    Boltzmann user (beta = 20) with weights ``w``; ``seed`` seeds both the learner and the answers."""
    spec, scen_seed, w, r_star, seed, options = job
    sc = spec.build(scen_seed)
    s_learn, s_user = np.random.SeedSequence(seed).spawn(2)
    state = learning.start(sc, "default", seed=int(s_learn.generate_state(1)[0]))
    user = BoltzmannUser(w, beta=BETA, seed=int(s_user.generate_state(1)[0]))
    out = [float(features(sc, state.tours()) @ w)]
    for step in answer_steps(sc, state, user, max(DEPTHS), options, threads):
        if not step.converged:
            state = step.state
        out.append(float(features(sc, state.tours()) @ w))
    out += out[-1:] * (len(DEPTHS) - len(out))  # a converged learner keeps its T_curr
    return np.array(out) / r_star


def greedy_cover(ratios: np.ndarray, first: int, size: int) -> list[int]:
    """Columns of ``ratios`` (users x tours) chosen greedily to maximise the mean over users of the row maximum,
    starting from column ``first``; ``size`` columns in all."""
    chosen = [first]
    best = ratios[:, first].copy()
    while len(chosen) < min(size, ratios.shape[1]):
        value = np.maximum(best[:, None], ratios).mean(axis=0)
        value[chosen] = -np.inf
        c = int(np.argmax(value))
        chosen.append(c)
        best = np.maximum(best, ratios[:, c])
    return chosen


def question_tree(
    W: np.ndarray,
    r_star: np.ndarray,
    pool: np.ndarray,
    depth: int,
    beta: float | None,
    lookahead: int = 0,
    plan: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[list[int], np.ndarray]:
    """A clairvoyant learner's question tree: it knows the users as a population (rows of ``W``, their weights,
    and ``r_star``, their T* rewards) but not which one it is asking. At every node (T_curr = pool row ``c``;
    each user reaches it with probability ``mass``) it proposes the pool tour with the best expected
    improvement of the ratio over the users there, ``sum_u mass_u P_u(take t) (ratio_u(t) - ratio_u(c))``; a
    user takes ``t`` if its reward is larger (``beta=None``, ties keep T_curr) or with the Boltzmann
    probability. With ``plan`` (weights -> features), the tours planned for the mean weights of the users at
    the node (the Bayes plan of its exact posterior) join the pool first. With ``lookahead=M`` the ``M`` best
    proposals are rescored by adding the best expected improvement of the next question after either answer.

    Returns the proposals, as rows of the returned pool (``pool`` plus the planned tours), in breadth-first
    (heap) order: node i's children are 2i + 1 (kept) and 2i + 2 (taken)."""
    pool = np.array(pool, dtype=float)
    reward = W @ pool.T
    proposals = []
    level = [(0, np.ones(len(W)))]  # (T_curr row, probability of reaching the node) per node

    def gains(c: int, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        diff = reward - reward[:, [c]]
        p = _take(diff, beta)
        g = (mass[:, None] * p * diff / r_star[:, None]).sum(axis=0)
        g[c] = -np.inf
        return g, p

    for _ in range(depth):
        nxt = []
        for c, mass in level:
            if plan is not None and mass.sum() > 0:
                phi = plan(mass @ W / mass.sum())
                if not np.any(np.all(np.isclose(pool, phi, rtol=0, atol=1e-9), axis=1)):
                    pool = np.vstack([pool, phi])
                    reward = np.hstack([reward, (W @ phi)[:, None]])
            g, p = gains(c, mass)
            t = int(np.argmax(g))
            if lookahead:
                best = -np.inf
                for cand in np.argsort(-g)[:lookahead]:
                    kept = mass * (1 - p[:, cand])
                    after_kept = float((kept[:, None] * p * (reward - reward[:, [c]]) / r_star[:, None]).sum(0).max())
                    total = g[cand] + after_kept + gains(int(cand), mass * p[:, cand])[0].max()
                    if total > best:
                        best, t = total, int(cand)
            proposals.append(t)
            nxt += [(c, mass * (1 - p[:, t])), (t, mass * p[:, t])]
        level = nxt
    return proposals, pool


def _take(diff: np.ndarray, beta: float | None) -> np.ndarray:
    """P(a user takes a proposal whose reward exceeds T_curr's by ``diff``): the learner's own Boltzmann formula,
    or the deterministic user's strict preference (ties keep T_curr)."""
    if beta is None:
        return (diff > 0).astype(float)
    return accept_probability(diff, beta)


def tree_value(
    proposals: list[int], W: np.ndarray, r_star: np.ndarray, pool: np.ndarray, beta: float | None, depth: int
) -> np.ndarray:
    """Each user's expected ratio of T_curr after ``depth`` answers, routed through the tree (exact over the
    Boltzmann answers: every path weighted by its probability)."""
    reward = W @ np.asarray(pool).T
    level = [(0, np.ones(len(W)))]
    it = iter(proposals)
    for _ in range(depth):
        nxt = []
        for c, mass in level:
            t = next(it)
            p = _take(reward[:, t] - reward[:, c], beta)
            nxt += [(c, mass * (1 - p)), (t, mass * p)]
        level = nxt
    return sum(mass * reward[:, c] for c, mass in level) / r_star


def instance(
    spec: ScenarioSpec,
    scen_seed: int | None,
    users: int,
    seed: int,
    workers: int,
    instance_index: int,
    tstar_seeds: int = 1,
    learner: int = 0,
    population: str = "design",
    options: BayesOptions = BAYES_OPTIONS,
) -> dict[str, np.ndarray]:
    """Per depth k and column of the table, the held-out users' ratios for one scenario."""
    sc = spec.build(scen_seed)
    ws = []
    for t_index, ut in enumerate(USER_TYPES.values()):
        for i in range(2 * users):
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(instance_index, t_index, i)))
            ws.append(design_weights(sc, ut.sigma, ut.p, rng))
    W = np.array(ws)
    # First half of every type selects, second half evaluates.
    idx = np.arange(len(W)).reshape(len(USER_TYPES), 2 * users)
    sel, ev = idx[:, :users].ravel(), idx[:, users:].ravel()
    if population == "prior":
        # as many people drawn from the default learner's own prior select instead (they share nothing with the
        # design's generator but the map): what a clairvoyant gets from the knowledge that prior holds
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(instance_index, len(USER_TYPES))))
        W_sel = prior_draws(sc, len(sel), rng)
        need = np.vstack([W_sel, W[ev]])
        rows_sel, rows_ev = np.arange(len(sel)), np.arange(len(sel), len(need))
    else:
        W_sel, need, rows_sel, rows_ev = W[sel], W, sel, ev
    jobs = [(spec, scen_seed, w, tstar_seeds) for w in need]
    phis = np.array(run(jobs, workers=workers, trial=_user_tours, progress=False))
    r_need = np.einsum("ij,ij->i", need, phis)
    phis_sel, r_sel = phis[rows_sel], r_need[rows_sel]
    r_star = np.full(len(W), np.nan)  # the held-out design users' T* rewards (the others are not needed)
    r_star[ev] = r_need[rows_ev]
    t0 = learning.start(sc).tours()  # every learner's first T_curr
    pool = np.vstack([features(sc, t0)[None], phis_sel])  # row 0 is T0
    order = greedy_cover((W_sel @ pool.T) / r_sel[:, None], 0, 2 ** max(DEPTHS))
    ev_ratios = (W[ev] @ pool.T) / r_star[ev, None]
    plan = lambda w: planning.best_of(sc, w, "default", seeds=tstar_seeds).features(sc)  # noqa: E731  (as T*)
    out: dict[str, np.ndarray] = {}
    trees = {
        name: question_tree(W_sel, r_sel, pool, max(DEPTHS), BETAS[name], look, plan) for name, look in TREES.items()
    }
    for k in DEPTHS:
        out[f"set{k}"] = ev_ratios[:, order[: 2**k]].max(axis=1)
        for name, (props, tree_pool) in trees.items():
            out[f"{name}{k}"] = tree_value(props, W[ev], r_star[ev], tree_pool, BETAS[name], k)
    if learner:
        # the first `learner` held-out users of every type, each with its own seed stream
        met = idx[:, users : users + min(learner, users)].ravel()
        jobs = [
            (spec, scen_seed, W[u], float(r_star[u]), seed * 1_000_003 + instance_index * 10_007 + int(u), options)
            for u in met
        ]
        ratios = np.array(run(jobs, workers=workers, trial=_learner_ratios, progress=False))
        mine = np.isin(ev, met)
        for i, k in enumerate(DEPTHS):
            out[f"learner{k}"] = ratios[:, i]
            out[f"metnoisy{k}"] = out[f"noisy{k}"][mine]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", type=int, default=None, metavar="N", help="N random regions (default: 17 GBR zones)")
    ap.add_argument("--robots", type=int, default=None, help="default: 2 (GBR), 4 (synthetic), as the experiments")
    ap.add_argument("--budget-factor", type=float, default=2.0)
    ap.add_argument("--instances", type=int, default=1, help="synthetic scenarios, each with its own users")
    ap.add_argument("--users", type=int, default=50, help="users per type in each half (default 50)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--population",
        choices=("design", "prior"),
        default="design",
        help="who the tree is built for: users of the experiment's design (default), or draws from the default "
        "learner's prior (one decay per region, inferred concentration); the held-out users are the design's",
    )
    ap.add_argument(
        "--learner",
        type=int,
        default=0,
        metavar="N",
        help="also run the default learner on the first N held-out users of every type (paired with the tree)",
    )
    ap.add_argument(
        "--default-option",
        metavar="KEY=JSON",
        type=parse_default_option,
        action="append",
        default=[],
        help="with --learner: override one knob of the default learner, as tourpref experiment's; repeatable",
    )
    ap.add_argument(
        "--tstar-seeds",
        type=int,
        default=1,
        help="T* (every user's, and the Bayes plans) as the best of this many ILS-300 seeds, as the "
        "experiment's --tstar-seeds (default 1, the documented figures)",
    )
    args = ap.parse_args()
    if args.learner < 0:
        ap.error(f"--learner must be 0 or more, got {args.learner}")
    if args.default_option and not args.learner:
        ap.error("--default-option changes the learner of --learner N: give --learner too")
    try:
        options = learner_options(args.default_option)
    except ValueError as exc:
        ap.error(str(exc))
    for name in ("instances", "users", "workers", "tstar_seeds"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.budget_factor <= 0:
        ap.error(f"--budget-factor must be positive, got {args.budget_factor}")
    if args.synthetic is None and args.instances != 1:
        ap.error("--instances is for --synthetic scenarios (the GBR zones are one scenario)")
    robots = args.robots or (2 if args.synthetic is None else 4)
    spec = ScenarioSpec(
        None if args.synthetic else str(GBR_17),
        None if args.synthetic else CARDWELL,
        args.synthetic,
        robots,
        args.budget_factor,
        0,
    )
    t_start = time.perf_counter()
    parts = []
    for j in range(args.instances):
        scen_seed = None
        if args.synthetic is not None:  # a new random instance per j, like the experiment's trials
            scen_seed = int(np.random.SeedSequence(args.seed, spawn_key=(j,)).generate_state(1)[0])
        parts.append(
            instance(
                spec,
                scen_seed,
                args.users,
                args.seed,
                args.workers,
                j,
                tstar_seeds=args.tstar_seeds,
                learner=args.learner,
                population=args.population,
                options=options,
            )
        )
    res = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    what = f"{args.synthetic} random regions x {args.instances} instances" if args.synthetic else "17 GBR zones"
    n_half = len(res["set0"])
    print(
        f"{what}, {robots} robots, budget {args.budget_factor:g}x; {n_half} users select ({args.population}), "
        f"{n_half} held out; "
        f"T* best of {args.tstar_seeds} ILS-300 seed(s); {time.perf_counter() - t_start:.0f} s"
    )
    r0 = float(res["set0"].mean())
    cols = (
        ("set", "best set of 2^k tours"),
        ("det", "tree, deterministic users"),
        ("noisy", "tree, Boltzmann users"),
        ("noisy2", "two-step tree, Boltzmann users"),
    )
    print("| answers k | " + " | ".join(f"{title} (closed)" for _, title in cols) + " |")
    print("|---|" + "---|" * len(cols))
    for k in DEPTHS:
        cells = []
        for key, _ in cols:
            b = res[f"{key}{k}"]
            ci = 1.96 * b.std(ddof=1) / math.sqrt(len(b))
            cells.append(f"{b.mean():.3f} ± {ci:.3f} ({(b.mean() - r0) / (1 - r0):.2f})")
        print(f"| {k} | " + " | ".join(cells) + " |")
    if args.learner:
        n = len(res["learner0"])
        what = ", ".join(f"{k}={v}" for k, v in args.default_option) or "as shipped"
        print(f"\nthe default learner ({what}) on {n} of the held-out users,", end=" ")
        print("against the Boltzmann tree on the same users:")
        print("| answers k | tree | default | tree - default (paired) |")
        print("|---|---|---|---|")
        for k in DEPTHS:
            t, d = res[f"metnoisy{k}"], res[f"learner{k}"]
            diff = t - d
            ci = 1.96 * diff.std(ddof=1) / math.sqrt(n) if n > 1 else float("nan")
            print(f"| {k} | {t.mean():.3f} | {d.mean():.3f} | {diff.mean():+.3f} ± {ci:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
