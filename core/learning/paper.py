"""The paper's learners (Section IV, Algorithm 2; Section V-B), registered by name.

``max-regret``
    Algorithm 2: N = 10 probable regions (each cut kept with P(c) = 0.8), for each the LP
    ``w_j = argmin_{w in P_j} phi(T_curr) . w`` (Problem 5, the max-regret upper bound), ``T_j = GTOP(w_j)``,
    score ``P(P_j) (phi(T_j) - phi(T_curr)) . w_j``.
``max-regret-deterministic``
    Section IV-A: N = 1, no flips, the LP over P(Q) itself. If ``T_new`` equals ``T_curr`` it has converged
    (Proposition 1: with an exact GTOP solver T_curr is then optimal).
``random-uniform``
    ``w_new`` uniform on the simplex, ignoring the cuts.
``random-posterior``
    One probable region, ``w_new = argmin d . w`` for ``d`` uniform in ``[-1, 1]^D``.
``information-gain``
    N = 10 Random-Posterior candidates scored by the mutual information of Biyik et al. 2019 (CoRL,
    "Asking Easy Questions", Eq. 4) over M = 300 hit-and-run samples of one probable region, Boltzmann
    likelihood with beta = 20.

Inconsistent answers never make these fail: they work on probable regions (an empty one is skipped) or on
:meth:`core.learning.polytope.Polytope.consistent`, which always gives a non-empty polytope. Every learner
here estimates the weights by the Chebyshev centre of the consistent polytope.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from ..users import BETA, accept_probability
from .polytope import Polytope
from .state import P_CUT, Candidate, Context, register

#: Probable regions per max-regret query (Section V-A).
N_REGIONS = 10
#: Weight samples for information gain (Section V-B).
M_SAMPLES = 300
#: Attempts for the random generators to find a plan that differs from T_curr before reporting convergence.
RANDOM_TRIES = 10


def regret(ctx: Context) -> Callable[[np.ndarray, np.ndarray], float]:
    return lambda w, phi: float((phi - ctx.phi_current) @ w)


@register("max-regret")
def max_regret(ctx: Context, n: int = N_REGIONS, p: float = P_CUT) -> list[Candidate]:
    """Algorithm 2 with N probable regions and static P(c)."""
    ws, probs = [], []
    for poly, prob in ctx.flip_draws(n, p):
        w = poly.minimize(ctx.phi_current)
        if w is None:
            continue  # empty probable region: skipped, as in Algorithm 2
        ws.append(w)
        probs.append(prob)
    out = [
        Candidate(w, tours, phi, prob * float((phi - ctx.phi_current) @ w))
        for w, prob, (tours, phi) in zip(ws, probs, ctx.plan_many(ws), strict=True)
    ]
    if not out:  # every draw empty: fall back to the consistent polytope
        w = ctx.polytope.consistent().minimize(ctx.phi_current)
        if w is not None:
            out.append(ctx.candidate(w, regret(ctx)))
    return out


#: A cut whose regret at its own weights is below this does not remove them (Lemma 1: not a valid cut).
REGRET_TOL = 1e-9
#: Interior samples the deterministic method tries when the LP vertex gives no valid cut.
DETERMINISTIC_SAMPLES = 5


@register("max-regret-deterministic")
def max_regret_deterministic(ctx: Context) -> list[Candidate]:
    """Section IV-A: ``w_new = argmin_{w in P(Q)} phi(T_curr) . w`` (its consistent part if a noisy answer
    emptied it), ``T_new = GTOP(w_new)``.

    If ``T_new`` has no regret at ``w_new`` the cut is not valid (Lemma 1): the user keeps ``T_curr``, the cut
    does not remove ``w_new`` and the same query would repeat forever. The method then tries the midpoint of
    the vertex and the Chebyshev centre, the centre and a few uniform samples of P(Q), and reports
    convergence when ``T_curr`` has no regret at any of them.
    """
    poly = ctx.polytope.consistent()
    vertex = poly.minimize(ctx.phi_current)
    cc = poly.chebyshev_centre()
    if vertex is None or cc is None:
        return []
    seen = []
    for w in _weights_to_try(poly, vertex, cc[0], ctx.rng):
        c = ctx.candidate(w, regret(ctx))
        if c.score > REGRET_TOL and ctx.differs(c.phi):
            return [c]
        seen.append(c.phi)
    # Alternating maximisation of Problem (4) (convex in w, Lemma 3): for every tour set seen so far, the
    # weights in P where it beats T_curr most; GTOP there has at least that regret.
    seen += [np.asarray(a[key]) for a in ctx.state.answers for key in ("phi_current", "phi_new")]
    for phi in seen:
        best = poly.minimize(ctx.phi_current - phi)
        if best is not None and float((phi - ctx.phi_current) @ best) > REGRET_TOL:
            c = ctx.candidate(best, regret(ctx))
            if c.score > REGRET_TOL and ctx.differs(c.phi):
                return [c]
    return []


def _weights_to_try(
    poly: Polytope, vertex: np.ndarray, centre: np.ndarray, rng: np.random.Generator
) -> Iterator[np.ndarray]:
    """The deterministic method's weights in order: the vertex, the midpoint, the centre, then uniform samples.
    The samples are drawn only when asked for: hit-and-run's burn-in grows as D^2 (a minute on a map of 300
    regions), and on most questions the vertex already gives a valid cut."""
    yield vertex
    yield 0.5 * (vertex + centre)
    yield centre
    yield from poly.sample(DETERMINISTIC_SAMPLES, rng)


def first_differing(ctx: Context, draw: Callable[[], np.ndarray | None]) -> list[Candidate]:
    for _ in range(RANDOM_TRIES):
        w = draw()
        if w is None:
            continue
        c = ctx.candidate(w, lambda w, phi: 0.0)
        if ctx.differs(c.phi):
            return [c]
    return []


@register("random-uniform")
def random_uniform(ctx: Context) -> list[Candidate]:
    return first_differing(ctx, lambda: ctx.rng.dirichlet(np.ones(ctx.dim)))


def random_direction_weight(ctx: Context) -> np.ndarray | None:
    poly, _ = ctx.flip_draws(1)[0]
    return poly.minimize(ctx.rng.uniform(-1.0, 1.0, ctx.dim))


@register("random-posterior")
def random_posterior(ctx: Context) -> list[Candidate]:
    return first_differing(ctx, lambda: random_direction_weight(ctx))


def mutual_information(
    phi_a: np.ndarray, phi_b: np.ndarray, samples: np.ndarray, beta: float | np.ndarray = BETA
) -> float:
    """Biyik et al. 2019, Eq. 4, for a pairwise query (a, b) and M weight samples (bits)::

    (1/M) sum_w sum_q P(q | w) log2( M P(q | w) / sum_w' P(q | w') )
    """
    return float(information(samples @ (np.asarray(phi_a) - np.asarray(phi_b)), beta))


def information(gains: np.ndarray, beta: float | np.ndarray = BETA) -> np.ndarray:
    """:func:`mutual_information` (bits) of queries given by the reward differences ``gains`` of their two
    options under each of M weight samples (last axis; symmetric in which option is which), one value per
    query: all of a question's candidates are scored in one pass."""
    pa = accept_probability(gains, beta)  # P(choose the first option | w), (..., M)
    M = pa.shape[-1]
    total = 0.0
    for p in (pa, 1.0 - pa):
        tot = p.sum(axis=-1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            total = total + np.where(p > 0, p * np.log2(M * p / tot), 0.0).sum(axis=-1)
    return np.asarray(total / M)


@register("information-gain")
def information_gain(ctx: Context) -> list[Candidate]:
    poly, _ = ctx.flip_draws(1)[0]
    if not poly.feasible():
        poly = ctx.polytope.consistent()
    samples = poly.sample(M_SAMPLES, ctx.rng)
    ws = [w for w in (random_direction_weight(ctx) for _ in range(N_REGIONS)) if w is not None]
    return ctx.candidates(ws, lambda w, phi: mutual_information(ctx.phi_current, phi, samples))
