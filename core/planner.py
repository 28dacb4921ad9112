"""GTOP solvers (paper Section III-B, Algorithm 1), registered by name.

Public API::

    plan = solve(scenario, w, solver="default", seed=0)   # -> Plan
    plan.tours, plan.lengths, plan.reward
    plan = best_of(scenario, w, solver="default", seeds=4)   # multi-start: the best of seeds 0..3

Every solver plans the fleet for feature weights ``w`` (length ``n * |Gamma|``, ``w >= 0``). All of them use
the same data: the scenario's distance matrix and the marginal-gain table of :func:`core.features.gain_table`,
so the reward of inserting a vertex of region ``i`` when the fleet already visits it ``c`` times is
``gain[i, c]``.

Solvers:

``greedy``
    The paper's Algorithm 1: robots planned one after another, the visit counts of earlier robots carried
    over; each single-robot step is the generalized cost-benefit greedy of Zhang & Vorobeychik (AAAI 2016):
    repeatedly insert the vertex with the best marginal reward / marginal length ratio at its cheapest
    position while the budget holds, then keep the better of that tour and the best single-vertex tour.

``local`` (fast mode, a few ms on the 17-zone scenario)
    The greedy, then one descent of the fleet local search (:class:`_Fleet`) to a local optimum: 2-opt and
    or-opt within tours, cheapest insertion, replacement of a visited vertex by an unvisited one, relocation
    and exchange between robots, dropping visits worth nothing. Deterministic.

``ils`` = ``default``
    Iterated local search from the ``local`` result (:func:`ils`). Options ``iterations=`` (default 300;
    deterministic per ``seed``) and ``time_limit=`` (seconds, an extra cap). ``iterations=10`` to ``30`` is a
    middle setting between ``local`` and the full search.

``exact``
    A MILP solved by HiGHS (:func:`exact`) for small instances (up to ``EXACT_MAX_VERTICES`` robot-vertex
    copies by default); the reference the tests check the heuristics against.

Every solver returns tours within budget (``BUDGET_RTOL``), each location at most once per robot, only
locations in the robot's access set, and empty tours for robots that cannot reach the end depot.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

import numpy as np

from .features import features, gain_table, tour_lengths
from .scenario import Scenario

#: Slack on budget comparisons, relative to the budget, so float round-off never rejects a tight tour.
BUDGET_RTOL = 1e-9


@dataclass(frozen=True)
class Plan:
    """A set of tours, one per robot, with its lengths and reward under the weights it was planned for."""

    tours: tuple[np.ndarray, ...]
    lengths: np.ndarray
    reward: float
    solver: str

    def features(self, scenario: Scenario) -> np.ndarray:
        return features(scenario, self.tours)


class Solver(Protocol):
    def __call__(self, scenario: Scenario, w: np.ndarray, *, seed: int = 0, **options: object) -> list[np.ndarray]: ...


SOLVERS: dict[str, Solver] = {}


def register_solver(name: str) -> Callable[[Solver], Solver]:
    """Register a solver under ``name`` so experiments, the CLI and the app pick it by string."""

    def deco(fn: Solver) -> Solver:
        SOLVERS[name] = fn
        return fn

    return deco


def solve(scenario: Scenario, w: np.ndarray, solver: str = "default", *, seed: int = 0, **options: object) -> Plan:
    """Plan the fleet's tours for weights ``w`` with the named solver."""
    try:
        fn = SOLVERS[solver]
    except KeyError:
        raise ValueError(f"unknown solver {solver!r}; choose one of {sorted(SOLVERS)}") from None
    w = np.asarray(w, dtype=float).reshape(-1)
    if w.shape != (scenario.n_features,):
        raise ValueError(f"w has {w.size} entries, the scenario has {scenario.n_features} features")
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite and non-negative")
    tours = [np.asarray(t, dtype=np.int64) for t in fn(scenario, w, seed=seed, **options)]
    return Plan(
        tours=tuple(tours),
        lengths=tour_lengths(scenario, tours),
        reward=float(features(scenario, tours) @ w),
        solver=solver,
    )


def best_of(scenario: Scenario, w: np.ndarray, solver: str = "default", *, seeds: int = 1, **options: object) -> Plan:
    """The best of ``seeds`` independent runs of ``solver`` (seeds ``0 .. seeds - 1``), by reward.

    A multi-start for a randomised solver: one iterated local search now and then stalls in a local optimum
    some 20 % below what another seed finds for the same weights (docs/experiments.md, "How good is T*?").
    Ties keep the lowest seed, so ``seeds=1`` is ``solve(..., seed=0)`` and more seeds never give a worse plan.
    """
    if int(seeds) < 1:
        raise ValueError(f"seeds must be at least 1, got {seeds}")
    best = solve(scenario, w, solver, seed=0, **options)
    for s in range(1, int(seeds)):
        plan = solve(scenario, w, solver, seed=s, **options)
        if plan.reward > best.reward * (1 + _EPS) + _EPS:
            best = plan
    return best


