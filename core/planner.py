"""GTOP solvers (paper Section III-B, Algorithm 1), registered by name.

Public API::

    plan = solve(scenario, w, solver="default", seed=0)   # -> Plan
    plan.tours, plan.lengths, plan.reward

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
"""

from __future__ import annotations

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


def check_feasible(scenario: Scenario, tours: Sequence[np.ndarray]) -> None:
    """Raise ``AssertionError`` unless the tours respect budgets, access sets and visit vertices at most once."""
    assert len(tours) == scenario.n_robots, f"{len(tours)} tours for {scenario.n_robots} robots"
    lengths = tour_lengths(scenario, tours)
    for k, t in enumerate(tours):
        t = np.asarray(t, dtype=np.int64)
        assert len(np.unique(t)) == len(t), f"robot {k} visits a vertex twice"
        assert np.all((t >= 0) & (t < scenario.n_points)), f"robot {k} visits a node that is not a location"
        assert np.all(scenario.access[k, t]), f"robot {k} visits a location outside its vertex set"
        assert lengths[k] <= scenario.budgets[k] * (1 + BUDGET_RTOL) + 1e-9, (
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


# The default solver is the local search of core.planner_ls once it lands; until then, the greedy.
SOLVERS.setdefault("default", greedy)
