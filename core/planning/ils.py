"""Iterated local search over the fleet (Lourenco, Martin & Stuetzle 2003), started from Algorithm 1.

Start: the paper's greedy (:mod:`core.planning.greedy`), then one descent of the fleet local search
(:mod:`core.planning.local_search`; that much is the ``local`` solver). Each iteration perturbs the current
solution and descends again:

- remove a random run of ``strength`` consecutive vertices from every tour (the shake of Vansteenwegen,
  Souffriau, Vanden Berghe & Van Oudheusden, Comput. Oper. Res. 2009, with a random start);
- with probability ``reseed``, empty one random robot's tour and restart it from one random vertex;
- refill by cheapest insertion with the reward / length ratios multiplied by uniform noise in
  ``[1 - noise, 1 + noise]``, so the refill does not rebuild the tours just removed.

``strength`` grows by one after each iteration that does not improve the best solution of the run and
returns to 1 on an improvement or past ``max_strength``. The search continues from the new local optimum
unless it is more than ``accept`` (relative) worse than the run's best, or ``restart_every`` iterations
passed without improvement; then it continues from the run's best. After ``restart_after`` iterations
without improvement the run is stuck in one basin: all tours are emptied and rebuilt by noisy insertion, and
a new run starts there (a multi-start ILS; the best tours of all runs are returned). Runs of at most
``restart_after`` iterations (``iterations=300``, the default, and the learner's ILS-100) never rebuild.
The whole loop runs compiled; wall-clock and CPU caps are checked between batches of iterations.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np
from numba import njit

from ..scenario import Scenario
from ._compiled import EPS, JIT, Problem, pairwise_sum, problem
from .fleet import NO_RNG, Fleet, ensure_insertions, set_tour, start_fleet, value
from .local_search import descend, insert


@njit(**JIT)
def better(val: float, length: float, best_val: float, best_len: float) -> bool:
    """A higher reward, or the same reward on a shorter fleet (both up to :data:`EPS`)."""
    tol = EPS * max(1.0, abs(best_val))
    return val > best_val + tol or (val >= best_val - tol and length < best_len * (1 - EPS))


@njit(**JIT)
def perturb(p: Problem, f: Fleet, rng: np.random.Generator, strength: int, noise: float, reseed: float) -> None:
    """Remove a random run of ``strength`` consecutive vertices from every tour, maybe restart one robot from a
    random vertex, then refill with noisy cheapest insertions."""
    m, L = p.access.shape
    dirty = np.zeros(m, dtype=np.bool_)
    for k in range(m):
        cnt = f.n[k] - 2
        if cnt == 0:
            continue
        size = min(strength, cnt)
        at = rng.integers(0, cnt - size + 1)
        j = 0
        for i in range(cnt):
            if not at <= i < at + size:
                f.tmp[j] = f.seq[k, i + 1]
                j += 1
        set_tour(p, f, k, f.tmp, j)
    if reseed > 0 and rng.random() < reseed:
        # Rebuild one robot's tour around a random seed vertex: moves the search to other areas, which a
        # ratio-driven refill alone rarely does when budgets are tight.
        k = int(rng.integers(0, m))
        set_tour(p, f, k, f.tmp, 0)
        ensure_insertions(p, f, k)
        ok = np.empty(L, dtype=np.int64)
        cnt = 0
        for v in range(L):
            if p.access[k, v] and not f.on[k, v]:
                r = p.region[v]
                if p.gain[r, f.psi[r]] > 0 and f.length[k] + f.ins_cost[k, v] <= p.limit[k]:
                    ok[cnt] = v
                    cnt += 1
        if cnt:
            f.tmp[0] = ok[rng.integers(0, cnt)]
            set_tour(p, f, k, f.tmp, 1)
    if noise > 0:
        insert(p, f, dirty, rng, noise)


@njit(**JIT)
def snapshot(f: Fleet, seq: np.ndarray, n: np.ndarray) -> None:
    seq[:, :] = f.seq
    n[:] = f.n


@njit(**JIT)
def restore(p: Problem, f: Fleet, seq: np.ndarray, n: np.ndarray) -> None:
    for k in range(n.size):
        cnt = n[k] - 2
        for i in range(cnt):
            f.tmp[i] = seq[k, i + 1]
        set_tour(p, f, k, f.tmp, cnt)


@njit(**JIT)
def rebuild(p: Problem, f: Fleet, rng: np.random.Generator, noise: float) -> None:
    """Empty every tour and refill by noisy cheapest insertion: a new start far from the current one."""
    m = f.n.size
    for k in range(m):
        set_tour(p, f, k, f.tmp, 0)
    insert(p, f, np.zeros(m, dtype=np.bool_), rng, max(noise, 0.5))


@njit(**JIT)
def iterate(
    p: Problem,
    f: Fleet,
    rng: np.random.Generator,
    iterations: int,
    cap: int,
    restart_every: int,
    noise: float,
    reseed: float,
    accept: float,
    restart_after: int,
    best_seq: np.ndarray,
    best_n: np.ndarray,
    run_seq: np.ndarray,
    run_n: np.ndarray,
    counters: np.ndarray,
    best: np.ndarray,
) -> None:
    """``iterations`` ILS iterations. The search state between calls: the fleet, the best tours found
    (``best_seq``, ``best_n``), the best tours since the last rebuild (``run_seq``, ``run_n``), ``counters =
    [strength, stale, stale since the last rebuild's best]`` and ``best = [reward, length, run reward, run
    length]``; ``accept < 0`` switches the acceptance threshold off, ``restart_every = 0`` the periodic
    return to the run's best, ``restart_after = 0`` the rebuilds."""
    m = f.n.size
    strength, stale, stale_run = counters[0], counters[1], counters[2]
    best_val, best_len, run_val, run_len = best[0], best[1], best[2], best[3]
    for _ in range(iterations):
        perturb(p, f, rng, strength, noise, reseed)
        descend(p, f, rng)
        val = value(p, f)
        length = pairwise_sum(f.length, 0, m)
        if better(val, length, run_val, run_len):
            snapshot(f, run_seq, run_n)
            run_val, run_len = val, length
            strength, stale_run = 1, 0
            if better(val, length, best_val, best_len):
                snapshot(f, best_seq, best_n)
                best_val, best_len = val, length
        else:
            stale_run += 1
            strength = strength + 1 if strength < cap else 1
            if restart_after > 0 and stale_run >= restart_after:
                # The run is stuck in one basin: start another from scratch (the best found is kept).
                rebuild(p, f, rng, noise)
                descend(p, f, rng)
                snapshot(f, run_seq, run_n)
                run_val, run_len = value(p, f), pairwise_sum(f.length, 0, m)
                strength, stale_run = 1, 0
            elif (restart_every > 0 and stale_run % restart_every == 0) or (
                accept >= 0 and val < run_val * (1 - accept)
            ):
                restore(p, f, run_seq, run_n)
        stale += 1
    counters[0], counters[1], counters[2] = strength, stale, stale_run
    best[0], best[1], best[2], best[3] = best_val, best_len, run_val, run_len