def check_feasible(scenario: Scenario, tours: Sequence[np.ndarray]) -> None:
    """Raise ``AssertionError`` unless the tours respect budgets, access sets and visit vertices at most once.

    An empty tour (the robot is not used) is always feasible.
    """
    assert len(tours) == scenario.n_robots, f"{len(tours)} tours for {scenario.n_robots} robots"
    lengths = tour_lengths(scenario, tours)
    for k, t in enumerate(tours):
        t = np.asarray(t, dtype=np.int64)
        assert len(np.unique(t)) == len(t), f"robot {k} visits a vertex twice"
        assert np.all((t >= 0) & (t < scenario.n_points)), f"robot {k} visits a node that is not a location"
        assert np.all(scenario.access[k, t]), f"robot {k} visits a location outside its vertex set"
        # An empty tour is a robot that stays put: feasible even when start -> end alone exceeds its budget
        # (Chao's TOP instances with best-known value 0 have no other feasible tour).
        assert t.size == 0 or lengths[k] <= scenario.budgets[k] * (1 + BUDGET_RTOL) + 1e-9, (
            f"robot {k}: length {lengths[k]} exceeds budget {scenario.budgets[k]}"
        )


# -- the paper's greedy (Algorithm 1 with generalized cost-benefit single-robot steps) -----------------------
def _gcb_single(
    dist: np.ndarray,
    start: int,
    end: int,
    budget: float,
    allowed: np.ndarray,
    region: np.ndarray,
    gain: np.ndarray,
    psi: np.ndarray,
) -> tuple[list[int], float]:
    """One robot's generalized cost-benefit greedy given the fleet's visit counts ``psi`` (not modified).

    Returns the tour (location indices) and its length. Insertion costs are evaluated for all candidate
    vertices and all tour positions at once: ``(positions x candidates)`` numpy arrays.
    """
    limit = budget * (1 + BUDGET_RTOL) + 1e-12
    psi0, psi = psi, psi.copy()
    tour = [start, end]
    length = float(dist[start, end])
    cand = np.flatnonzero(allowed)
    if cand.size == 0 or length > limit:
        return [], length
    while cand.size:
        seq = np.asarray(tour)
        a, b = seq[:-1], seq[1:]
        extra = dist[a][:, cand] + dist[cand][:, b].T - dist[a, b][:, None]  # (positions, candidates)
        pos = extra.argmin(axis=0)
        cost = extra[pos, np.arange(cand.size)]
        g = gain[region[cand], psi[region[cand]]]
        ok = (length + cost <= limit) & (g > 0)
        if not ok.any():
            break
        ratio = np.where(ok, g / np.maximum(cost, 1e-12), -np.inf)
        best = int(ratio.argmax())
        v = int(cand[best])
        tour.insert(int(pos[best]) + 1, v)
        length += float(cost[best])
        psi[region[v]] += 1
        cand = np.delete(cand, best)
    inner = tour[1:-1]
    # Generalized cost-benefit: compare with the best single vertex (its guarantee needs this step).
    single = np.flatnonzero(allowed)
    single_len = dist[start, single] + dist[single, end]
    single_gain = np.where(single_len <= limit, gain[region[single], psi0[region[single]]], -np.inf)
    greedy_gain = _tour_gain(inner, region, gain, psi0)
    if single.size and single_gain.max() > greedy_gain + 1e-12:
        v = int(single[single_gain.argmax()])
        return [v], float(dist[start, v] + dist[v, end])
    return inner, length


def _tour_gain(tour: list[int], region: np.ndarray, gain: np.ndarray, psi: np.ndarray) -> float:
    """Marginal reward of adding ``tour`` to visit counts ``psi``."""
    total, p = 0.0, psi.copy()
    for v in tour:
        total += gain[region[v], p[region[v]]]
        p[region[v]] += 1
    return total


@register_solver("greedy")
def greedy(scenario: Scenario, w: np.ndarray, *, seed: int = 0, order: Sequence[int] | None = None, **_: object) -> list[np.ndarray]:
    """The paper's Algorithm 1 (sequential single-robot GCB greedy). Deterministic; ``seed`` is unused."""
    gain = gain_table(scenario, w)
    region = scenario.point_region
    psi = np.zeros(scenario.n_regions, dtype=np.int64)
    tours: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * scenario.n_robots
    for k in order if order is not None else range(scenario.n_robots):
        tour, _ = _gcb_single(
            scenario.dist, scenario.start_node, scenario.end_node, float(scenario.budgets[k]),
            scenario.access[k], region, gain, psi,
        )
        tours[k] = np.asarray(tour, dtype=np.int64)
        if tour:
            np.add.at(psi, region[tours[k]], 1)
    return tours




# -- local search over the whole fleet -------------------------------------------------------------------------
#: Improvements smaller than this (relative) are treated as ties, so float noise never makes the search cycle.
_EPS = 1e-9

#: Upper-triangle masks ``j >= i + 2`` for the vectorised 2-opt, cached by tour size.
_TRIU2: dict[int, np.ndarray] = {}


