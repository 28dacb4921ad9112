"""One plan for a group: combining several people's learned weights into the tours the fleet flies.

The paper (Sections III-IV) learns one person's weights ``w`` over the basis functions ``r_ij`` and plans
``T = GTOP(w)``. A study asks many people; this module turns their weights into one plan, two ways:

**The consensus** (:func:`consensus`). Each person's weights are normalised to sum 1 (the simplex of the
paper's Section II, so nobody counts more for the scale of their estimate), and the group's weights are the
mean of those vectors: ``w_G = (1/P) sum_p w_p / sum(w_p)``. Because the reward is linear in ``w``,
``R(T, w_G)`` is the mean of the people's rewards, so ``GTOP(w_G)`` maximises the group's total reward.

**The fair alternative** (:func:`fair`). The total can leave one person with little. Each person ``p`` has a
plan of their own, ``T*_p = GTOP(w_p)`` with the same planner, and a share ``R_p(T) / R_p(T*_p)`` of it under
a plan ``T``; the fair plan maximises the smallest share (max-min). It is solved

* exactly on small instances (at most :data:`~core.planning.EXACT_MAX_VERTICES` reachable robot-vertex
  copies): the HiGHS MILP of :mod:`core.planning.exact`, whose reward is linear in its visit variables, with
  one more variable ``t <= R_p(T) / R_p(T*_p)`` per person (:func:`core.planning.exact.exact_max_min`);
* otherwise by re-weighting the worst-off and re-planning (multiplicative weights): plan for
  ``sum_p lambda_p w_p / R_p(T*_p)``, then multiply each ``lambda_p`` by ``exp(-eta * share_p)`` so the people
  the plan served worst count more in the next one; the best plan seen (the consensus and every ``T*_p``
  included) is kept. The MILP grows with the square of the vertex copies and its subtour rounds, so it is
  a reference for tiny maps; the heuristic costs :data:`FAIR_ITERATIONS` planner calls on any map.

A person whose own best plan is worth nothing to them (``R_p(T*_p) = 0``: every weight on regions no robot
reaches) loses nothing under any plan: their share is 1 and they do not constrain the fair plan. Shares may
exceed 1 when the planner's ``T*_p`` is not optimal for ``w_p`` (the heuristic planners are not exact).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import planning
from .features import features
from .planning.exact import exact_max_min
from .scenario import Scenario

#: How the consensus weights are made from the people's weights (shown with them).
COMBINATION = "mean of the participants' weights, each normalised to sum 1"
#: What the fair plan maximises.
FAIR_RULE = "the smallest share R_p(T) / R_p(T*_p) of any participant (max-min)"
#: Planner calls of the re-weighting heuristic, and its step: shares lie in about [0, 1], so a step of 4
#: multiplies the weight of someone at share 0 by e^4 (about 55) against someone at share 1, each round.
FAIR_ITERATIONS = 30
FAIR_STEP = 4.0


def normalised(ws: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """``(P, F)``: each row divided by its sum; a row of zeros becomes uniform (no preference at all)."""
    W = np.asarray(ws, dtype=float)
    if W.ndim != 2 or W.shape[0] == 0:
        raise ValueError(f"expected a (people, features) array of weights, got shape {W.shape}")
    if np.any(W < 0) or not np.all(np.isfinite(W)):
        raise ValueError("weights must be finite and non-negative")
    sums = W.sum(axis=1, keepdims=True)
    return np.where(sums > 0, W / np.where(sums > 0, sums, 1.0), 1.0 / W.shape[1])


def mean_weights(ws: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """The consensus weights: the mean of the normalised weights (:data:`COMBINATION`); sums to 1."""
    return normalised(ws).mean(axis=0)


def rewards(scenario: Scenario, tours: Sequence[np.ndarray], ws: np.ndarray) -> np.ndarray:
    """``R_p(T)`` for every row of ``ws``."""
    return np.asarray(ws, dtype=float) @ features(scenario, tours)


def shares(scenario: Scenario, tours: Sequence[np.ndarray], ws: np.ndarray, best: np.ndarray) -> np.ndarray:
    """``R_p(T) / R_p(T*_p)`` per person, ``best[p] = R_p(T*_p)``; 1 where ``best[p]`` is 0."""
    best = np.asarray(best, dtype=float)
    got = rewards(scenario, tours, ws)
    return np.where(best > 0, got / np.where(best > 0, best, 1.0), 1.0)


def own_best(scenario: Scenario, ws: np.ndarray, solver: str = "default") -> list[planning.Plan]:
    """``T*_p = GTOP(w_p)`` for every row, with ``solver`` (one compiled call where it has a batch kernel)."""
    return planning.solve_many(scenario, list(normalised(ws)), solver)


@dataclass(frozen=True)
class GroupPlan:
    """A plan for the group: its tours, each person's share of their own best, and how it was found."""

    tours: tuple[np.ndarray, ...]
    shares: np.ndarray
    method: str  # "mean" | "exact" | "heuristic"

    @property
    def worst(self) -> float:
        return float(self.shares.min())


