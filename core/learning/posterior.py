"""The soft Bayesian posterior over weights that the project's ``default`` learner plans with.

A noisy person (Definition 2 of the paper, beta = 20) who preferred ``T_a`` over ``T_b`` gives the likelihood
``sigmoid(beta (phi(T_a) - phi(T_b)) . w)``; the recorded cuts ``d_k = phi(preferred) - phi(other)`` are
exactly these differences, so the posterior is ``p(w | answers) ~ prior(w) prod_k sigmoid(beta d_k . w)``.
Unlike the hard polytope of the paper it is never empty, and a wrong answer only down-weights the weights it
contradicts.

Two priors, both on the probability simplex of weights:

``"simplex"``
    Uniform on the simplex of all ``n |Gamma|`` basis weights.
``"decay"``
    The paper's model of a scientist (Section V-A): every region's value follows *one* decay, so
    ``w_ij = v_i`` for the region's decay ``j = c_i`` and 0 for the other decays, with ``v`` uniform on the
    simplex of regions. The decays ``c_i`` are drawn from a person's decay proportions ``p ~ Dirichlet(shared)``
    (integrated out, so what the answers say about some regions' decays carries over to the others), or
    independently uniform on Gamma with ``shared=None``. The sampler works on ``(v, c)``: ``n`` continuous and
    ``n`` discrete variables instead of ``n |Gamma|`` continuous ones.

The posterior is a set of equally weighted particles, updated answer by answer with sequential Monte Carlo
(resample-move; Chopin, Biometrika 2002; Del Moral, Doucet & Jasra, JRSS-B 2006): the particles of the
previous answer are reweighted by the new cut's likelihood, tempered in steps that keep the effective sample
size at half the particles (the exponent found by bisection), resampled (systematic) and moved by
``moves`` rounds of a Markov kernel that leaves the tempered posterior invariant: Metropolis with
hit-and-run proposals on the simplex (symmetric for the uniform prior, so the acceptance ratio is the
likelihood ratio) and, for the decay prior, a Gibbs update of one random region's decay. The kernels are
compiled (:mod:`core._jit`); each answer costs a few kernel calls instead of a sampler restarted from the
prior, and :class:`ParticleCache` keeps the particles of recent answer sequences so the next question of a
session starts from them.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from .._jit import JIT
from ..users import log_accept_probability

#: The effective sample size each tempering step keeps (a share of the particles).
ESS_SHARE = 0.5


# -- compiled kernels ------------------------------------------------------------------------------------------------
@njit(**JIT)
def _logsig(x: float) -> float:
    """``log sigmoid(x)`` without overflow, for the compiled kernels (the numpy form is
    :func:`core.users.log_accept_probability`)."""
    if x >= 0:
        return -np.log1p(np.exp(-x))
    return x - np.log1p(np.exp(x))


@njit(**JIT)
def _hit_and_run(x: np.ndarray, y: np.ndarray, u: np.ndarray, rng: np.random.Generator) -> None:
    """A uniform point ``y`` of the chord of the simplex through ``x`` along a random zero-sum direction."""
    n = x.size
    mean = 0.0
    for r in range(n):
        u[r] = rng.standard_normal()
        mean += u[r]
    mean /= n
    norm = 0.0
    for r in range(n):
        u[r] -= mean
        norm += u[r] * u[r]
    norm = np.sqrt(norm)
    lo, hi = -np.inf, np.inf
    for r in range(n):
        u[r] /= norm
        if u[r] > 0:
            lo = max(lo, -x[r] / u[r])
        elif u[r] < 0:
            hi = min(hi, -x[r] / u[r])
    t = lo + rng.random() * (hi - lo)
    total = 0.0
    for r in range(n):
        y[r] = max(x[r] + t * u[r], 0.0)
        total += y[r]
    for r in range(n):
        y[r] /= total


def cut_structure(cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Which regions each cut involves and which cuts each region is in, as CSR index arrays
    ``(cut_ptr, cut_regions, region_ptr, region_cuts)``. A cut compares two tours, so it involves only the
    regions whose visit counts differ: on big maps a small share of them."""
    K, R, _ = cuts.shape
    touched = np.any(cuts != 0.0, axis=2)  # (K, R)
    cut_ptr = np.concatenate([[0], np.cumsum(touched.sum(axis=1))]).astype(np.int64)
    cut_regions = np.nonzero(touched)[1].astype(np.int64)
    region_ptr = np.concatenate([[0], np.cumsum(touched.sum(axis=0))]).astype(np.int64)
    region_cuts = np.nonzero(touched.T)[1].astype(np.int64)
    return cut_ptr, cut_regions, region_ptr, region_cuts