Clock = tuple[Callable[[], float], float, float]

#: Iterations of the ``ils`` solver when neither an iteration count nor a time cap is given.
ITERATIONS = 300
#: "No iteration cap" (with a time cap): the search stops when the time is up.
UNLIMITED = 2**62


def search(
    p: Problem,
    f: Fleet,
    *,
    seed: int,
    iterations: int,
    cap: int,
    restart_every: int,
    noise: float,
    reseed: float,
    accept: float | None,
    restart_after: int = 0,
    caps: Sequence[Clock] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Run the iterated local search from the fleet's current (locally optimal) tours; the best tours found
    as ``(seq, n)`` arrays.

    Without ``caps`` all ``iterations`` run in one compiled call and the result depends only on ``seed``.
    Each cap is ``(clock, clock at the start, limit)`` (wall-clock or CPU seconds); iterations then run in
    batches that double while they are short, and the search stops before a batch that, at the slowest rate
    seen so far, would end past a cap; the result then depends on the machine.
    """
    best_seq, best_n = f.seq.copy(), f.n.copy()
    counters = np.array([1, 0, 0], dtype=np.int64)
    v0, l0 = value(p, f), float(f.length.sum())
    best = np.array([v0, l0, v0, l0])
    rng = np.random.default_rng(seed)
    acc = -1.0 if accept is None else float(accept)
    args = (
        cap,
        restart_every,
        noise,
        reseed,
        acc,
        restart_after,
        best_seq,
        best_n,
        f.seq.copy(),
        f.n.copy(),
        counters,
        best,
    )
    if not caps:
        iterate(p, f, rng, int(iterations), *args)
        return best_seq, best_n
    left, batch, slowest = int(iterations), 1, 0.0
    while left > 0:
        now = [clock() for clock, _, _ in caps]
        room = min(limit - (t - start) for t, (_, start, limit) in zip(now, caps, strict=True))
        if slowest > 0:
            batch = min(batch, int(room / slowest))
        if batch < 1 or room <= 0:
            break
        batch = min(batch, left)
        iterate(p, f, rng, batch, *args)
        spent = max(clock() - t for t, (clock, _, _) in zip(now, caps, strict=True))
        slowest = max(slowest, spent / batch)
        left -= batch
        if spent < 2e-3:
            batch *= 2
    return best_seq, best_n


def ils(
    scenario: Scenario,
    w: np.ndarray,
    *,
    seed: int = 0,
    iterations: int | None = None,
    time_limit: float | None = None,
    cpu_time_limit: float | None = None,
    max_strength: int | None = None,
    restart_every: int = 50,
    noise: float = 0.3,
    reseed: float = 0.1,
    accept: float | None = 0.035,
    restart_after: int = 500,
    start: Sequence[Sequence[int]] | None = None,
    **_: object,
) -> list[np.ndarray]:
    """The ``ils`` (= ``default``) solver: greedy, descent, then ILS iterations (module docstring).

    ``iterations`` (default :data:`ITERATIONS`; deterministic per ``seed``) caps the search; ``time_limit``
    (wall-clock seconds) and ``cpu_time_limit`` (CPU seconds of this process, which do not count time spent
    waiting for a core on a shared machine) cap it too, counted from the call, and with a time cap and no
    ``iterations`` the search runs until the time is up. When a time cap binds the result depends on the
    machine. ``max_strength`` defaults to locations / (3 x robots), at least 2. ``start`` (feasible tours, one
    per robot) replaces the greedy, as for ``local``: the result is then at least as good as ``start``.
    """
    if not 0.0 <= noise < 1.0:
        raise ValueError(f"ils: noise must lie in [0, 1), got {noise}")
    if not 0.0 <= reseed <= 1.0:
        raise ValueError(f"ils: reseed is a probability in [0, 1], got {reseed}")
    caps = [
        (clock, clock(), float(limit))
        for clock, limit in ((time.perf_counter, time_limit), (time.process_time, cpu_time_limit))
        if limit is not None
    ]
    if iterations is None:
        iterations = UNLIMITED if caps else ITERATIONS
    prob = problem(scenario, w)
    f = start_fleet(scenario, prob, start)
    descend(prob, f, NO_RNG)
    cap = max_strength or max(2, scenario.n_points // (3 * scenario.n_robots))
    seq, n = search(
        prob,
        f,
        seed=seed,
        iterations=iterations,
        cap=int(cap),
        restart_every=int(restart_every or 0),
        noise=float(noise),
        reseed=float(reseed),
        accept=accept,
        restart_after=int(restart_after),
        caps=caps,
    )
    return [seq[k, 1 : n[k] - 1].copy() for k in range(scenario.n_robots)]
