"""Plans, the solver registry, and the feasibility check every returned plan satisfies."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..features import features, tour_length, tour_lengths
from ..scenario import Scenario
from ._compiled import BUDGET_RTOL, EPS

#: Every core this process may use: the thread count of the planning that a person waits for (a new map's
#: plan library, a question's candidates). The compiled planners release the GIL, and a plan never depends on
#: the count.
CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class InfeasiblePlan(ValueError):
    """Tours that break a budget, an access set or the visit-once rule; the message says which and where."""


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
    # Any: each solver takes its own keyword options (iterations, time limits, ...), checked by that solver.
    def __call__(self, scenario: Scenario, w: np.ndarray, *, seed: int = 0, **options: Any) -> list[np.ndarray]: ...


SOLVERS: dict[str, Solver] = {}


def register_solver(name: str, fn: Solver | None = None) -> Callable[[Solver], Solver]:
    """Register a solver under ``name`` so experiments, the CLI and the app pick it by string."""

    def deco(f: Solver) -> Solver:
        SOLVERS[name] = f
        return f

    if fn is not None:
        deco(fn)
    return deco


def _solver(solver: str) -> Solver:
    try:
        return SOLVERS[solver]
    except KeyError:
        raise ValueError(f"unknown solver {solver!r}; choose one of {sorted(SOLVERS)}") from None


def _weights(scenario: Scenario, w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=float).reshape(-1)
    if w.shape != (scenario.n_features,):
        raise ValueError(f"w has {w.size} entries, the scenario has {scenario.n_features} features")
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite and non-negative")
    return w


def _plan(scenario: Scenario, w: np.ndarray, tours: Sequence[np.ndarray], solver: str) -> Plan:
    tours = [np.asarray(t, dtype=np.int64) for t in tours]
    return Plan(
        tours=tuple(tours),
        lengths=tour_lengths(scenario, tours),
        reward=float(features(scenario, tours) @ w),
        solver=solver,
    )


def solve(scenario: Scenario, w: np.ndarray, solver: str = "default", *, seed: int = 0, **options: object) -> Plan:
    """Plan the fleet's tours for weights ``w`` with the named solver."""
    fn = _solver(solver)
    w = _weights(scenario, w)
    return _plan(scenario, w, fn(scenario, w, seed=seed, **options), solver)


#: Solvers with a batch kernel: many weight vectors planned in one compiled call (see :func:`solve_many`).
BATCHED: dict[str, Callable[..., list[list[np.ndarray]]]] = {}


def solve_many(
    scenario: Scenario,
    weights: Sequence[np.ndarray] | np.ndarray,
    solver: str = "default",
    *,
    seed: int = 0,
    threads: int = 1,
    **options: object,
) -> list[Plan]:
    """``[solve(scenario, w, solver, seed=seed, **options) for w in weights]``, the same plans, with one
    compiled call for the solvers that have a batch kernel (``greedy``, ``local``): a learner that plans
    twenty candidates per question saves the per-call overhead (a warm ``start=`` is batched too).

    ``threads`` > 1 splits the weights into that many contiguous parts planned at once on threads of their
    own (the compiled planners release the GIL). The plans are the same: each weight vector's plan depends on
    that vector alone, never on the others planned with it."""
    if int(threads) < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    ws = [_weights(scenario, w) for w in weights]
    _solver(solver)
    n = min(int(threads), len(ws))
    if n <= 1:
        return _solve_part(scenario, ws, solver, seed, options)
    parts = np.array_split(np.arange(len(ws)), n)  # n <= len(ws): no part is empty
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="tourpref-plan") as pool:
        done = pool.map(lambda idx: _solve_part(scenario, [ws[i] for i in idx], solver, seed, options), parts)
        return [plan for part in done for plan in part]


def _solve_part(
    scenario: Scenario, ws: list[np.ndarray], solver: str, seed: int, options: dict[str, object]
) -> list[Plan]:
    batch = BATCHED.get(solver)
    if batch is None or set(options) - {"start"} or not ws:
        fn = _solver(solver)
        return [_plan(scenario, w, fn(scenario, w, seed=seed, **options), solver) for w in ws]
    return [_plan(scenario, w, tours, solver) for w, tours in zip(ws, batch(scenario, ws, **options), strict=True)]


def best_of(scenario: Scenario, w: np.ndarray, solver: str = "default", *, seeds: int = 1, **options: object) -> Plan:
    """The best of ``seeds`` independent runs of ``solver`` (seeds ``0 .. seeds - 1``), by reward.

    A multi-start for a randomised solver: one iterated local search can stall in a local optimum well
    below what another seed finds for the same weights. Ties keep the lowest seed, so ``seeds=1`` is
    ``solve(..., seed=0)`` and more seeds never give a worse plan.
    """
    if int(seeds) < 1:
        raise ValueError(f"seeds must be at least 1, got {seeds}")
    best = solve(scenario, w, solver, seed=0, **options)
    for s in range(1, int(seeds)):
        plan = solve(scenario, w, solver, seed=s, **options)
        if plan.reward > best.reward * (1 + EPS) + EPS:
            best = plan
    return best


def check_feasible(scenario: Scenario, tours: Sequence[np.ndarray]) -> None:
    """Raise :class:`InfeasiblePlan` unless the tours respect budgets, access sets and visit every location
    at most once per robot. An empty tour (the robot is not used) is always feasible."""
    if len(tours) != scenario.n_robots:
        raise InfeasiblePlan(f"{len(tours)} tours for {scenario.n_robots} robots")
    for k, t in enumerate(tours):
        t = np.asarray(t, dtype=np.int64).reshape(-1)
        if not np.all((t >= 0) & (t < scenario.n_points)):
            raise InfeasiblePlan(f"robot {k} visits a node that is not a location")
        if len(np.unique(t)) != len(t):
            raise InfeasiblePlan(f"robot {k} visits a location twice")
        if not np.all(scenario.access[k, t]):
            raise InfeasiblePlan(f"robot {k} visits a location outside its vertex set")
        # An empty tour is a robot that stays put: feasible even when start -> end alone exceeds its budget
        # (Chao's TOP instances with best-known value 0 have no other feasible tour).
        length = tour_length(scenario, t, k)
        if t.size and length > scenario.budgets[k] * (1 + BUDGET_RTOL) + 1e-9:
            raise InfeasiblePlan(f"robot {k}: length {length} exceeds budget {scenario.budgets[k]}")
