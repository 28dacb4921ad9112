"""GTOP solvers (paper Section III-B, Algorithm 1), registered by name and compiled with numba.

Public API::

    plan = solve(scenario, w, solver="default", seed=0)   # -> Plan
    plan.tours, plan.lengths, plan.reward
    plan = best_of(scenario, w, solver="default", seeds=4)   # multi-start: the best of seeds 0..3
    plans = solve_many(scenario, [w1, w2, ...], solver="local")  # one compiled call for greedy / local
    plan = solve(scenario, w, solver="local", start=tours)  # warm start: at least as good as ``tours``
    check_feasible(scenario, plan.tours)                    # raises InfeasiblePlan
    warm_up()                                               # compile (or load) every kernel now

Every solver plans the fleet for feature weights ``w`` (length ``n * |Gamma|``, ``w >= 0``) from the same
data: the scenario's distance matrix and the marginal-gain table of :func:`core.features.gain_table`, so the
reward of inserting a vertex of region ``i`` when the fleet already visits it ``c`` times is ``gain[i, c]``.

``greedy`` (:mod:`.greedy`)
    The paper's Algorithm 1: robots planned one after another, the visit counts of earlier robots carried
    over; each single-robot step is the generalized cost-benefit greedy of Zhang & Vorobeychik (AAAI 2016).
``local`` (:mod:`.local_search`)
    The greedy, then one descent of the fleet local search to a local optimum: 2-opt and or-opt within
    tours, cheapest insertion, replacement of a visited vertex by an unvisited one, relocation and exchange
    between robots, dropping visits worth nothing. Deterministic. ``start=`` (feasible tours) replaces the
    greedy: the descent then improves on those tours (a learner re-plans the tours a person took this way).
``ils`` = ``default`` (:mod:`.ils`)
    Iterated local search from the ``local`` result. Options ``iterations=`` (default 300; deterministic per
    ``seed``), ``time_limit=`` / ``cpu_time_limit=`` (seconds, extra caps), ``start=`` as for ``local``.
``exact`` (:mod:`.exact`)
    A MILP solved by HiGHS for small instances (up to ``EXACT_MAX_VERTICES`` reachable robot-vertex copies
    by default); the reference the tests check the heuristics against.

Every solver returns tours within budget (``BUDGET_RTOL``), each location at most once per robot, only
locations in the robot's access set, and empty tours for robots that cannot reach the end depot.
"""

from __future__ import annotations

import numpy as np

from . import exact, greedy, ils, local_search
from ._compiled import BUDGET_RTOL, reachable, single_visit_lengths
from .exact import EXACT_MAX_VERTICES
from .plan import (
    BATCHED,
    CORES,
    SOLVERS,
    InfeasiblePlan,
    Plan,
    Solver,
    best_of,
    check_feasible,
    register_solver,
    solve,
    solve_many,
)

# The submodules keep their names (core.planning.greedy is the module); the registry holds the solvers.
register_solver("greedy", greedy.greedy)
register_solver("local", local_search.local)
register_solver("ils", ils.ils)
register_solver("default", ils.ils)
register_solver("exact", exact.exact)
BATCHED["greedy"] = lambda scenario, ws, **kw: local_search.plan_many(scenario, ws, descent=False, **kw)
BATCHED["local"] = local_search.plan_many

#: Solvers that take a warm ``start=`` (feasible tours to improve on); the greedy builds from empty tours.
WARM_STARTS = ("local", "ils", "default")

#: Solvers that plan any instance in bounded time, so an interactive session may use them. ``exact`` is the
#: MILP reference for small instances: it refuses more than EXACT_MAX_VERTICES robot-vertex copies and may run
#: for minutes before it proves optimality.
INTERACTIVE = ("greedy", "local", "ils", "default")

__all__ = [
    "BUDGET_RTOL",
    "CORES",
    "EXACT_MAX_VERTICES",
    "INTERACTIVE",
    "SOLVERS",
    "WARM_STARTS",
    "InfeasiblePlan",
    "Plan",
    "Solver",
    "best_of",
    "reachable",
    "single_visit_lengths",
    "check_feasible",
    "register_solver",
    "solve",
    "solve_many",
    "warm_up",
]


def warm_up() -> None:
    """Compile every planning kernel now (or load it from numba's on-disk cache), so no request waits.

    Solves a tiny scenario with each compiled solver, with and without a time cap; a server calls this
    before it accepts its first request.
    """
    from ..scenario import Region, build

    pts = np.array([[1.0, 0.0], [2.0, 1.0], [0.0, 2.0], [1.5, 1.5]])
    scen = build(
        "warm-up", [Region("a"), Region("b")], pts, [0, 1, 0, 1], [0.0, 0.0], robots=2, budget=6.0, geographic=False
    )
    w = np.linspace(0.2, 1.0, scen.n_features)
    for name in ("greedy", "local", "ils"):
        solve(scen, w, name, iterations=3)
    solve(scen, w, "ils", iterations=3, time_limit=10.0)
    solve_many(scen, [w, w[::-1]], "local")
    solve_many(scen, [w, w[::-1]], "greedy")
