"""The fleet state the local search works on, and its bookkeeping (compiled).

A :class:`Fleet` is a tuple of arrays that the kernels update in place: robot ``k``'s tour with its depots is
``seq[k, :n[k]]``, its length ``length[k]`` (summed afresh whenever the tour changes, in numpy's order, so
it is the float that is reported), the fleet's visit counts ``psi`` (the reward depends on the tours only
through them), and per robot an insertion table: for every location the robot may still visit, the
cheapest edge to insert it into and its extra length. An insertion keeps the table valid with an O(1)
update per location (only one edge changed, into two); any other change of a tour marks it stale, and it is
recomputed when next needed. ``opt_seq`` remembers each tour as the last 2-opt/or-opt optimum, so a tour
that did not change since is not searched again. A search starts from the paper's greedy or, warm, from given
feasible tours (:func:`start_fleet`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from ..scenario import Scenario
from ._compiled import JIT, Problem, cheapest_edge, edge_after_insertion, pairwise_sum, path_length
from .greedy import greedy_arrays
from .plan import check_feasible

#: The descent draws no random numbers; its kernels take a generator so they compile once for both uses.
NO_RNG = np.random.default_rng(0)


class Fleet(NamedTuple):
    seq: np.ndarray  # (m, L + 2) int64: tour k with its depots is seq[k, :n[k]]
    n: np.ndarray  # (m,) int64
    length: np.ndarray  # (m,) float64, summed afresh whenever a tour changes
    on: np.ndarray  # (m, L) bool: robot k visits location v
    psi: np.ndarray  # (n_regions,) int64 visit counts of the whole fleet
    ins_valid: np.ndarray  # (m,) bool: the insertion table of robot k is up to date
    ins_pos: np.ndarray  # (m, L) int64: cheapest insertion edge of location v into tour k
    ins_cost: np.ndarray  # (m, L) float64: its extra length
    where: np.ndarray  # (m, N) int64: position of node v in tour k (depots included), -1 if absent
    opt_seq: np.ndarray  # (m, L + 2) int64: tour k as the last shorten() left it (a 2-opt/or-opt optimum)
    opt_n: np.ndarray  # (m,) int64: its node count (0: none yet)
    tmp: np.ndarray  # (N,) int64 scratch for building tours
    near: np.ndarray  # (N,) int64 scratch for neighbour queries
    near2: np.ndarray  # (N,) int64 scratch for neighbour queries inside another's loop
    buf: np.ndarray  # (max(L + 2, n_regions),) float64 scratch for sums


def new_fleet(prob: Problem, tours: np.ndarray, counts: np.ndarray) -> Fleet:
    """A fleet state holding robot ``k``'s tour ``tours[k, :counts[k]]`` (location indices)."""
    m, L = prob.access.shape
    R = prob.gain.shape[0]
    N = prob.d.shape[0]
    f = Fleet(
        seq=np.zeros((m, L + 2), dtype=np.int64),
        n=np.full(m, 2, dtype=np.int64),
        length=np.zeros(m),
        on=np.zeros((m, L), dtype=np.bool_),
        psi=np.zeros(R, dtype=np.int64),
        ins_valid=np.zeros(m, dtype=np.bool_),
        ins_pos=np.zeros((m, L), dtype=np.int64),
        ins_cost=np.zeros((m, L)),
        where=np.full((m, N), -1, dtype=np.int64),
        opt_seq=np.zeros((m, L + 2), dtype=np.int64),
        opt_n=np.zeros(m, dtype=np.int64),
        tmp=np.zeros(N, dtype=np.int64),
        near=np.zeros(N, dtype=np.int64),
        near2=np.zeros(N, dtype=np.int64),
        buf=np.zeros(max(L + 2, R)),
    )
    load(prob, f, np.ascontiguousarray(tours, dtype=np.int64), np.ascontiguousarray(counts, dtype=np.int64))
    return f


def tours_of(f: Fleet) -> list[np.ndarray]:
    """The fleet's tours as location arrays (copies)."""
    return [f.seq[k, 1 : f.n[k] - 1].copy() for k in range(len(f.n))]


def pack(tours: Sequence[Sequence[int] | np.ndarray], L: int) -> tuple[np.ndarray, np.ndarray]:
    """Tours as the ``(tours, counts)`` arrays the kernels take."""
    arr = np.zeros((len(tours), L + 2), dtype=np.int64)
    counts = np.zeros(len(tours), dtype=np.int64)
    for k, t in enumerate(tours):
        arr[k, : len(t)] = t
        counts[k] = len(t)
    return arr, counts