@njit(**JIT)
def _decay_scores(
    x: np.ndarray,
    c: np.ndarray,
    cuts: np.ndarray,
    cut_ptr: np.ndarray,
    cut_regions: np.ndarray,
    temp: np.ndarray,
    beta: float,
    s: np.ndarray,
) -> float:
    """Every cut's score ``d_k . w`` of region weights ``x`` with decays ``c`` into ``s``; the tempered
    log-likelihood ``sum_k temp_k log sigmoid(beta s_k)``."""
    ll = 0.0
    for k in range(cuts.shape[0]):
        acc = 0.0
        for j in range(cut_ptr[k], cut_ptr[k + 1]):
            r = cut_regions[j]
            acc += x[r] * cuts[k, r, c[r]]
        s[k] = acc
        ll += temp[k] * _logsig(beta * acc)
    return ll


@njit(**JIT)
def decay_moves(
    v: np.ndarray,
    c: np.ndarray,
    cuts: np.ndarray,
    cut_ptr: np.ndarray,
    cut_regions: np.ndarray,
    region_ptr: np.ndarray,
    region_cuts: np.ndarray,
    temp: np.ndarray,
    beta: float,
    shared: float,
    steps: int,
    rng: np.random.Generator,
) -> None:
    """``steps`` rounds of (Gibbs update of one random region's decay, Metropolis hit-and-run move of the
    region weights) on every particle ``(v[i], c[i])``, invariant for the decay prior times
    ``prod_k sigmoid(beta d_k . w) ** temp[k]``. ``cuts`` is ``(K, n_regions, n_gammas)``, with the index
    arrays of :func:`cut_structure`, so that each update reads only the cut entries that are not zero;
    ``shared <= 0`` means independent uniform decays."""
    N, R = v.shape
    K, _, G = cuts.shape
    s = np.empty(K)
    sy = np.empty(K)
    y = np.empty(R)
    u = np.empty(R)
    logp = np.empty(G)
    counts = np.empty(G)
    for i in range(N):
        vi, ci = v[i], c[i]
        ll = _decay_scores(vi, ci, cuts, cut_ptr, cut_regions, temp, beta, s)
        counts[:] = 0.0
        for r in range(R):
            counts[ci[r]] += 1.0
        for _ in range(steps):
            # Gibbs: region r's decay from its exact conditional (only the cuts involving r depend on it);
            # with `shared` a person's decay shares are integrated out (Dirichlet-multinomial), so decays seen
            # in other regions make the same decay likelier.
            r = int(rng.integers(0, R))
            cur = ci[r]
            w = vi[r]
            top = -np.inf
            for g in range(G):
                lg = 0.0
                for j in range(region_ptr[r], region_ptr[r + 1]):
                    k = region_cuts[j]
                    lg += temp[k] * _logsig(beta * (s[k] + w * (cuts[k, r, g] - cuts[k, r, cur])))
                if shared > 0:
                    lg += np.log(counts[g] - (1.0 if g == cur else 0.0) + shared)
                logp[g] = lg
                top = max(top, lg)
            total = 0.0
            for g in range(G):
                logp[g] = np.exp(logp[g] - top)
                total += logp[g]
            pick = rng.random() * total
            g = 0
            while g < G - 1 and pick >= logp[g]:
                pick -= logp[g]
                g += 1
            if g != cur:
                for j in range(region_ptr[r], region_ptr[r + 1]):
                    k = region_cuts[j]
                    old = s[k]
                    s[k] += w * (cuts[k, r, g] - cuts[k, r, cur])
                    ll += temp[k] * (_logsig(beta * s[k]) - _logsig(beta * old))
                counts[cur] -= 1.0
                counts[g] += 1.0
                ci[r] = g
            # Metropolis hit-and-run on the region weights, decays fixed.
            _hit_and_run(vi, y, u, rng)
            lly = _decay_scores(y, ci, cuts, cut_ptr, cut_regions, temp, beta, sy)
            if np.log(rng.random()) < lly - ll:
                vi[:] = y
                s[:] = sy
                ll = lly


