"""The compiled Markov kernels of the default learner's posterior (:mod:`core.learning.posterior`).

Metropolis moves with hit-and-run proposals on the simplex of weights, a Gibbs update of one region's decay for
the one-decay-per-region prior (the paper's user model, Section V-A), log-scale moves of single weights for
sparse Dirichlet priors, and random-walk moves of a person's unknown beta (Definition 2's consistency) and of the
Dirichlet concentration of their weights. Every kernel leaves the tempered posterior invariant.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._jit import JIT
from .polytope import zero_sum_direction

#: Where an unknown beta (a person's consistency) lies, from hasty to very careful: the prior's support.
BETA_RANGE = (2.0, 200.0)
#: The prior's centre: the paper's beta (a log-normal prior on this range is centred there, see
#: :func:`log_beta_prior`).
BETA_CENTRE = 20.0
#: Where an unknown Dirichlet concentration of a person's weights lies (log-uniform prior): small values put the
#: value on a few regions, 1 is the uniform simplex, large values spread it evenly.
CONCENTRATION_RANGE = (0.05, 10.0)
#: Gaussian step sizes of the log beta / log concentration moves and of the log-scale weight moves.
HYPER_STEP = 0.3
SCALE_STEP = 1.0
LOG_BETA_LO, LOG_BETA_HI = math.log(BETA_RANGE[0]), math.log(BETA_RANGE[1])
LOG_ALPHA_LO, LOG_ALPHA_HI = math.log(CONCENTRATION_RANGE[0]), math.log(CONCENTRATION_RANGE[1])
LOG_BETA_CENTRE = math.log(BETA_CENTRE)


@njit(**JIT)
def log_beta_prior(lb: float, spread: float) -> float:
    """The log prior density of ``log beta`` up to a constant, on :data:`BETA_RANGE`: Gaussian around
    ``log`` :data:`BETA_CENTRE` with standard deviation ``spread`` (log-normal beta), or flat (log-uniform beta)
    for ``spread <= 0``."""
    if spread <= 0:
        return 0.0
    z = (lb - LOG_BETA_CENTRE) / spread
    return -0.5 * z * z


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
    zero_sum_direction(u, rng)
    lo, hi = -np.inf, np.inf
    for r in range(n):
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
def _log_dirichlet(x: np.ndarray, alpha: float) -> float:
    """``log Dirichlet(x; alpha, ..., alpha)`` of a point ``x`` of the simplex (``-inf`` on its faces for
    ``alpha > 1``; the caller rejects points on a face for ``alpha < 1``)."""
    n = x.size
    total = math.lgamma(n * alpha) - n * math.lgamma(alpha)
    if alpha != 1.0:
        acc = 0.0
        for r in range(n):
            acc += np.log(x[r]) if x[r] > 0 else -np.inf
        total += (alpha - 1.0) * acc
    return total


@njit(**JIT)
def marks_ll(
    x: np.ndarray, idx: np.ndarray, sign: np.ndarray, slip: float, shrink: float = 1.0, r: int = -1, add: float = 0.0
) -> float:
    """``log P(marks | region weights)`` of a person's marks in the order made (``idx``, ``sign`` +1 matters,
    -1 not of interest), for the weights ``x * shrink`` with ``add`` more on region ``r`` (a scale move's
    proposal, without building it).

    "Matters" marks name regions as Plackett-Luce lists do (Luce 1959; Plackett 1975): each names one of the
    regions not named yet with probability in proportion to its share, ``x_r / (1 - shares named before)``. A
    region is called not of interest with probability ``exp(-n x_r)`` (1 for a region worth nothing, 1/e for
    one of average share). With probability ``slip`` a mark is made at random instead, which bounds what a
    wrong mark can cost."""
    n = x.size
    total = 0.0
    named = 0.0
    count = 0
    for m in range(idx.size):
        share = x[idx[m]] * shrink + (add if idx[m] == r else 0.0)
        if sign[m] > 0:
            left = max(1.0 - named, 1e-300)
            total += np.log(slip / (n - count) + (1.0 - slip) * min(share / left, 1.0))
            named += share
            count += 1
        else:
            total += np.log(slip + (1.0 - slip) * np.exp(-n * share))
    return total


@njit(**JIT)
def _tempered_ll(s: np.ndarray, temp: np.ndarray, beta: float) -> float:
    ll = 0.0
    for k in range(s.size):
        ll += temp[k] * _logsig(beta * s[k])
    return ll


@njit(**JIT)
def _hyper_moves(
    x: np.ndarray,
    s: np.ndarray,
    ll: float,
    temp: np.ndarray,
    lb: np.ndarray,
    la: np.ndarray,
    i: int,
    beta_free: bool,
    alpha_free: bool,
    beta_spread: float,
    rng: np.random.Generator,
) -> float:
    """Random-walk Metropolis moves of particle ``i``'s log beta and log concentration (priors: :func:`log_beta_prior`
    on :data:`BETA_RANGE`, log-uniform on :data:`CONCENTRATION_RANGE`, so the acceptance ratio is the likelihood
    ratio times the prior ratio, resp. the Dirichlet density ratio of its weights ``x``); the scores ``s`` are
    kept. Returns the new log-likelihood."""
    if beta_free:
        prop = lb[i] + HYPER_STEP * rng.standard_normal()
        if LOG_BETA_LO <= prop <= LOG_BETA_HI:
            llp = _tempered_ll(s, temp, np.exp(prop))
            prior = log_beta_prior(prop, beta_spread) - log_beta_prior(lb[i], beta_spread)
            if np.log(rng.random()) < llp - ll + prior:
                lb[i] = prop
                ll = llp
    if alpha_free:
        prop = la[i] + HYPER_STEP * rng.standard_normal()
        if LOG_ALPHA_LO <= prop <= LOG_ALPHA_HI:
            if np.log(rng.random()) < _log_dirichlet(x, np.exp(prop)) - _log_dirichlet(x, np.exp(la[i])):
                la[i] = prop
    return ll


@njit(**JIT)
def _scale_move(
    x: np.ndarray,
    r: int,
    col: np.ndarray,
    s: np.ndarray,
    sy: np.ndarray,
    ll: float,
    temp: np.ndarray,
    beta: float,
    alpha: float,
    marks: tuple[np.ndarray, np.ndarray, float, float],
    ml: float,
    rng: np.random.Generator,
) -> tuple[float, float]:
    """A Metropolis move of weight ``x[r]`` on the log scale, for a Dirichlet(alpha) prior with small ``alpha``,
    where hit-and-run chords shrink to nothing: with ``x = g / sum(g)``, ``g_j ~ Gamma(alpha)``, the total
    ``sum(g)`` is drawn from its exact conditional (``Gamma(n alpha)``, independent of ``x``) and ``log g_r``
    takes a Gaussian step. ``col[k]`` is cut ``k``'s entry for ``x[r]``; the scores ``s`` are updated in place.
    ``marks`` (marked regions, signs, slip, temperature) and ``ml``, their tempered log-likelihood now,
    enter the ratio. Returns the new log-likelihoods of the cuts and of the marks."""
    n = x.size
    total = rng.gamma(n * alpha)
    g = total * x[r]
    eps = SCALE_STEP * rng.standard_normal()
    delta = g * (np.exp(eps) - 1.0)
    new_total = total + delta
    for k in range(s.size):
        sy[k] = (total * s[k] + delta * col[k]) / new_total
    lly = _tempered_ll(sy, temp, beta)
    idx, sign, slip, mtemp = marks
    mly = mtemp * marks_ll(x, idx, sign, slip, total / new_total, r, delta / new_total) if idx.size else 0.0
    if np.log(rng.random()) < lly - ll + mly - ml + alpha * eps - delta:
        for j in range(n):
            x[j] *= total / new_total
        x[r] += delta / new_total
        s[:] = sy
        return lly, mly
    return ll, ml


@njit(**JIT)
def _metropolis(
    x: np.ndarray,
    y: np.ndarray,
    s: np.ndarray,
    sy: np.ndarray,
    ll: float,
    lly: float,
    alpha: float,
    dml: float,
    rng: np.random.Generator,
) -> bool:
    """Accept the hit-and-run proposal ``y`` (scores ``sy``, log-likelihood ``lly``) for ``x`` (``s``, ``ll``)
    with the Metropolis ratio of the tempered likelihood times the Dirichlet(alpha) prior (and ``dml``, the
    change of the marks' tempered log-likelihood); ``x`` and ``s`` take the proposal in place when it is
    accepted. Returns whether it was."""
    prior = _log_dirichlet(y, alpha) - _log_dirichlet(x, alpha) if alpha != 1.0 else 0.0
    if np.log(rng.random()) < lly - ll + dml + prior:
        x[:] = y
        s[:] = sy
        return True
    return False


@njit(**JIT)
def decay_moves(
    v: np.ndarray,
    c: np.ndarray,
    lb: np.ndarray,
    la: np.ndarray,
    cuts: np.ndarray,
    cut_ptr: np.ndarray,
    cut_regions: np.ndarray,
    region_ptr: np.ndarray,
    region_cuts: np.ndarray,
    temp: np.ndarray,
    beta_free: bool,
    alpha_free: bool,
    beta_spread: float,
    shared: float,
    steps: int,
    rng: np.random.Generator,
    mark_idx: np.ndarray,
    mark_sign: np.ndarray,
    mark_slip: float,
    mark_temp: float,
) -> None:
    """``steps`` rounds of (Gibbs update of one random region's decay, Metropolis hit-and-run move of the
    region weights) on every particle ``(v[i], c[i])``, invariant for the decay prior times
    ``prod_k sigmoid(beta d_k . w) ** temp[k]``, with particle ``i``'s ``beta = exp(lb[i])`` and Dirichlet
    concentration ``exp(la[i])`` of its region weights. ``cuts`` is ``(K, n_regions, n_gammas)``, with the
    index arrays of :func:`cut_structure`, so that each update reads only the cut entries that are not zero;
    ``shared <= 0`` means independent uniform decays. With ``beta_free`` / ``alpha_free`` each round also moves
    the particle's beta (prior :func:`log_beta_prior` with ``beta_spread``) / concentration; with the
    concentration free, also one region weight on the log scale. The person's marks on regions ``mark_idx``
    (``mark_sign`` +1 matters, -1 not of interest, in the order made) multiply the target by their likelihood
    to the power ``mark_temp`` (:func:`marks_ll`); the decays do not enter them."""
    N, R = v.shape
    K, _, G = cuts.shape
    marks = (mark_idx, mark_sign, mark_slip, mark_temp)
    s = np.empty(K)
    sy = np.empty(K)
    y = np.empty(R)
    u = np.empty(R)
    col = np.empty(K)
    logp = np.empty(G)
    counts = np.empty(G)
    for i in range(N):
        vi, ci = v[i], c[i]
        beta = np.exp(lb[i])
        ll = _decay_scores(vi, ci, cuts, cut_ptr, cut_regions, temp, beta, s)
        ml = mark_temp * marks_ll(vi, mark_idx, mark_sign, mark_slip) if mark_idx.size else 0.0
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
            alpha = np.exp(la[i])
            _hit_and_run(vi, y, u, rng)
            lly = _decay_scores(y, ci, cuts, cut_ptr, cut_regions, temp, beta, sy)
            mly = mark_temp * marks_ll(y, mark_idx, mark_sign, mark_slip) if mark_idx.size else 0.0
            if _metropolis(vi, y, s, sy, ll, lly, alpha, mly - ml, rng):
                ll, ml = lly, mly
            if alpha_free:
                for k in range(K):
                    col[k] = cuts[k, r, ci[r]]
                ll, ml = _scale_move(vi, r, col, s, sy, ll, temp, beta, alpha, marks, ml, rng)
            if beta_free or alpha_free:
                ll = _hyper_moves(vi, s, ll, temp, lb, la, i, beta_free, alpha_free, beta_spread, rng)
                beta = np.exp(lb[i])


@njit(**JIT)
def simplex_moves(
    x: np.ndarray,
    lb: np.ndarray,
    la: np.ndarray,
    cuts: np.ndarray,
    temp: np.ndarray,
    beta_free: bool,
    alpha_free: bool,
    beta_spread: float,
    steps: int,
    rng: np.random.Generator,
) -> None:
    """``steps`` Metropolis hit-and-run moves of every particle ``x[i]``, invariant for the Dirichlet prior of
    concentration ``exp(la[i])`` on the simplex times ``prod_k sigmoid(beta d_k . x) ** temp[k]`` with
    ``beta = exp(lb[i])``; ``cuts`` is ``(K, D)``. ``beta_free`` / ``alpha_free`` as for :func:`decay_moves`."""
    N, D = x.shape
    K = cuts.shape[0]
    y = np.empty(D)
    u = np.empty(D)
    s = np.empty(K)
    sy = np.empty(K)
    col = np.empty(K)
    no_marks = (np.empty(0, dtype=np.int64), np.empty(0), 0.5, 0.0)
    for i in range(N):
        xi = x[i]
        beta = np.exp(lb[i])
        for k in range(K):
            s[k] = np.dot(cuts[k], xi)
        ll = _tempered_ll(s, temp, beta)
        for _ in range(steps):
            alpha = np.exp(la[i])
            _hit_and_run(xi, y, u, rng)
            for k in range(K):
                sy[k] = np.dot(cuts[k], y)
            lly = _tempered_ll(sy, temp, beta)
            if _metropolis(xi, y, s, sy, ll, lly, alpha, 0.0, rng):
                ll = lly
            if alpha_free:
                r = int(rng.integers(0, D))
                for k in range(K):
                    col[k] = cuts[k, r]
                ll = _scale_move(xi, r, col, s, sy, ll, temp, beta, alpha, no_marks, 0.0, rng)[0]
            if beta_free or alpha_free:
                ll = _hyper_moves(xi, s, ll, temp, lb, la, i, beta_free, alpha_free, beta_spread, rng)
                beta = np.exp(lb[i])