def start_arrays(scenario: Scenario, start: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Feasible tours ``start`` (one per robot) as the ``(tours, counts)`` arrays the kernels take; tours that
    break a budget, an access set or the visit-once rule are an :class:`~core.planning.plan.InfeasiblePlan`."""
    tours = [np.asarray(t, dtype=np.int64).reshape(-1) for t in start]
    check_feasible(scenario, tours)
    return pack(tours, scenario.n_points)


def start_fleet(scenario: Scenario, prob: Problem, start: Sequence[Sequence[int]] | None) -> Fleet:
    """The fleet a search starts from: the paper's greedy, or the given tours ``start`` (a warm start)."""
    arrays = greedy_arrays(scenario, prob.gain) if start is None else start_arrays(scenario, start)
    return new_fleet(prob, *arrays)


# -- bookkeeping -----------------------------------------------------------------------------------------------
@njit(**JIT)
def set_tour(p: Problem, f: Fleet, k: int, tour: np.ndarray, cnt: int) -> None:
    """Robot ``k`` takes the locations ``tour[:cnt]`` (which must not be ``f.seq[k]`` itself)."""
    seq, where = f.seq[k], f.where[k]
    for i in range(1, f.n[k] - 1):
        v = seq[i]
        f.psi[p.region[v]] -= 1
        f.on[k, v] = False
        where[v] = -1
    s, t = p.s[k], p.t[k]
    seq[0] = s
    where[s] = 0
    for i in range(cnt):
        v = tour[i]
        seq[i + 1] = v
        where[v] = i + 1
        f.psi[p.region[v]] += 1
        f.on[k, v] = True
    seq[cnt + 1] = t
    where[t] = cnt + 1
    f.n[k] = cnt + 2
    # Summed afresh (not from move deltas) so the stored length is exactly what is reported.
    f.length[k] = path_length(p.d, seq, cnt + 2, f.buf)
    f.ins_valid[k] = False


@njit(**JIT)
def load(p: Problem, f: Fleet, tours: np.ndarray, counts: np.ndarray) -> None:
    """Every robot ``k`` takes ``tours[k, :counts[k]]``."""
    for k in range(f.n.size):
        set_tour(p, f, k, tours[k], counts[k])


@njit(**JIT)
def remove_at(p: Problem, f: Fleet, k: int, i: int) -> None:
    """Remove the ``i``-th visited location (0-based) from tour ``k``."""
    cnt = 0
    for j in range(1, f.n[k] - 1):
        if j - 1 != i:
            f.tmp[cnt] = f.seq[k, j]
            cnt += 1
    set_tour(p, f, k, f.tmp, cnt)


@njit(**JIT)
def value(p: Problem, f: Fleet) -> float:
    """The fleet's reward ``R(T, w)``: the sum over regions of the reward of their visit counts."""
    R = f.psi.size
    for i in range(R):
        f.buf[i] = p.cum[i, f.psi[i]]
    return pairwise_sum(f.buf, 0, R)


@njit(**JIT)
def ensure_insertions(p: Problem, f: Fleet, k: int) -> None:
    """Bring robot ``k``'s insertion table up to date."""
    if f.ins_valid[k]:
        return
    seq, n = f.seq[k], f.n[k]
    for v in range(f.on.shape[1]):
        if p.access[k, v] and not f.on[k, v]:
            f.ins_pos[k, v], f.ins_cost[k, v] = cheapest_edge(p.d, seq, n, v)
    f.ins_valid[k] = True


@njit(**JIT)
def insert_vertex(p: Problem, f: Fleet, k: int, e: int, v: int) -> None:
    """Insert location ``v`` into edge ``e`` of tour ``k`` (between ``seq[e]`` and ``seq[e + 1]``).

    A valid insertion table stays valid, updated in O(1) per location (:func:`edge_after_insertion`).
    """
    d, seq = p.d, f.seq[k]
    n = f.n[k]
    a, b = seq[e], seq[e + 1]
    where = f.where[k]
    for i in range(n, e + 1, -1):
        seq[i] = seq[i - 1]
        where[seq[i]] = i
    seq[e + 1] = v
    where[v] = e + 1
    n += 1
    f.n[k] = n
    f.psi[p.region[v]] += 1
    f.on[k, v] = True
    f.length[k] = path_length(d, seq, n, f.buf)
    if not f.ins_valid[k]:
        return
    for c in range(f.on.shape[1]):
        if not p.access[k, c] or f.on[k, c]:
            continue
        f.ins_pos[k, c], f.ins_cost[k, c] = edge_after_insertion(
            d, seq, n, c, f.ins_pos[k, c], f.ins_cost[k, c], e, a, v, b
        )


@njit(**JIT)
def blank_fleet(m: int, L: int, R: int, N: int) -> Fleet:
    """An empty fleet state for ``m`` robots, ``L`` locations, ``R`` regions and ``N`` nodes (allocated inside a
    kernel)."""
    return Fleet(
        np.zeros((m, L + 2), dtype=np.int64),
        np.full(m, 2, dtype=np.int64),
        np.zeros(m),
        np.zeros((m, L), dtype=np.bool_),
        np.zeros(R, dtype=np.int64),
        np.zeros(m, dtype=np.bool_),
        np.zeros((m, L), dtype=np.int64),
        np.zeros((m, L)),
        np.full((m, N), -1, dtype=np.int64),
        np.zeros((m, L + 2), dtype=np.int64),
        np.zeros(m, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros(max(L + 2, R)),
    )