@njit(**JIT)
def simplex_moves(
    x: np.ndarray, cuts: np.ndarray, temp: np.ndarray, beta: float, steps: int, rng: np.random.Generator
) -> None:
    """``steps`` Metropolis hit-and-run moves of every particle ``x[i]``, invariant for the uniform prior on
    the simplex times ``prod_k sigmoid(beta d_k . x) ** temp[k]``; ``cuts`` is ``(K, D)``."""
    N, D = x.shape
    K = cuts.shape[0]
    y = np.empty(D)
    u = np.empty(D)
    for i in range(N):
        xi = x[i]
        ll = 0.0
        for k in range(K):
            ll += temp[k] * _logsig(beta * np.dot(cuts[k], xi))
        for _ in range(steps):
            _hit_and_run(xi, y, u, rng)
            lly = 0.0
            for k in range(K):
                lly += temp[k] * _logsig(beta * np.dot(cuts[k], y))
            if np.log(rng.random()) < lly - ll:
                xi[:] = y
                ll = lly


# -- particles and the sequential update ------------------------------------------------------------------------------
class Particles(NamedTuple):
    """Equally weighted posterior draws: region weights ``v`` and decays ``c`` (decay prior), or full weights
    ``v`` with ``c`` empty (simplex prior)."""

    v: np.ndarray
    c: np.ndarray

    def weights(self, n_gammas: int) -> np.ndarray:
        """The particles as weight vectors (rows), region-major like :func:`core.features.features`."""
        if self.c.size == 0:
            return self.v.copy()
        N, R = self.v.shape
        w = np.zeros((N, R, n_gammas))
        w[np.arange(N)[:, None], np.arange(R)[None, :], self.c] = self.v
        return w.reshape(N, R * n_gammas)


def prior_particles(
    prior: str, n_regions: int, n_gammas: int, n: int, rng: np.random.Generator, shared: float | None
) -> Particles:
    """``n`` independent draws of the prior."""
    if prior == "simplex":
        return Particles(rng.dirichlet(np.ones(n_regions * n_gammas), size=n), np.empty((0, 0), dtype=np.int64))
    v = rng.dirichlet(np.ones(n_regions), size=n)
    if shared is None:
        c = rng.integers(n_gammas, size=(n, n_regions))
    else:
        p0 = rng.dirichlet(np.full(n_gammas, shared), size=n)
        c = (p0.cumsum(axis=1)[:, None, :] < rng.random((n, n_regions))[:, :, None]).sum(axis=2).clip(max=n_gammas - 1)
    return Particles(np.ascontiguousarray(v), np.ascontiguousarray(c, dtype=np.int64))


