"""The cut polyhedron P(Q): the weight simplex intersected with the user's cuts (paper Section IV).

Weights live on the probability simplex ``{w >= 0, sum(w) = 1}`` over the ``D = n * |Gamma|`` basis functions.
A choice "T_a preferred over T_b" adds the cut ``d . w >= 0`` with ``d = phi(T_a) - phi(T_b)``.

Public API::

    P = Polytope(dim, cuts)            # cuts: sequence of feature-difference vectors d (d . w >= 0)
    P.feasible()                       # is P(Q) non-empty?
    P.minimize(c)                      # argmin_{w in P} c . w (HiGHS LP), or None if P is empty
    P.chebyshev_centre()               # (centre, radius) inside the simplex's affine hull, or None if empty
    P.sample(n, rng)                   # n points uniform in P by hit-and-run (Smith 1984)
    P.consistent()                     # a non-empty polytope from a maximal consistent subset of the cuts

Emptiness. A noisy person can answer inconsistently, so P(Q) may be empty. Nothing here raises on an empty
polytope: ``minimize`` and ``chebyshev_centre`` return ``None``, and :meth:`Polytope.consistent` gives the
polytope of a maximal consistent subset of the cuts (taken
newest first, so the latest answers win), which the learner uses for its estimate and its queries.

Geometry. Distances in the Chebyshev centre and hit-and-run are measured inside the hyperplane
``sum(w) = 1``: every constraint normal is projected onto ``{x : sum(x) = 0}`` first, so a radius is a true
in-simplex distance and a cut parallel to the all-ones vector (``d . w`` constant on the simplex) is handled
exactly (always satisfied, or it empties the polytope).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike
from scipy.optimize import linprog

from .._jit import JIT

#: Cuts with a projected norm below this carry no direction on the simplex.
_TINY = 1e-12
#: Independent hit-and-run chains of :meth:`Polytope.sample`.
CHAINS = 4
#: A polytope whose Chebyshev radius is below this is treated as having no interior (a cut through it is not valid).
RADIUS_TOL = 1e-9


class Polytope:
    """``P(Q) = {w : w >= 0, sum(w) = 1, d_k . w >= 0 for every cut d_k}``."""

    def __init__(self, dim: int, cuts: Sequence[Sequence[float]] | np.ndarray = ()) -> None:
        self.dim = int(dim)
        if self.dim < 1:
            raise ValueError(f"dimension must be at least 1, got {dim}")
        arr = np.asarray(cuts, dtype=float)
        if arr.size == 0:
            arr = np.zeros((0, self.dim))
        arr = arr.reshape(-1, self.dim) if arr.ndim != 2 else arr
        if arr.shape[1] != self.dim:
            raise ValueError(f"cuts have {arr.shape[1]} entries, the weight space has {self.dim}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("cuts must be finite numbers")
        self.cuts = arr
        self._centre: tuple[np.ndarray, float] | None | bool = False  # False = not computed yet

    def __len__(self) -> int:
        return len(self.cuts)

    # -- constraints as G w >= 0 (rows: simplex facets e_k, then cuts) --------------------------------------
    def _normals(self) -> np.ndarray:
        return np.vstack([np.eye(self.dim), self.cuts])

    def contains(self, w: ArrayLike, tol: float = 1e-9) -> bool:
        x = np.asarray(w, dtype=float)
        scale = max(1.0, float(np.abs(self.cuts).max(initial=0.0)))
        return bool(np.all(x >= -tol) and abs(x.sum() - 1) <= 1e-6 and np.all(self.cuts @ x >= -tol * scale))

    # -- linear programs ------------------------------------------------------------------------------------
    def minimize(self, c: ArrayLike) -> np.ndarray | None:
        """``argmin_{w in P} c . w`` by HiGHS (a vertex of P, Lemma 3 of the paper), or ``None`` if P is empty."""
        cost = np.asarray(c, dtype=float).reshape(self.dim)
        res = linprog(
            cost,
            A_ub=-self.cuts if len(self.cuts) else None,
            b_ub=np.zeros(len(self.cuts)) if len(self.cuts) else None,
            A_eq=np.ones((1, self.dim)),
            b_eq=[1.0],
            bounds=(0, None),
            method="highs",
        )
        if res.status != 0:
            return None
        return _clean(res.x)

    def chebyshev_centre(self) -> tuple[np.ndarray, float] | None:
        """The centre and radius of the largest ball (within ``sum(w) = 1``) inside P, or ``None`` if P is empty.

        This is the weight estimate shown to users of the paper's methods. Radius 0 means P has no interior.
        """
        if self._centre is not False:
            return self._centre  # type: ignore[return-value]
        D = self.dim
        G = self._normals()
        proj = G - G.mean(axis=1, keepdims=True)  # normals projected onto {sum = 0}
        norms = np.linalg.norm(proj, axis=1)
        # Cuts constant on the simplex: d . w = d_0 for every w. Satisfied or fatal, no ball constraint.
        flat = norms < _TINY * np.maximum(1.0, np.abs(G).max(axis=1))
        if np.any(flat & (G.mean(axis=1) < -_TINY)):
            self._centre = None
            return None
        keep = ~flat
        # variables (w, r): maximise r  s.t.  -G w + |proj G| r <= 0,  sum w = 1,  w free (w >= 0 is in G).
        A = np.hstack([-G[keep], norms[keep, None]])
        c = np.zeros(D + 1)
        c[-1] = -1.0
        res = linprog(
            c,
            A_ub=A,
            b_ub=np.zeros(A.shape[0]),
            A_eq=np.hstack([np.ones((1, D)), np.zeros((1, 1))]),
            b_eq=[1.0],
            bounds=[(None, None)] * D + [(0, 1.0)],
            method="highs",
        )
        if res.status != 0:
            self._centre = None
            return None
        w = _clean(res.x[:D])
        self._centre = (w, float(max(res.x[-1], 0.0)))
        return self._centre

    def feasible(self) -> bool:
        """Is P non-empty (possibly a single point)?"""
        return self.chebyshev_centre() is not None

    def has_interior(self) -> bool:
        cc = self.chebyshev_centre()
        return cc is not None and cc[1] > RADIUS_TOL

    # -- sampling -------------------------------------------------------------------------------------------
    def sample(
        self,
        n: int,
        rng: np.random.Generator,
        *,
        chains: int = CHAINS,
        burn: int | None = None,
        thin: int | None = None,
    ) -> np.ndarray:
        """``n`` points approximately uniform in P by hit-and-run (Smith 1984).

        ``chains`` independent chains start at the Chebyshev centre; each runs ``burn`` steps (default ``D^2``)
        before its first draw and ``thin`` steps (default ``D``) between draws, and the rows interleave the
        chains (row ``i`` from chain ``i % chains``). The defaults follow hit-and-run's mixing, of the order of
        ``D^2`` steps per independent draw: a single short chain is far from uniform (docs/research-notes.md,
        "The uniform sampler").

        Returns an ``(n, dim)`` array; an empty P gives shape ``(0, dim)``, a P without interior repeats its
        centre. Directions are Gaussian, projected onto ``sum = 0`` so every point stays on the simplex.
        """
        cc = self.chebyshev_centre()
        if cc is None:
            return np.zeros((0, self.dim))
        x, radius = cc
        if radius <= RADIUS_TOL or n <= 0:
            return np.repeat(x[None], max(n, 0), axis=0)
        D = self.dim
        burn = D * D if burn is None else int(burn)
        thin = D if thin is None else int(thin)
        if burn < 0 or thin < 1 or chains < 1:
            raise ValueError(f"hit-and-run needs burn >= 0, thin >= 1 and chains >= 1, got {burn}, {thin}, {chains}")
        out = _hit_and_run(
            np.ascontiguousarray(x), np.ascontiguousarray(self.cuts), int(n), int(chains), burn, thin, rng
        )
        return np.clip(out, 0.0, None)

    def consistent(self) -> Polytope:
        """A non-empty polytope: this one if it has an interior, else the cuts kept newest first while the
        polytope keeps an interior (a maximal consistent subset: the latest answers win)."""
        if self.has_interior() or len(self.cuts) == 0:
            return self
        kept: list[np.ndarray] = []
        for d in self.cuts[::-1]:
            trial = Polytope(self.dim, np.array(kept + [d]))
            if trial.has_interior():
                kept.append(d)
        return Polytope(self.dim, np.array(kept[::-1]) if kept else np.zeros((0, self.dim)))


def _clean(w: np.ndarray) -> np.ndarray:
    """Clip LP round-off (tiny negatives) and renormalise onto the simplex."""
    w = np.clip(np.asarray(w, dtype=float), 0.0, None)
    s = w.sum()
    return w / s if s > 0 else np.full(w.size, 1.0 / w.size)


@njit(**JIT)
def zero_sum_direction(u: np.ndarray, rng: np.random.Generator) -> None:
    """Fill ``u`` with a uniformly random unit direction in the simplex's plane (its entries sum to 0): the
    direction of a hit-and-run step, for the uniform sampler here and the posterior's moves."""
    n = u.size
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
    for r in range(n):
        u[r] /= norm


