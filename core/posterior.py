"""The soft Bayesian posterior over weights that the project's ``default`` learner plans with.

A noisy person (Definition 2 of the paper, beta = 20) who preferred ``T_a`` over ``T_b`` gives the likelihood
``sigmoid(beta (phi(T_a) - phi(T_b)) . w)``; the recorded cuts ``d_k = phi(preferred) - phi(other)`` are
exactly these differences, so the posterior is ``p(w | answers) ~ prior(w) prod_k sigmoid(beta d_k . w)``.
Unlike the hard polytope of the paper it is never empty, and a wrong answer only down-weights the weights it
contradicts.

Two priors, both on the probability simplex of weights:

``simplex_samples``
    Uniform on the simplex of all ``n |Gamma|`` basis weights.
``decay_samples``
    The paper's model of a scientist (Section V-A): every region's value follows *one* decay, so
    ``w_ij = v_i`` for the region's decay ``j = c_i`` and 0 for the other decays, with ``v`` uniform on the
    simplex of regions. The decays ``c_i`` are drawn from a person's decay proportions ``p ~ Dirichlet(shared)``
    (integrated out, so what the answers say about some regions' decays carries over to the others), or
    independently uniform on Gamma with ``shared=None``. The sampler works on ``(v, c)``: ``n`` continuous and
    ``n`` discrete variables instead of ``n |Gamma|`` continuous ones.

Both run ``n`` independent Markov chains vectorised in numpy: Metropolis with hit-and-run proposals on the
simplex (symmetric for the uniform prior, so the acceptance ratio is the likelihood ratio) and, for the decay
prior, a Gibbs update of one region's decay per chain and step.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def _loglik(scores: np.ndarray, beta: float) -> np.ndarray:
    """Sum over the last axis of ``log sigmoid(beta s)`` (stable)."""
    return -np.logaddexp(0.0, -beta * scores).sum(axis=-1)


def _hit_and_run(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One hit-and-run proposal per row of ``x`` (points of the simplex): a uniform point of the chord of the
    simplex through ``x`` along a random zero-sum direction."""
    n, dim = x.shape
    u = rng.standard_normal((n, dim))
    u -= u.mean(axis=1, keepdims=True)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = -x / u
    lo = np.where(u > 0, r, -np.inf).max(axis=1)
    hi = np.where(u < 0, r, np.inf).min(axis=1)
    t = lo + rng.random(n) * (hi - lo)
    y = np.clip(x + t[:, None] * u, 0.0, None)
    return y / y.sum(axis=1, keepdims=True)


def simplex_samples(
    dim: int, cuts: Sequence[Sequence[float]] | np.ndarray, beta: float, n: int, rng: np.random.Generator,
    *, steps: int = 40,
) -> np.ndarray:
    """``n`` weights (rows) from the posterior with a uniform prior on the ``dim``-simplex; each chain starts
    at an independent prior draw and makes ``steps`` Metropolis hit-and-run moves."""
    cuts = np.asarray(cuts, dtype=float).reshape(-1, dim)
    x = rng.dirichlet(np.ones(dim), size=n)
    if len(cuts) == 0:
        return x
    ll = _loglik(x @ cuts.T, beta)
    for _ in range(steps):
        y = _hit_and_run(x, rng)
        lly = _loglik(y @ cuts.T, beta)
        acc = np.log(rng.random(n)) < lly - ll
        x[acc], ll[acc] = y[acc], lly[acc]
    return x


def decay_samples(
    n_regions: int, n_gammas: int, cuts: Sequence[Sequence[float]] | np.ndarray, beta: float, n: int,
    rng: np.random.Generator, *, steps: int = 40, shared: float | None = 1.0,
) -> np.ndarray:
    """``n`` weights (rows, region-major like :func:`core.features.features`) from the posterior with the
    one-decay-per-region prior; each chain starts at an independent prior draw and makes ``steps`` rounds of
    (Gibbs update of one random region's decay, Metropolis hit-and-run move of the region weights)."""
    R, G = n_regions, n_gammas
    cuts = np.asarray(cuts, dtype=float).reshape(-1, R, G)  # (K, R, G)
    v = rng.dirichlet(np.ones(R), size=n)
    if shared is None:
        c = rng.integers(G, size=(n, R))
    else:
        p0 = rng.dirichlet(np.full(G, shared), size=n)
        c = (p0.cumsum(axis=1)[:, None, :] < rng.random((n, R))[:, :, None]).sum(axis=2).clip(max=G - 1)
    rows = np.arange(n)

    def weights(v: np.ndarray, c: np.ndarray) -> np.ndarray:
        w = np.zeros((len(v), R, G))
        w[np.arange(len(v))[:, None], np.arange(R)[None, :], c] = v
        return w.reshape(len(v), R * G)

    if len(cuts) == 0:
        return weights(v, c)
    # Dc[chain, k, i] = d_k[i, c_i]: each cut's coefficient on region i under the chain's decays, so that
    # d_k . w = sum_i v_i Dc[., k, i] without building w at every step.
    Dc = cuts[:, np.arange(R)[None, :], c].transpose(1, 0, 2)  # (n, K, R)
    s = (Dc @ v[:, :, None])[:, :, 0]
    ll = _loglik(s, beta)
    for _ in range(steps):
        # Gibbs: region i's decay from its exact conditional (G likelihood evaluations); with ``shared`` the
        # decay probabilities of a person are integrated out (Dirichlet-multinomial), so decays seen in other
        # regions make the same decay likelier here.
        i = rng.integers(R, size=n)
        vi = v[rows, i]
        Di = cuts[:, i, :].transpose(1, 0, 2)  # (n, K, G)
        base = s - vi[:, None] * Dc[rows, :, i]
        s_all = base[:, None, :] + vi[:, None, None] * Di.transpose(0, 2, 1)  # (n, G, K)
        logp = _loglik(s_all, beta)  # (n, G)
        ll_all = logp
        if shared is not None:
            counts = (c[:, :, None] == np.arange(G)).sum(axis=1) - (np.arange(G) == c[rows, i][:, None])
            logp = logp + np.log(counts + shared)
        p = np.exp(logp - logp.max(axis=1, keepdims=True))
        g = (p.cumsum(axis=1) < rng.random(n)[:, None] * p.sum(axis=1, keepdims=True)).sum(axis=1).clip(max=G - 1)
        c[rows, i] = g
        Dc[rows, :, i] = Di[rows, :, g]
        s = s_all[rows, g]
        ll = ll_all[rows, g]
        # Metropolis hit-and-run on the region weights, decays fixed.
        y = _hit_and_run(v, rng)
        sy = (Dc @ y[:, :, None])[:, :, 0]
        lly = _loglik(sy, beta)
        acc = np.log(rng.random(n)) < lly - ll
        v[acc], s[acc], ll[acc] = y[acc], sy[acc], lly[acc]
    return weights(v, c)