def _triu2(n: int) -> np.ndarray:
    m = _TRIU2.get(n)
    if m is None:
        m = _TRIU2[n] = np.triu(np.ones((n, n), dtype=bool), k=2)
    return m


_SEGMENTS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _segments(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Start positions and lengths (1-3) of every or-opt segment of inner vertices in a sequence of ``n``."""
    hit = _SEGMENTS.get(n)
    if hit is None:
        ps, ls = [], []
        for L in (1, 2, 3):
            p = np.arange(1, n - L)
            ps.append(p)
            ls.append(np.full(p.size, L))
        hit = _SEGMENTS[n] = (np.concatenate(ps), np.concatenate(ls))
    return hit


class _Fleet:
    """Mutable fleet state for the local search: tours, lengths, fleet visit counts, per-robot membership.

    The objective is the submodular reward: it depends on the tours only through the fleet's visit counts
    ``psi``, so the marginal value of one more visit of region ``i`` is ``gain[i, psi_i]`` and the value of a
    robot's last visit there is ``gain[i, psi_i - 1]`` (the gain rows are non-increasing). Every move is
    evaluated for all candidates at once with numpy ``(positions x candidates)`` arrays; the only Python
    loops are over robots and over accepted moves. Distances must be symmetric (Euclidean, haversine).
    """

    def __init__(self, scenario: Scenario, gain: np.ndarray, tours: Sequence[Sequence[int]]) -> None:
        self.d = np.asarray(scenario.dist)
        self.s, self.t = scenario.start_node, scenario.end_node
        self.region = scenario.point_region
        self.gain = gain
        self.cum = np.hstack([np.zeros((gain.shape[0], 1)), np.cumsum(gain, axis=1)])
        self.m = scenario.n_robots
        self.limit = scenario.budgets * (1 + BUDGET_RTOL) + 1e-12
        # A location that start -> v -> end alone does not fit can be in no tour (the distances are a metric):
        # dropping it from the candidates is exact and makes every move cheaper under tight budgets.
        reach = self.d[self.s, : scenario.n_points] + self.d[: scenario.n_points, self.t]
        self.access = scenario.access & (reach[None, :] <= self.limit[:, None])
        self.tours: list[list[int]] = [[] for _ in range(self.m)]
        self.len = np.zeros(self.m)
        self.on = np.zeros((self.m, scenario.n_points), dtype=bool)
        self.psi = np.zeros(scenario.n_regions, dtype=np.int64)
        self._ins: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None] = [None] * self.m
        self._seq: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * self.m
        for k, t in enumerate(tours):
            self.set_tour(k, [int(v) for v in t])

    # -- bookkeeping ------------------------------------------------------------------------------------------
    def seq(self, k: int) -> np.ndarray:
        """Tour ``k`` with its depots, as an array (cached until the tour changes; do not modify)."""
        return self._seq[k]

    def set_tour(self, k: int, tour: list[int]) -> None:
        old = self.tours[k]
        if old:
            np.subtract.at(self.psi, self.region[old], 1)
            self.on[k, old] = False
        self.tours[k] = tour
        if tour:
            np.add.at(self.psi, self.region[tour], 1)
            self.on[k, tour] = True
        seq = self._seq[k] = np.array([self.s, *tour, self.t], dtype=np.int64)
        # Recomputed from scratch (not from move deltas) so the stored length is exactly what is reported.
        self.len[k] = float(self.d[seq[:-1], seq[1:]].sum())
        self._ins[k] = None

    def insert_vertex(self, k: int, p: int, v: int) -> None:
        """Insert location ``v`` at position ``p`` of tour ``k``, updating the caches incrementally.

        Same result as :meth:`set_tour` with the longer tour (the length is still summed afresh), but the
        insertion-cost matrix only loses ``v``'s column and swaps the split edge's row for two new rows.
        """
        hit = self._ins[k]
        seq = self._seq[k]
        a, b = int(seq[p]), int(seq[p + 1])
        self.tours[k].insert(p, v)
        self.psi[self.region[v]] += 1
        self.on[k, v] = True
        seq = self._seq[k] = np.concatenate((seq[: p + 1], (v,), seq[p + 1 :]))
        self.len[k] = float(self.d[seq[:-1], seq[1:]].sum())
        if hit is None:
            return
        cand, _, _, extra = hit
        d = self.d
        r1 = d[a, cand] + d[cand, v] - d[a, v]
        r2 = d[v, cand] + d[cand, b] - d[v, b]
        keep = cand != v
        cand = cand[keep]
        extra = np.concatenate((extra[:p], r1[None], r2[None], extra[p + 1 :]))[:, keep]
        pos = extra.argmin(axis=0) if cand.size else np.empty(0, dtype=np.int64)
        self._ins[k] = (cand, pos, extra[pos, np.arange(cand.size)], extra)

    def value(self) -> float:
        return float(self.cum[np.arange(self.psi.size), self.psi].sum())

    def snapshot(self) -> list[list[int]]:
        return [list(t) for t in self.tours]

    def restore(self, tours: list[list[int]]) -> None:
        for k, t in enumerate(tours):
            self.set_tour(k, list(t))

    def next_gain(self) -> np.ndarray:
        """``(L,)`` reward of one more visit at each location, given the fleet's current counts."""
        return self.gain[self.region, self.psi[self.region]]

    def insertion_costs(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Insertion of every location robot ``k`` may still visit: (candidates, cheapest position, its cost,
        the ``(edges, candidates)`` cost matrix). Cached until tour ``k`` changes (no other robot matters)."""
        hit = self._ins[k]
        if hit is None:
            cand = np.flatnonzero(self.access[k] & ~self.on[k])
            seq = self.seq(k)
            a, b = seq[:-1], seq[1:]
            extra = self.d[a[:, None], cand] + self.d[cand[:, None], b].T - self.d[a, b][:, None]
            pos = extra.argmin(axis=0) if cand.size else np.empty(0, dtype=np.int64)
            hit = self._ins[k] = (cand, pos, extra[pos, np.arange(cand.size)], extra)
        return hit

    # -- moves that raise the reward --------------------------------------------------------------------------
    def insert(self, dirty: set[int], rng: np.random.Generator | None = None, noise: float = 0.0) -> bool:
        """Cheapest insertions, best reward / extra length ratio over the whole fleet first, while any fits.

        With ``rng`` the ratios are multiplied by uniform noise in ``[1 - noise, 1 + noise]`` (diversification
        for the iterated local search; the descent itself inserts without noise).
        """
        changed = False
        parts = [self.insertion_costs(k) for k in range(self.m)]
        while True:
            # All robots' candidates in one array, so each insertion costs a handful of numpy calls.
            sizes = [q[0].size for q in parts]
            cand = np.concatenate([q[0] for q in parts])
            if not cand.size:
                return changed
            slack = np.repeat(self.limit - self.len, sizes)
            cost = np.concatenate([q[2] for q in parts])
            r = self.region[cand]
            g = self.gain[r, self.psi[r]]
            ok = (g > 0) & (cost <= slack)
            if not ok.any():
                return changed
            ratio = g / np.maximum(cost, 1e-12)
            if rng is not None:
                ratio = ratio * rng.uniform(1 - noise, 1 + noise, size=ratio.size)
            j = int(np.where(ok, ratio, -np.inf).argmax())
            for k, size in enumerate(sizes):  # which robot's block holds j
                if j < size:
                    break
                j -= size
            self.insert_vertex(k, int(parts[k][1][j]), int(parts[k][0][j]))
            parts[k] = self.insertion_costs(k)
            dirty.add(k)
            changed = True

    def replace(self, dirty: set[int]) -> bool:
        """Best swap of a visited vertex for an unvisited one (same robot) that raises the reward and fits.

        The unvisited vertex goes to its cheapest position in the tour without the removed one: the
        cheapest of the merged edge and of the three cheapest original edges, two of which may touch the
        removed vertex.
        """
        best_delta, best = _EPS * max(1.0, abs(self.value())), None
        g_all = self.next_gain()
        for k in range(self.m):
            tour = self.tours[k]
            if not tour:
                continue
            cand, _, _, ins = self.insertion_costs(k)  # ins: (edges, cand)
            if not cand.size:
                continue
            seq = self.seq(k)
            d = self.d
            n_e = ins.shape[0]
            top = min(3, n_e)
            idx3 = np.argpartition(ins, top - 1, axis=0)[:top] if n_e > top else np.broadcast_to(np.arange(n_e)[:, None], (n_e, cand.size))
            val3 = np.take_along_axis(ins, idx3, axis=0)
            p = np.arange(1, len(seq) - 1)  # positions of the inner vertices in seq
            u = seq[p]
            prev, nxt = seq[p - 1], seq[p + 1]
            rem = d[prev, u] + d[u, nxt] - d[prev, nxt]
            # edges p - 1 and p touch u: exclude them
            excl = (idx3[None] == (p - 1)[:, None, None]) | (idx3[None] == p[:, None, None])
            other = np.where(excl, np.inf, val3[None]).min(axis=1)  # (P, cand)
            merged = d[prev[:, None], cand] + d[cand[:, None], nxt].T - d[prev, nxt][:, None]
            cost = np.minimum(other, merged)
            new_len = self.len[k] - rem[:, None] + cost
            ru, rc = self.region[u], self.region[cand]
            same = ru[:, None] == rc[None, :]
            loss = self.gain[ru, self.psi[ru] - 1]
            gv = np.where(same, self.gain[rc[None, :], self.psi[rc][None, :] - 1], g_all[cand][None, :])
            delta = np.where(new_len <= self.limit[k], gv - loss[:, None], -np.inf)
            i, j = np.unravel_index(int(delta.argmax()), delta.shape)
            if delta[i, j] > best_delta:
                best_delta, best = float(delta[i, j]), (k, int(i), int(cand[j]))
        if best is None:
            return False
        k, i, v = best
        tour = self.tours[k].copy()
        del tour[i]
        self.set_tour(k, tour)
        cand, pos, _, _ = self.insertion_costs(k)
        self.insert_vertex(k, int(pos[np.searchsorted(cand, v)]), v)
        dirty.add(k)
        return True

    def drop_useless(self, dirty: set[int]) -> bool:
        """Remove visits whose region's last visit adds nothing (zero gain): same reward, shorter tours.

        Visits are dropped one at a time, re-reading the count, so a region keeps every visit that counts.
        """
        changed = False
        for k in range(self.m):
            tour = self.tours[k]
            r = self.region[tour]
            if not tour or np.all(self.gain[r, self.psi[r] - 1] > 0):
                continue
            psi = self.psi.copy()
            keep = []
            for v in tour:
                rv = self.region[v]
                if self.gain[rv, psi[rv] - 1] <= 0:
                    psi[rv] -= 1  # dropped: the region's remaining visits are read with one fewer
                else:
                    keep.append(v)
            self.set_tour(k, keep)
            dirty.add(k)
            changed = True
        return changed

    # -- moves that keep the reward and shorten the fleet ------------------------------------------------------
    def shorten(self, k: int) -> bool:
        """2-opt (Croes 1958) and or-opt (Or 1976, segments of 1-3, both orientations) to a local optimum."""
        changed = False
        d = self.d
        while True:
            seq = self.seq(k)
            n = len(seq)
            if n < 4:
                return changed
            a, b = seq[:-1], seq[1:]
            e = d[a, b]
            tol = _EPS * max(1.0, self.len[k])
            # 2-opt: replace edges (a_i, b_i), (a_j, b_j) by (a_i, a_j), (b_i, b_j), reversing b_i..a_j.
            delta = d[a[:, None], a] + d[b[:, None], b] - e[:, None] - e[None, :]
            delta = np.where(_triu2(n - 1), delta, 0.0)
            ij = int(delta.argmin())
            best2 = float(delta.flat[ij])
            # or-opt: move seq[p .. p+L-1] between seq[q], seq[q+1] elsewhere, possibly reversed; all segment
            # lengths L = 1..3 in one (edges x segments) array.
            P_, L_ = _segments(n)
            first, last, prev, nxt = seq[P_], seq[P_ + L_ - 1], seq[P_ - 1], seq[P_ + L_]
            rem = d[prev, first] + d[last, nxt] - d[prev, nxt]
            fwd = d[a[:, None], first] + d[last[:, None], b].T - e[:, None]
            rev = d[a[:, None], last] + d[first[:, None], b].T - e[:, None]
            q = np.arange(n - 1)[:, None]
            valid = (q < P_ - 1) | (q > P_ + L_ - 1)
            dl = np.where(valid, np.minimum(fwd, rev) - rem, 0.0)
            j = int(dl.argmin())
            best_or = float(dl.flat[j])
            qi, pi = divmod(j, dl.shape[1])
            arg_or = (int(L_[pi]), int(P_[pi]), int(qi), bool(rev[qi, pi] < fwd[qi, pi]))
            if min(best2, best_or) >= -tol:
                return changed
            s = seq.tolist()
            if best2 <= best_or:
                i, j = divmod(ij, n - 1)
                s[i + 1 : j + 1] = s[i + 1 : j + 1][::-1]
            else:
                L, p0, q0, reverse = arg_or
                seg = s[p0 : p0 + L]
                if reverse:
                    seg = seg[::-1]
                rest = s[:p0] + s[p0 + L :]
                at = q0 + 1 if q0 < p0 else q0 + 1 - L
                s = rest[:at] + seg + rest[at:]
            self.set_tour(k, s[1:-1])
            changed = True

    def move_between(self, dirty: set[int]) -> bool:
        """Best relocation of a vertex to another robot, or exchange of two robots' vertices, that shortens
        the fleet's total length and keeps both tours within budget (frees budget for later insertions)."""
        d = self.d
        best_delta, best = 0.0, None
        seqs = [self.seq(k) for k in range(self.m)]
        for k in range(self.m):
            if not self.tours[k]:
                continue
            sk = seqs[k]
            p = np.arange(1, len(sk) - 1)
            u, prev, nxt = sk[p], sk[p - 1], sk[p + 1]
            rem = d[prev, u] + d[u, nxt] - d[prev, nxt]
            tol = _EPS * max(1.0, float(self.len.sum()))
            for l in range(self.m):
                if l == k:
                    continue
                sl = seqs[l]
                a, b = sl[:-1], sl[1:]
                movable = self.access[l, u] & ~self.on[l, u]
                if movable.any():
                    # relocate u from k into l
                    ins = (d[a[:, None], u] + d[u[:, None], b].T - d[a, b][:, None]).min(axis=0)
                    delta = np.where(movable & (self.len[l] + ins <= self.limit[l]), ins - rem, np.inf)
                    i = int(delta.argmin())
                    if delta[i] < best_delta - tol:
                        best_delta, best = float(delta[i]), ("move", k, l, int(i), None)
                if l > k and self.tours[l]:
                    # exchange u (in k) and v (in l), each taking the other's place
                    q = np.arange(1, len(sl) - 1)
                    v, lprev, lnxt = sl[q], sl[q - 1], sl[q + 1]
                    ok = (self.access[k][v][None, :] & ~self.on[k][v][None, :]) & (self.access[l][u] & ~self.on[l][u])[:, None]
                    if not ok.any():
                        continue
                    dk = d[prev[:, None], v] + d[v[:, None], nxt].T - (d[prev, u] + d[u, nxt])[:, None]
                    dl_ = d[u[:, None], lprev] + d[u[:, None], lnxt] - (d[lprev, v] + d[v, lnxt])[None, :]
                    fits = ok & (self.len[k] + dk <= self.limit[k]) & (self.len[l] + dl_ <= self.limit[l])
                    tot = np.where(fits, dk + dl_, np.inf)
                    ij = int(tot.argmin())
                    if tot.flat[ij] < best_delta - tol:
                        i, j = np.unravel_index(ij, tot.shape)
                        best_delta, best = float(tot.flat[ij]), ("swap", k, l, int(i), int(j))
        if best is None:
            return False
        kind, k, l, i, j = best
        tk = self.tours[k].copy()
        if kind == "move":
            v = tk.pop(i)
            self.set_tour(k, tk)
            cand, pos, _, _ = self.insertion_costs(l)
            self.insert_vertex(l, int(pos[np.searchsorted(cand, v)]), v)
        else:
            tl = self.tours[l].copy()
            tk[i], tl[j] = tl[j], tk[i]
            self.set_tour(k, tk)
            self.set_tour(l, tl)
        dirty.update((k, l))
        return True

    # -- the descent ----------------------------------------------------------------------------------------------
    def descend(self) -> None:
        """Apply improving moves until none is left: a local optimum for all the neighbourhoods above.

        Each accepted move raises the reward, or keeps it and shortens a tour, so the descent terminates.
        """
        dirty = set(range(self.m))
        self.drop_useless(dirty)
        while True:
            for k in sorted(dirty):
                self.shorten(k)
            dirty.clear()
            if self.insert(dirty):
                continue
            if self.replace(dirty) or self.move_between(dirty):
                continue
            return

    def perturb(self, rng: np.random.Generator, strength: int, noise: float, reseed: float) -> None:
        """Remove a random run of ``strength`` consecutive vertices from every tour (Vansteenwegen et al. 2009),
        then refill with noisy cheapest insertions so the search does not rebuild the same tours."""
        dirty: set[int] = set()
        for k in range(self.m):
            tour = self.tours[k]
            if not tour:
                continue
            size = min(strength, len(tour))
            at = int(rng.integers(0, len(tour) - size + 1))
            self.set_tour(k, tour[:at] + tour[at + size :])
        if reseed > 0 and rng.random() < reseed:
            # Rebuild one robot's tour around a random seed vertex: moves the search to other areas, which a
            # ratio-driven refill alone rarely does when budgets are tight.
            k = int(rng.integers(self.m))
            self.set_tour(k, [])
            cand, _, cost, _ = self.insertion_costs(k)
            ok = cand[(self.next_gain()[cand] > 0) & (self.len[k] + cost <= self.limit[k])]
            if ok.size:
                self.set_tour(k, [int(rng.choice(ok))])
        if noise > 0:
            self.insert(dirty, rng, noise)


def _better(value: float, length: float, best_value: float, best_length: float) -> bool:
    tol = _EPS * max(1.0, abs(best_value))
    return value > best_value + tol or (value >= best_value - tol and length < best_length * (1 - _EPS))


@register_solver("local")
def local(scenario: Scenario, w: np.ndarray, *, seed: int = 0, **_: object) -> list[np.ndarray]:
    """Fast mode: the paper's greedy, then one descent of the fleet local search to a local optimum.

    Deterministic (``seed`` unused). Neighbourhoods: 2-opt and or-opt within tours, cheapest insertion of
    unvisited vertices, replacement of a visited vertex by an unvisited one, relocation and exchange of
    vertices between robots, and removal of visits with zero marginal reward.
    """
    fleet = _Fleet(scenario, gain_table(scenario, w), greedy(scenario, w))
    fleet.descend()
    return [np.asarray(t, dtype=np.int64) for t in fleet.tours]


@register_solver("ils")
def ils(
    scenario: Scenario,
    w: np.ndarray,
    *,
    seed: int = 0,
    iterations: int = 300,
    time_limit: float | None = None,
    cpu_time_limit: float | None = None,
    max_strength: int | None = None,
    restart_every: int = 50,
    noise: float = 0.3,
    reseed: float = 0.1,
    accept: float | None = 0.035,
    **_: object,
) -> list[np.ndarray]:
    """Iterated local search (Lourenco, Martin & Stuetzle 2003) over the fleet, started from the greedy.

    Start: the paper's greedy, then :meth:`_Fleet.descend` (the ``local`` solver). Each iteration perturbs
    the current solution and descends again:

    - remove a random run of ``strength`` consecutive vertices from every tour (the shake of Vansteenwegen,
      Souffriau, Vanden Berghe & Van Oudheusden, Comput. Oper. Res. 2009, with a random start);
    - with probability ``reseed``, empty one random robot's tour and restart it from one random vertex;
    - refill by cheapest insertion with the reward / length ratios multiplied by uniform noise in
      ``[1 - noise, 1 + noise]``, so the refill does not rebuild the tours just removed.

    ``strength`` grows by one after each iteration that does not improve the best solution and returns to 1
    on an improvement or past ``max_strength`` (default: locations / (3 x robots), at least 2). The search
    continues from the new local optimum unless it is more than ``accept`` (relative) worse than the best or
    ``restart_every`` iterations passed without improvement; then it continues from the best.

    Options: ``iterations`` (the budget; the result is deterministic for a given ``seed``), ``time_limit``
    (wall-clock seconds) and ``cpu_time_limit`` (CPU seconds of this process, which do not count time spent
    waiting for a core on a shared machine): extra caps; when one binds the result depends on the machine.
    """
    import time

    if not 0.0 <= noise < 1.0:
        raise ValueError(f"ils: noise must lie in [0, 1), got {noise}")
    if not 0.0 <= reseed <= 1.0:
        raise ValueError(f"ils: reseed is a probability in [0, 1], got {reseed}")
    t0, c0 = time.perf_counter(), time.process_time()
    fleet = _Fleet(scenario, gain_table(scenario, w), greedy(scenario, w))
    fleet.descend()
    best, best_val, best_len = fleet.snapshot(), fleet.value(), float(fleet.len.sum())
    rng = np.random.default_rng(seed)
    cap = max_strength or max(2, scenario.n_points // (3 * scenario.n_robots))
    strength, stale = 1, 0
    caps = [(clock, clock_start, limit) for clock, clock_start, limit in
            ((time.perf_counter, t0, time_limit), (time.process_time, c0, cpu_time_limit)) if limit is not None]
    longest = [0.0] * len(caps)
    last = [clock() for clock, _, _ in caps]
    for _it in range(int(iterations)):
        stop = False
        for i, (clock, start, limit) in enumerate(caps):
            now = clock()
            longest[i], last[i] = max(longest[i], now - last[i]), now
            # Stop when one more iteration as long as the longest so far would end past the limit.
            stop |= now - start + longest[i] > limit
        if stop:
            break
        fleet.perturb(rng, strength, noise, reseed)
        fleet.descend()
        val, length = fleet.value(), float(fleet.len.sum())
        if _better(val, length, best_val, best_len):
            best, best_val, best_len = fleet.snapshot(), val, length
            strength, stale = 1, 0
        else:
            stale += 1
            strength = strength + 1 if strength < cap else 1
            if (restart_every and stale % restart_every == 0) or (accept is not None and val < best_val * (1 - accept)):
                fleet.restore(best)
    return [np.asarray(t, dtype=np.int64) for t in best]


SOLVERS["default"] = ils


# -- exact reference: a MILP solved by HiGHS ---------------------------------------------------------------------
#: Largest instance ``exact`` accepts by default: robot-vertex copies (sum of the access sets).
EXACT_MAX_VERTICES = 30


@register_solver("exact")
def exact(
    scenario: Scenario,
    w: np.ndarray,
    *,
    seed: int = 0,
    max_vertices: int = EXACT_MAX_VERTICES,
    time_limit: float = 120.0,
    **_: object,
) -> list[np.ndarray]:
    """Optimal tours from a mixed-integer program solved with scipy's HiGHS ``milp`` (small instances only).

    Per robot ``k``: binaries ``x_k(a, b)`` on the arcs of the directed graph start -> V_k -> end (no arc into
    the start or out of the end), visit binaries ``y_k(v)``, one arc out of the start and one into the end,
    in-degree = out-degree = ``y_k(v)``, and the budget on the arc lengths. Subtours are cut off by the
    generalized subtour elimination constraints of orienteering (Fischetti, Salazar-Gonzalez & Toth,
    INFORMS J. Comput. 1998): ``x_k(S) <= y_k(S) - y_k(u)`` for a vertex set ``S`` and ``u`` in ``S``; the
    two-vertex ones are in the model from the start, larger ones are added for every subtour a solution
    shows and the program is solved again (a few rounds on small instances; far faster than MTZ orders).
    The concave per-region reward is linearised with ordered visit-count variables ``0 <= z(i, c) <= 1``,
    ``sum_c z(i, c) = psi_i``, objective ``sum gain[i, c] z(i, c)``: the gain rows are non-increasing, so an
    optimal ``z`` fills the counts in order and the objective equals R(T, w) exactly.

    Raises ``ValueError`` when the instance has more than ``max_vertices`` robot-vertex copies and
    ``RuntimeError`` when HiGHS does not prove optimality within ``time_limit`` seconds (over all rounds).
    """
    import time

    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    copies = int(scenario.access.sum())
    if copies > max_vertices:
        raise ValueError(
            f"exact: the instance has {copies} robot-vertex copies ({scenario.n_points} locations, "
            f"{scenario.n_robots} robots); the MILP reference is limited to {max_vertices} "
            "(about 15 locations with 2 robots); pass max_vertices= to override"
        )
    t0 = time.perf_counter()
    d = np.asarray(scenario.dist)
    s, t = scenario.start_node, scenario.end_node
    gain = gain_table(scenario, w)
    region = scenario.point_region
    m = scenario.n_robots
    out: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * m
    # A robot whose budget does not even cover start -> end stays put (empty tour).
    usable = [k for k in range(m) if d[s, t] <= scenario.budgets[k] * (1 + BUDGET_RTOL) + 1e-12]
    if not usable:
        return out

    cost: list[float] = []  # objective coefficients (minimised)
    integ: list[int] = []

    def var(c: float, integer: bool) -> int:
        cost.append(c)
        integ.append(int(integer))
        return len(cost) - 1

    rows: list[tuple[dict[int, float], float, float]] = []
    budget_rows: list[int] = []
    xj: dict[int, dict[tuple[int, int], int]] = {}
    yvar: dict[tuple[int, int], int] = {}
    for k in usable:
        V = np.flatnonzero(scenario.access[k]).tolist()
        arc_list = [(s, t)] + [(s, v) for v in V] + [(v, t) for v in V] + [(a, b) for a in V for b in V if a != b]
        xk = xj[k] = {arc: var(0.0, True) for arc in arc_list}
        for v in V:
            yvar[k, v] = var(0.0, True)
        rows.append(({j: 1.0 for (a, _), j in xk.items() if a == s}, 1, 1))
        rows.append(({j: 1.0 for (_, b), j in xk.items() if b == t}, 1, 1))
        for v in V:
            rows.append(({**{j: 1.0 for (_, b), j in xk.items() if b == v}, yvar[k, v]: -1.0}, 0, 0))
            rows.append(({**{j: 1.0 for (a, _), j in xk.items() if a == v}, yvar[k, v]: -1.0}, 0, 0))
        budget_rows.append(len(rows))
        rows.append(({j: float(d[a, b]) for (a, b), j in xk.items()}, -np.inf, float(scenario.budgets[k])))
        for a, b in itertools.combinations(V, 2):  # |S| = 2 subtour cuts
            rows.append(({xk[a, b]: 1.0, xk[b, a]: 1.0, yvar[k, a]: -1.0}, -np.inf, 0.0))
    for i in range(scenario.n_regions):
        ys = [j for (k, v), j in yvar.items() if region[v] == i]
        if ys:
            zs = [var(-float(gain[i, c]), False) for c in range(len(ys))]
            rows.append(({**{j: -1.0 for j in ys}, **{z: 1.0 for z in zs}}, 0, 0))
    n_var = len(cost)
    ub = np.ones(n_var)

    while True:
        left = time_limit - (time.perf_counter() - t0)
        r_idx = [r for r, (coef, _, _) in enumerate(rows) for _ in coef]
        c_idx = [j for coef, _, _ in rows for j in coef]
        vals = [a for coef, _, _ in rows for a in coef.values()]
        A = coo_matrix((vals, (r_idx, c_idx)), shape=(len(rows), n_var)).tocsr()
        lo = np.array([r[1] for r in rows], dtype=float)
        hi = np.array([r[2] for r in rows], dtype=float)
        res = milp(
            c=np.array(cost), constraints=LinearConstraint(A, lo, hi), integrality=np.array(integ),
            bounds=Bounds(np.zeros(n_var), ub), options={"time_limit": max(left, 0.01), "mip_rel_gap": 0.0},
        )
        if res.status != 0 or res.x is None:
            raise RuntimeError(f"exact: HiGHS did not prove optimality ({res.message})")
        x = res.x
        cuts = 0
        over = 0.0
        for k in usable:
            succ = {a: b for (a, b), j in xj[k].items() if x[j] > 0.5}
            tour, node = [], succ[s]
            while node != t:
                tour.append(node)
                node = succ[node]
            out[k] = np.asarray(tour, dtype=np.int64)
            nodes = [s, *tour, t]
            over = max(over, float(d[nodes[:-1], nodes[1:]].sum()) - float(scenario.budgets[k]) * (1 + BUDGET_RTOL))
            # Vertices with an arc that the start -> end path does not reach lie on subtours.
            rest = set(succ) - {s, *tour}
            while rest:
                cyc, node = [], next(iter(rest))
                while node in rest:
                    rest.discard(node)
                    cyc.append(node)
                    node = succ[node]
                for kk in usable:  # the same set is a subtour candidate for every robot holding it
                    if all((kk, v) in yvar for v in cyc):
                        inside = {xj[kk][a, b]: 1.0 for a in cyc for b in cyc if a != b}
                        for u in cyc:
                            rows.append(({**inside, **{yvar[kk, v]: -1.0 for v in cyc if v != u}}, -np.inf, 0.0))
                            cuts += 1
        if cuts:
            continue
        if over <= 0:
            return out
        # HiGHS's tolerances let a rounded tour overrun its budget by a hair: tighten and solve again.
        for r in budget_rows:
            coef, lo_r, hi_r = rows[r]
            rows[r] = (coef, lo_r, hi_r - 2 * over)