def consensus(scenario: Scenario, ws: np.ndarray, best: np.ndarray, solver: str = "default") -> GroupPlan:
    """``GTOP(mean_weights(ws))`` with each person's share (``best[p] = R_p(T*_p)``)."""
    plan = planning.solve(scenario, mean_weights(ws), solver)
    return GroupPlan(plan.tours, shares(scenario, plan.tours, normalised(ws), best), "mean")


def fair(
    scenario: Scenario,
    ws: np.ndarray,
    best: np.ndarray,
    solver: str = "default",
    *,
    candidates: Sequence[Sequence[np.ndarray]] = (),
    max_vertices: int = planning.EXACT_MAX_VERTICES,
    iterations: int = FAIR_ITERATIONS,
) -> GroupPlan:
    """The plan maximising the smallest share (module docstring: exact MILP or re-weighting heuristic).

    ``best[p] = R_p(T*_p)``; ``candidates`` are tour sets the heuristic starts from (the consensus, each
    ``T*_p``): its answer is never worse than the best of them.
    """
    W = normalised(ws)
    best = np.asarray(best, dtype=float)
    counted = best > 0
    if not counted.any():  # nobody can lose anything: any plan is fair; take the consensus
        return consensus(scenario, W, best, solver)
    if int(planning.reachable(scenario).sum()) <= max_vertices:
        try:
            tours = exact_max_min(scenario, list(W[counted]), list(best[counted]), max_vertices=max_vertices)
            return GroupPlan(tuple(tours), shares(scenario, tours, W, best), "exact")
        except RuntimeError:
            pass  # HiGHS ran out of time: the heuristic below answers instead
    return _reweighting(scenario, W, best, solver, candidates, iterations)


def _reweighting(
    scenario: Scenario,
    W: np.ndarray,
    best: np.ndarray,
    solver: str,
    candidates: Sequence[Sequence[np.ndarray]],
    iterations: int,
) -> GroupPlan:
    counted = best > 0
    scaled = W[counted] / best[counted, None]  # R_p(T) / R_p(T*_p) = phi(T) . scaled[p]
    top: tuple[tuple[np.ndarray, ...], np.ndarray] | None = None

    def consider(tours: Sequence[np.ndarray]) -> np.ndarray:
        nonlocal top
        s = shares(scenario, tours, W, best)
        if top is None or s.min() > top[1].min() + 1e-12:
            top = (tuple(np.asarray(t, dtype=np.int64) for t in tours), s)
        return s[counted]

    for tours in candidates:
        consider(tours)
    lam = np.full(int(counted.sum()), 1.0 / counted.sum())
    for _ in range(iterations):
        w = lam @ scaled
        plan = planning.solve(scenario, w / w.sum(), solver)
        got = consider(plan.tours)
        lam = lam * np.exp(-FAIR_STEP * np.minimum(got, 1.0))
        lam /= lam.sum()
    assert top is not None  # at least one iteration or candidate
    return GroupPlan(top[0], top[1], "heuristic")