def _systematic(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: indices of ``len(weights)`` particles drawn in proportion to ``weights``."""
    n = weights.size
    edges = np.cumsum(weights / weights.sum())
    edges[-1] = 1.0
    return np.searchsorted(edges, (rng.random() + np.arange(n)) / n, side="right").clip(max=n - 1)


def _ess(logw: np.ndarray) -> float:
    w = np.exp(logw - logw.max())
    return float(w.sum() ** 2 / (w @ w))


def add_cut(
    parts: Particles,
    cuts: np.ndarray,
    n_gammas: int,
    beta: float,
    rng: np.random.Generator,
    *,
    moves: int,
    shared: float | None,
) -> Particles:
    """The particles after the last row of ``cuts`` (all cuts so far, the new one last) was answered.

    The new cut's likelihood enters in tempered steps: each takes the largest exponent increment that keeps
    the effective sample size at :data:`ESS_SHARE` of the particles (at least a small step), then resamples
    and moves the particles ``moves`` rounds under the posterior tempered so far.
    """
    cuts = np.asarray(cuts, dtype=float)
    K = len(cuts)
    N = len(parts.v)
    simplex = parts.c.size == 0
    v, c = parts.v.copy(), parts.c.copy()
    R = v.shape[1] if not simplex else 0
    kernel_cuts = cuts if simplex else np.ascontiguousarray(cuts.reshape(K, R, n_gammas))
    new = cuts[-1] if simplex else kernel_cuts[-1]
    structure = None if simplex else cut_structure(kernel_cuts)
    lam = 0.0
    while lam < 1.0:
        score = v @ new if simplex else (v * new[np.arange(R)[None, :], c]).sum(axis=1)
        ll = log_accept_probability(score, beta)
        if _ess((1.0 - lam) * ll) >= ESS_SHARE * N:
            step = 1.0 - lam
        else:
            lo, hi = 0.0, 1.0 - lam
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if _ess(mid * ll) >= ESS_SHARE * N:
                    lo = mid
                else:
                    hi = mid
            step = max(lo, 1e-3)
        logw = step * ll
        idx = _systematic(np.exp(logw - logw.max()), rng)
        v = np.ascontiguousarray(v[idx])
        c = np.ascontiguousarray(c[idx]) if not simplex else c
        lam = min(1.0, lam + step)
        temp = np.ones(K)
        temp[-1] = lam
        if simplex:
            simplex_moves(v, kernel_cuts, temp, beta, moves, rng)
        else:
            assert structure is not None  # built above for every non-simplex posterior
            decay_moves(
                v, c, kernel_cuts, *structure, temp, beta, -1.0 if shared is None else float(shared), moves, rng
            )
    return Particles(v, c)


def sample(
    prior: str,
    n_regions: int,
    n_gammas: int,
    cuts: Sequence[Sequence[float]] | np.ndarray,
    beta: float,
    n: int,
    seed: int,
    *,
    moves: int = 20,
    shared: float | None = 1.0,
    cache: ParticleCache | None = None,
) -> np.ndarray:
    """``n`` weights (rows) from the posterior given the ``cuts`` in the order they were answered.

    The particles after cut ``j`` come from those after cut ``j - 1`` with the random stream
    ``default_rng([seed, j])`` (prior draws: ``j = 0``), so the result is a function of ``(seed, cuts)`` and
    the settings alone; ``cache`` only saves recomputing the particles of a prefix of ``cuts`` seen before.
    """
    D = n_regions * n_gammas
    cuts = np.asarray(cuts, dtype=float).reshape(-1, D)
    if prior not in ("decay", "simplex"):
        raise ValueError(f"prior must be 'decay' or 'simplex', got {prior!r}")
    settings = (prior, n_regions, n_gammas, float(beta), int(n), int(seed), int(moves), shared)
    start, parts = 0, None
    if cache is not None:
        start, parts = cache.longest_prefix(settings, cuts)
    if parts is None:
        start = 0
        parts = prior_particles(prior, n_regions, n_gammas, int(n), np.random.default_rng([int(seed), 0]), shared)
        if cache is not None:
            cache.put(settings, cuts[:0], parts)
    for j in range(start + 1, len(cuts) + 1):
        parts = add_cut(
            parts, cuts[:j], n_gammas, beta, np.random.default_rng([int(seed), j]), moves=moves, shared=shared
        )
        if cache is not None:
            cache.put(settings, cuts[:j], parts)
    return parts.weights(n_gammas)


def decay_samples(
    n_regions: int,
    n_gammas: int,
    cuts: Sequence[Sequence[float]] | np.ndarray,
    beta: float,
    n: int,
    seed: int,
    *,
    moves: int = 20,
    shared: float | None = 1.0,
) -> np.ndarray:
    """Posterior draws under the one-decay-per-region prior (:func:`sample` without a cache)."""
    return sample("decay", n_regions, n_gammas, cuts, beta, n, seed, moves=moves, shared=shared)


def simplex_samples(
    dim: int, cuts: Sequence[Sequence[float]] | np.ndarray, beta: float, n: int, seed: int, *, moves: int = 20
) -> np.ndarray:
    """Posterior draws under the uniform prior on the ``dim``-simplex (:func:`sample` without a cache)."""
    return sample("simplex", dim, 1, cuts, beta, n, seed, moves=moves, shared=None)


class ParticleCache:
    """The particles of recently seen answer sequences, the least recently used dropped past ``max_bytes``.

    Keys are a hash of the settings and the cut prefix, so a session's next question finds the particles
    of its previous answers; the values are never modified after they are stored. Thread-safe.
    """

    def __init__(self, max_bytes: int = 64 * 2**20) -> None:
        from cachetools import LRUCache

        self._lru: LRUCache = LRUCache(maxsize=max_bytes, getsizeof=lambda p: p.v.nbytes + p.c.nbytes + 64)
        self._lock = threading.Lock()

    @staticmethod
    def _key(settings: tuple, cuts: np.ndarray) -> bytes:
        h = hashlib.sha1(repr(settings).encode())
        h.update(np.ascontiguousarray(cuts, dtype=float).tobytes())
        return h.digest()

    def put(self, settings: tuple, cuts: np.ndarray, parts: Particles) -> None:
        for a in parts:
            a.setflags(write=False)
        with self._lock:
            self._lru[self._key(settings, cuts)] = parts

    def longest_prefix(self, settings: tuple, cuts: np.ndarray) -> tuple[int, Particles | None]:
        """The longest prefix ``cuts[:j]`` with stored particles, as ``(j, particles)``; ``(0, None)`` if none."""
        for j in range(len(cuts), -1, -1):
            with self._lock:
                hit = self._lru.get(self._key(settings, cuts[:j]))
            if hit is not None:
                return j, hit
        return 0, None
