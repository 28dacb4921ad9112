"""The compiled scoring of the default learner's candidate pool (:func:`core.learning.bayes.bayes_queries`).

A question scores a few hundred candidate queries on a few hundred posterior samples, and every score term
reads the same acceptance probabilities: the Boltzmann ``P(accept | w) = sigmoid(beta g)`` (the paper's
Definition 2) of each candidate's gain ``g`` over T_curr under each sample. These kernels compute them once,
in one pass over a candidate's gains, together with its expected improvement and its mutual information, and
keep them for the lookahead's product. They compute what the numpy definitions
:func:`core.learning.bayes.expected_improvement` and :func:`core.learning.paper.information` do (which other
callers keep using), without their temporaries and without computing the probabilities once per term.

Every element is computed as numpy computes it (``1 / (1 + exp(-x))`` is how scipy's ``expit`` computes the
logistic; the same libm ``exp`` and ``log2``) and every sum is added in numpy's order, so the scores are the
numpy definitions' bit for bit and no question changes (where numpy's ``log2`` is libm's: its AVX-512 builds
have their own, which may differ in the last bit).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._jit import JIT
from ..planning._compiled import pairwise_sum


@njit(**JIT)
def score_rows(
    gains: np.ndarray, betas: np.ndarray, scale: np.ndarray, p: np.ndarray, ei: np.ndarray, bits: np.ndarray
) -> None:
    """For each query ``c`` (a row of ``gains``, ``(C, M)``: its gain under each of M weight samples):

    * ``p[c, m] = sigmoid(betas[m] gains[c, m])``, the Boltzmann acceptance (Definition 2);
    * ``ei[c] = (1/M) sum_m gains[c, m] / scale[m] p[c, m]``, the expected improvement in units of each
      sample's ``scale`` (:func:`core.learning.bayes.expected_improvement`);
    * ``bits[c] = (1/M) sum_m sum_q P(q | w_m) log2(M P(q | w_m) / sum_m' P(q | w_m'))`` over both answers
      ``q``, the mutual information of Biyik et al. 2019, Eq. 4 (:func:`core.learning.paper.information`);
      a term whose probability is 0 counts 0.

    Each sum is numpy's (:func:`core.planning._compiled.pairwise_sum`, from numpy's identity 0) over the terms
    numpy would compute, so the results are those of the numpy definitions bit for bit."""
    C, M = gains.shape
    terms = np.empty(M)
    keep = np.empty(M)
    for c in range(C):
        pc = p[c]
        for m in range(M):
            g = gains[c, m]
            pm = 1.0 / (1.0 + np.exp(-(betas[m] * g)))  # scipy's expit, to the bit
            pc[m] = pm
            keep[m] = 1.0 - pm
            terms[m] = g / scale[m] * pm
        ei[c] = (0.0 + pairwise_sum(terms, 0, M)) / M
        total = 0.0
        for probs in (pc, keep):
            tot = 0.0 + pairwise_sum(probs, 0, M)
            for m in range(M):
                q = probs[m]
                terms[m] = q * np.log2(M * q / tot) if q > 0 else 0.0
            total = total + (0.0 + pairwise_sum(terms, 0, M))
        bits[c] = total / M


@njit(**JIT)
def improvement_rows(gains: np.ndarray, p: np.ndarray, scale: np.ndarray, ei: np.ndarray) -> None:
    """``ei[c] = (1/M) sum_m gains[c, m] / scale[m] p[c, m]``: the expected improvement of :func:`score_rows`
    again from its acceptance probabilities ``p``, for a new ``scale`` (after a polish raised some samples'
    best reward), without the exponentials."""
    C, M = gains.shape
    terms = np.empty(M)
    for c in range(C):
        for m in range(M):
            terms[m] = gains[c, m] / scale[m] * p[c, m]
        ei[c] = (0.0 + pairwise_sum(terms, 0, M)) / M


def per_sample(value: float | np.ndarray, M: int) -> np.ndarray:
    """A per-sample argument (a beta, a scale) as the kernels take it: ``M`` contiguous floats."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (M,)))


def scores(
    gains: np.ndarray, betas: float | np.ndarray, scale: float | np.ndarray = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`score_rows` of gains of any shape ``(..., M)``: the acceptance probabilities (the gains' shape),
    the expected improvements and the information (bits) (one per query, shape ``gains.shape[:-1]``)."""
    g = np.asarray(gains, dtype=np.float64)
    M = g.shape[-1]
    rows = np.ascontiguousarray(g.reshape(-1, M))
    p = np.empty_like(rows)
    ei, bits = np.empty(len(rows)), np.empty(len(rows))
    score_rows(rows, per_sample(betas, M), per_sample(scale, M), p, ei, bits)
    return p.reshape(g.shape), ei.reshape(g.shape[:-1]), bits.reshape(g.shape[:-1])


def warm_up() -> None:
    """Compile (or load) the kernels for the argument types a question passes them."""
    gains = np.array([[0.1, -0.2, 0.0], [0.0, 0.0, 0.3]])
    _, ei, _ = scores(gains, np.full(3, 20.0), np.ones(3))
    p = np.full(gains.shape, 0.5)
    improvement_rows(gains, p, np.ones(3), ei)