@njit(**JIT)
def _hit_and_run(
    x0: np.ndarray, cuts: np.ndarray, n: int, chains: int, burn: int, thin: int, rng: np.random.Generator
) -> np.ndarray:
    """``n`` hit-and-run draws in ``{w >= 0, sum w = 1, cuts @ w >= 0}`` from ``chains`` chains started at
    ``x0``: ``burn`` steps before a chain's first draw, ``thin`` between its draws; row ``i`` from chain
    ``i % chains``. A step moves to a uniform point of the chord through the current point along a Gaussian
    direction projected onto ``sum = 0`` (a degenerate chord leaves the point where it is)."""
    D = x0.size
    K = cuts.shape[0]
    out = np.empty((n, D))
    x = np.empty(D)
    u = np.empty(D)
    gx = np.empty(K)
    gu = np.empty(K)
    for chain in range(min(chains, n)):
        x[:] = x0
        for k in range(K):
            gx[k] = np.dot(cuts[k], x)
        row = chain
        t = 0
        while row < n:
            zero_sum_direction(u, rng)
            lo, hi = -np.inf, np.inf
            # constraints g . (x + s u) >= 0  <=>  s (g . u) >= -(g . x), for the facets e_r and the cuts
            for r in range(D):
                if u[r] > 1e-14:
                    lo = max(lo, -x[r] / u[r])
                elif u[r] < -1e-14:
                    hi = min(hi, -x[r] / u[r])
            for k in range(K):
                gu[k] = np.dot(cuts[k], u)
                if gu[k] > 1e-14:
                    lo = max(lo, -gx[k] / gu[k])
                elif gu[k] < -1e-14:
                    hi = min(hi, -gx[k] / gu[k])
            lo, hi = min(lo, 0.0), max(hi, 0.0)
            if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                s = lo + rng.random() * (hi - lo)
                for r in range(D):
                    x[r] += s * u[r]
                for k in range(K):
                    gx[k] += s * gu[k]
            t += 1
            if t >= burn and (t - burn) % thin == 0 and t > 0:
                out[row] = x
                row += chains
    return out
