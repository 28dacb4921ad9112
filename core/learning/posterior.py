"""The soft Bayesian posterior over weights that the project's ``default`` learner plans with.

A noisy person (Definition 2 of the paper) who preferred ``T_a`` over ``T_b`` gives the likelihood
``sigmoid(beta (phi(T_a) - phi(T_b)) . w)``; the recorded cuts ``d_k = phi(preferred) - phi(other)`` are
exactly these differences, so the posterior is ``p(w, beta | answers) ~ prior(w) prior(beta) prod_k
sigmoid(beta d_k . w)``. Unlike the hard polytope of the paper it is never empty, and a wrong answer only
down-weights the weights it contradicts. A person's consistency ``beta`` is either known (the paper's 20) or
unknown with a log-uniform prior on :data:`~core.learning.moves.BETA_RANGE`, inferred with the weights: a
careful person's answers become sharp cuts, a hasty person's soft ones.

Two priors, both on the probability simplex of weights, each Dirichlet with a concentration ``alpha`` that is
either fixed (1: uniform) or unknown, log-uniform on :data:`~core.learning.moves.CONCENTRATION_RANGE` (a
hierarchical prior: the answers tell whether this person's value sits on a few regions or spreads):

``"simplex"``
    Dirichlet(alpha) on the simplex of all ``n |Gamma|`` basis weights.
``"decay"``
    The paper's model of a scientist (Section V-A): every region's value follows *one* decay, so
    ``w_ij = v_i`` for the region's decay ``j = c_i`` and 0 for the other decays, with ``v ~ Dirichlet(alpha)``
    on the simplex of regions. The decays ``c_i`` are drawn from a person's decay proportions
    ``p ~ Dirichlet(shared)`` (integrated out, so what the answers say about some regions' decays carries over
    to the others), or independently uniform on Gamma with ``shared=None``. The sampler works on ``(v, c)``:
    ``n`` continuous and ``n`` discrete variables instead of ``n |Gamma|`` continuous ones.

The posterior is a set of equally weighted particles, updated answer by answer with sequential Monte Carlo
(resample-move; Chopin, Biometrika 2002; Del Moral, Doucet & Jasra, JRSS-B 2006): the particles of the
previous answer are reweighted by the new cut's likelihood, tempered in steps that keep the effective sample
size at half the particles (the exponent found by bisection), resampled (systematic) and moved by
``moves`` rounds of the Markov kernels of :mod:`core.learning.moves`, which leave the tempered posterior
invariant (hit-and-run Metropolis on the simplex, the Gibbs update of one region's decay, log-scale moves of
single weights and random-walk moves of an unknown beta and concentration). Each answer costs a few compiled
kernel calls instead of a sampler restarted from the prior, and :class:`ParticleCache` keeps the particles of
recent answer sequences so the next question of a session starts from them.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..users import log_accept_probability
from .marks import NO_MARKS, Marks
from .moves import (
    CONCENTRATION_RANGE,
    LOG_ALPHA_HI,
    LOG_ALPHA_LO,
    LOG_BETA_CENTRE,
    LOG_BETA_HI,
    LOG_BETA_LO,
    decay_moves,
    simplex_moves,
)

#: The effective sample size each tempering step keeps (a share of the particles).
ESS_SHARE = 0.5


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


# -- particles and the sequential update ------------------------------------------------------------------------------
class Particles(NamedTuple):
    """Equally weighted posterior draws: region weights ``v`` and decays ``c`` (decay prior), or full weights
    ``v`` with ``c`` empty (simplex prior); each particle's log beta ``lb`` and log Dirichlet concentration
    ``la`` of ``v`` (constant when known)."""

    v: np.ndarray
    c: np.ndarray
    lb: np.ndarray
    la: np.ndarray

    def weights(self, n_gammas: int) -> np.ndarray:
        """The particles as weight vectors (rows), region-major like :func:`core.features.features`."""
        if self.c.size == 0:
            return self.v.copy()
        N, R = self.v.shape
        w = np.zeros((N, R, n_gammas))
        w[np.arange(N)[:, None], np.arange(R)[None, :], self.c] = self.v
        return w.reshape(N, R * n_gammas)

    @property
    def betas(self) -> np.ndarray:
        return np.exp(self.lb)


def prior_particles(
    prior: str,
    n_regions: int,
    n_gammas: int,
    n: int,
    rng: np.random.Generator,
    shared: float | None,
    beta: float | None = 20.0,
    concentration: float | None = 1.0,
    beta_spread: float | None = None,
) -> Particles:
    """``n`` independent draws of the prior; ``beta`` / ``concentration`` ``None``: drawn from their priors, else
    fixed. The concentration's is log-uniform on :data:`CONCENTRATION_RANGE`; beta's log-normal around
    :data:`~core.learning.moves.BETA_CENTRE` with ``beta_spread`` (the standard deviation of ``log beta``),
    truncated to :data:`BETA_RANGE`, or log-uniform there for ``beta_spread`` ``None``."""
    dim = n_regions * n_gammas if prior == "simplex" else n_regions
    la = (
        np.full(n, math.log(concentration))
        if concentration is not None
        else np.log(CONCENTRATION_RANGE[0]) + rng.random(n) * (LOG_ALPHA_HI - LOG_ALPHA_LO)
    )
    # The uniform simplex by Dirichlet(1), so runs told ``concentration=1`` keep their particles for a seed
    # (the fixed-beta rows of docs/research-notes.md reproduce bit for bit).
    if concentration == 1.0:
        v = rng.dirichlet(np.ones(dim), size=n)
    else:
        g = np.maximum(rng.standard_gamma(np.exp(la)[:, None], size=(n, dim)), 1e-300)
        v = g / g.sum(axis=1, keepdims=True)
    if prior == "simplex":
        c = np.empty((0, 0), dtype=np.int64)
    elif shared is None:
        c = rng.integers(n_gammas, size=(n, n_regions))
    else:
        p0 = rng.dirichlet(np.full(n_gammas, shared), size=n)
        c = (p0.cumsum(axis=1)[:, None, :] < rng.random((n, n_regions))[:, :, None]).sum(axis=2).clip(max=n_gammas - 1)
    if beta is not None:
        lb = np.full(n, math.log(beta))
    elif beta_spread is None:
        lb = LOG_BETA_LO + rng.random(n) * (LOG_BETA_HI - LOG_BETA_LO)
    else:  # truncated normal by rejection (the range spans more than +-1 spread around the centre)
        lb = np.empty(n)
        todo = np.arange(n)
        while todo.size:
            draw = LOG_BETA_CENTRE + float(beta_spread) * rng.standard_normal(todo.size)
            ok = (draw >= LOG_BETA_LO) & (draw <= LOG_BETA_HI)
            lb[todo[ok]] = draw[ok]
            todo = todo[~ok]
    return Particles(np.ascontiguousarray(v), np.ascontiguousarray(c, dtype=np.int64), lb, la)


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
    rng: np.random.Generator,
    *,
    moves: int,
    shared: float | None,
    beta_free: bool = False,
    alpha_free: bool = False,
    beta_spread: float | None = None,
    marks: Marks = NO_MARKS,
) -> Particles:
    """The particles after the last row of ``cuts`` (all cuts so far, the new one last) was answered.

    The new cut's likelihood enters in tempered steps: each takes the largest exponent increment that keeps
    the effective sample size at :data:`ESS_SHARE` of the particles (at least a small step), then resamples
    and moves the particles ``moves`` rounds under the posterior tempered so far (``beta_free`` /
    ``alpha_free``: their beta / concentration too; ``beta_spread`` as for :func:`prior_particles`), with
    ``marks`` in the target (decay prior).
    """
    spread = -1.0 if beta_spread is None else float(beta_spread)
    cuts = np.asarray(cuts, dtype=float)
    K = len(cuts)
    N = len(parts.v)
    simplex = parts.c.size == 0
    v, c, lb, la = (a.copy() for a in parts)
    R = v.shape[1] if not simplex else 0
    kernel_cuts = cuts if simplex else np.ascontiguousarray(cuts.reshape(K, R, n_gammas))
    structure = None if simplex else cut_structure(kernel_cuts)
    lam = 0.0
    while lam < 1.0:
        new = cuts[-1] if simplex else kernel_cuts[-1]
        score = v @ new if simplex else (v * new[np.arange(R)[None, :], c]).sum(axis=1)
        ll = log_accept_probability(score, np.exp(lb))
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
        lb, la = np.ascontiguousarray(lb[idx]), np.ascontiguousarray(la[idx])
        lam = min(1.0, lam + step)
        temp = np.ones(K)
        temp[-1] = lam
        if simplex:
            simplex_moves(v, lb, la, kernel_cuts, temp, beta_free, alpha_free, spread, moves, rng)
        else:
            assert structure is not None  # built above for every non-simplex posterior
            decay_moves(
                v,
                c,
                lb,
                la,
                kernel_cuts,
                *structure,
                temp,
                beta_free,
                alpha_free,
                spread,
                -1.0 if shared is None else float(shared),
                moves,
                rng,
                marks.idx,
                marks.sign,
                marks.slip,
                1.0,
            )
    return Particles(v, c, lb, la)


def add_marks(
    parts: Particles,
    marks: Marks,
    n_gammas: int,
    rng: np.random.Generator,
    *,
    moves: int,
    shared: float | None,
    beta_free: bool = False,
    alpha_free: bool = False,
    beta_spread: float | None = None,
) -> Particles:
    """Prior particles (decay prior) made particles of the prior times the marks' likelihood
    (:func:`~core.learning.moves.marks_ll`), by importance resampling from a proposal that is close to it.

    The proposal treats the "matters" marks as draws with replacement, ``prod_r (slip / n + (1 - slip) v_r)``,
    which is conjugate to the Dirichlet prior: it expands into a mixture over which marks were made from the
    weights, each term a Dirichlet with one more count on those regions, so particles are drawn from it
    exactly (a particle's concentration resampled by the marks' marginal likelihood, the number of marks made
    from the weights drawn from its mixture weights, then its region weights from that Dirichlet). Moves alone
    would not get there: a sparse person's particles would have to grow a marked region's share from nothing
    one small step at a time. The particles are then reweighted by the true likelihood over the proposal's and
    resampled, and ``moves`` rounds of the Markov kernels under the whole target restore their diversity.
    """
    from scipy.special import gammaln

    v, c, lb, la = (a.copy() for a in parts)
    N, R = v.shape
    up = marks.idx[marks.sign > 0]
    m = up.size
    if m:
        # log weight of "s of the m marks came from the weights": C(m, s) (slip / n)^(m - s) (1 - slip)^s
        # E[prod of s shares] = ... prod_{j < s} alpha / (n alpha + j)
        alpha = np.exp(la)[:, None]
        s_idx = np.arange(m + 1)
        log_terms = (
            gammaln(m + 1)
            - gammaln(s_idx + 1)
            - gammaln(m - s_idx + 1)
            + (m - s_idx) * np.log(marks.slip / R)
            + s_idx * np.log1p(-marks.slip)
            + s_idx * np.log(alpha)
            + gammaln(R * alpha)
            - gammaln(R * alpha + s_idx)
        )  # (N, m + 1)
        top = log_terms.max(axis=1, keepdims=True)
        evidence = (top[:, 0] + np.log(np.exp(log_terms - top).sum(axis=1))) if alpha_free else np.zeros(N)
        keep = _systematic(np.exp(evidence - evidence.max()), rng)
        c, lb, la, log_terms = c[keep], lb[keep], la[keep], log_terms[keep]
        probs = np.exp(log_terms - log_terms.max(axis=1, keepdims=True))
        probs /= probs.sum(axis=1, keepdims=True)
        counts = (probs.cumsum(axis=1) < rng.random((N, 1))).sum(axis=1).clip(max=m)
        shape = np.repeat(np.exp(la)[:, None], R, axis=1)
        for i in range(N):
            shape[i, rng.choice(up, size=int(counts[i]), replace=False)] += 1.0
        g = np.maximum(rng.standard_gamma(shape), 1e-300)
        v = g / g.sum(axis=1, keepdims=True)
    logw = marks.loglik(v)
    if m:
        logw -= np.log(marks.slip / R + (1.0 - marks.slip) * v[:, up]).sum(axis=1)
    keep = _systematic(np.exp(logw - logw.max()), rng)
    v, c, lb, la = v[keep], c[keep], lb[keep], la[keep]
    v, c, lb, la = (np.ascontiguousarray(a) for a in (v, c, lb, la))
    none = np.zeros((0, R, n_gammas))
    decay_moves(
        v,
        c,
        lb,
        la,
        none,
        *cut_structure(none),
        np.ones(0),
        beta_free,
        alpha_free,
        -1.0 if beta_spread is None else float(beta_spread),
        -1.0 if shared is None else float(shared),
        moves,
        rng,
        marks.idx,
        marks.sign,
        marks.slip,
        1.0,
    )
    return Particles(v, c, lb, la)


def particles(
    prior: str,
    n_regions: int,
    n_gammas: int,
    cuts: Sequence[Sequence[float]] | np.ndarray,
    beta: float | None,
    n: int,
    seed: int,
    *,
    moves: int = 20,
    shared: float | None = 1.0,
    concentration: float | None = 1.0,
    beta_spread: float | None = None,
    cache: ParticleCache | None = None,
    marks: Marks = NO_MARKS,
) -> Particles:
    """``n`` particles of the posterior given the ``cuts`` in the order they were answered; ``beta`` and
    ``concentration`` ``None``: unknown, inferred from the answers (priors as in :func:`prior_particles`).
    ``marks``: the person's marks on regions, soft evidence on their shares (decay prior only; the simplex
    prior's particles ignore them), taken in after the prior draws and before the first cut, with the stream
    ``default_rng([seed, 0, 1])``: without marks the particles are those of the cuts alone.

    The particles after cut ``j`` come from those after cut ``j - 1`` with the random stream
    ``default_rng([seed, j])`` (prior draws: ``j = 0``), so the result is a function of ``(seed, cuts)`` and
    the settings alone; ``cache`` only saves recomputing the particles of a prefix of ``cuts`` seen before.
    """
    D = n_regions * n_gammas
    cuts = np.asarray(cuts, dtype=float).reshape(-1, D)
    if prior not in ("decay", "simplex"):
        raise ValueError(f"prior must be 'decay' or 'simplex', got {prior!r}")
    for name, value in (("beta", beta), ("concentration", concentration), ("beta_spread", beta_spread)):
        if value is not None and not float(value) > 0:
            raise ValueError(f"{name} must be positive or None (inferred), got {value!r}")
    if prior == "simplex":
        marks = NO_MARKS
    elif marks.idx.size and (marks.idx.max() >= n_regions or marks.idx.min() < 0):
        raise ValueError(f"a mark's region must be in 0..{n_regions - 1}, got {marks.idx.tolist()}")
    settings = (prior, n_regions, n_gammas, beta, int(n), int(seed), int(moves), shared, concentration, beta_spread)
    if marks.idx.size:
        settings += marks.key()
    start, parts = 0, None
    if cache is not None:
        start, parts = cache.longest_prefix(settings, cuts)
    if parts is None:
        start = 0
        rng = np.random.default_rng([int(seed), 0])
        parts = prior_particles(prior, n_regions, n_gammas, int(n), rng, shared, beta, concentration, beta_spread)
        if marks.idx.size:
            parts = add_marks(
                parts,
                marks,
                n_gammas,
                np.random.default_rng([int(seed), 0, 1]),
                moves=moves,
                shared=shared,
                beta_free=beta is None,
                alpha_free=concentration is None,
                beta_spread=beta_spread,
            )
        if cache is not None:
            cache.put(settings, cuts[:0], parts)
    for j in range(start + 1, len(cuts) + 1):
        parts = add_cut(
            parts,
            cuts[:j],
            n_gammas,
            np.random.default_rng([int(seed), j]),
            moves=moves,
            shared=shared,
            beta_free=beta is None,
            alpha_free=concentration is None,
            beta_spread=beta_spread,
            marks=marks,
        )
        if cache is not None:
            cache.put(settings, cuts[:j], parts)
    return parts


def decay_samples(
    n_regions: int,
    n_gammas: int,
    cuts: Sequence[Sequence[float]] | np.ndarray,
    beta: float | None,
    n: int,
    seed: int,
    *,
    moves: int = 20,
    shared: float | None = 1.0,
    concentration: float | None = 1.0,
) -> np.ndarray:
    """Posterior draws (weight vectors) under the one-decay-per-region prior (:func:`particles`)."""
    parts = particles(
        "decay", n_regions, n_gammas, cuts, beta, n, seed, moves=moves, shared=shared, concentration=concentration
    )
    return parts.weights(n_gammas)


def simplex_samples(
    dim: int,
    cuts: Sequence[Sequence[float]] | np.ndarray,
    beta: float | None,
    n: int,
    seed: int,
    *,
    moves: int = 20,
    concentration: float | None = 1.0,
) -> np.ndarray:
    """Posterior draws under the Dirichlet prior on the ``dim``-simplex (:func:`particles`)."""
    return particles(
        "simplex", dim, 1, cuts, beta, n, seed, moves=moves, shared=None, concentration=concentration
    ).weights(1)


class ParticleCache:
    """The particles of recently seen answer sequences, the least recently used dropped past ``max_bytes``.

    Keys are a hash of the settings and the cut prefix, so a session's next question finds the particles
    of its previous answers; the values are never modified after they are stored. Thread-safe.
    """

    def __init__(self, max_bytes: int = 64 * 2**20) -> None:
        from cachetools import LRUCache

        self._lru: LRUCache = LRUCache(maxsize=max_bytes, getsizeof=lambda p: sum(a.nbytes for a in p) + 64)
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
