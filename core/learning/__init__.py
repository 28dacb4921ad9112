"""Query generation for learning from choice (paper Section IV, Algorithm 2).

Contract (stable; the web app codes against it)
------------------------------------------------
The learner state is plain, JSON-serialisable data::

    state = start(scenario, method="default", seed=0, solver="default")   # T_curr = GTOP(w = 1)
    query = propose(scenario, state)             # -> Query; query.converged means nothing informative is left
    state = record(scenario, state, query, choice)   # 0: keeps T_curr, 1: prefers T_new, 2 (SAME): about the same
    state = mark(scenario, state, region, "matters")   # or "not-of-interest"; None clears the region's mark
    w_hat = estimate(scenario, state)            # weight estimate shown to users and exported
    blob = state.to_dict(); state = LearnerState.from_dict(blob)   # store / rebuild exactly

* ``propose`` never mutates the state and is a pure function of ``(scenario, state, solver)``: its randomness
  comes from ``numpy.random.default_rng([state.seed, state.step])``, so a rebuilt state proposes the identical
  query. Planner calls use ``seed=0``, so a plan depends only on its weights (this also makes them cacheable).
* A query's two options never have identical features: if a generator finds only such options it proposes
  something else (see each generator), and when nothing is left the returned query has ``converged=True``
  and ``new is None``. Nor is a pair asked again that the person called "about the same" while T_curr stays
  (the deterministic method's vertex could otherwise repeat the query forever: a "same" answer does not cut
  away weights where T_new gains less than the band). Recording a converged query is an error.
* ``record`` returns a new state: the answer is appended, the cut ``phi(preferred) - phi(other)`` is added
  (never a zero cut: an answer between tours of equal
  features is recorded without one), the preferred tours become ``T_curr`` and ``step`` advances by one.
* "About the same" (``choice == SAME``) keeps ``T_curr`` and adds two cuts instead of one, ``d + e 1`` and
  ``-d + e 1`` with ``d = phi(T_new) - phi(T_curr)``, ``e = TIE_BAND`` and ``1`` the all-ones vector: on the
  simplex ``(d + e 1) . w = d . w + e``, so together they say ``|d . w| <= e``. Every learner reads the cuts,
  so every learner handles the answer: the paper's polytope keeps the band (a deterministic user who says
  "same" within a band no wider than ``e`` never loses its true weights), and the shipped learner's Boltzmann
  likelihood of the two cuts is the Rao-Kupper tie probability up to a constant
  (:func:`core.users.answer_probabilities`).
* Inconsistent answers never make the loop fail: generators work on probable regions (which skip empty
  polyhedra) or on :meth:`.polytope.Polytope.consistent`, which always gives a non-empty polytope.
* ``mark`` returns a new state with one region's mark set or cleared (the last mark on a region wins); it
  changes neither ``step`` nor the cuts, and the next ``propose`` reads the marks. The shipped learner takes
  them as soft evidence on the region's share of the weight; the paper's learners and the baselines ignore
  them.
* The final answer of a session is ``state.current`` (T_curr).

Generators are registered by name (``GENERATORS``, :func:`register`, :func:`get`), like APReL's query
optimisers. Each one maps a :class:`Context` to a list of :class:`Candidate` plans with scores; the common
driver keeps the best-scoring candidate whose features differ from ``phi(T_curr)``. A generator may register
the point estimate of its belief with it (``ESTIMATORS``, used by :func:`estimate`); the others get the
Chebyshev centre.

The modules: :mod:`.state` (state, queries, the registry), :mod:`.polytope` (the cut polyhedron and its LPs),
:mod:`.paper` (the paper's learners), :mod:`.posterior` and :mod:`.bayes` (the shipped learner, registered as
``default``, a Bayesian posterior with the paper's one-decay-per-region user model), :mod:`.library` (a
scenario's plans for draws of that learner's prior, some of its candidates; :func:`prepare` plans them ahead),
:mod:`.baselines` (richer-input baselines). Each learner registers its own options (``OPTIONS``,
:func:`options_of`); ``propose``, ``estimate`` and ``prepare`` take a variant of them and the number of
threads to plan on as arguments.
Importing this package registers every learner.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .. import planning
from ..features import features
from ..scenario import Scenario
from ..users import SAME
from . import (
    bayes,  # noqa: F401  (registers the shipped learner, `default`)
    library,
    paper,  # noqa: F401  (registers the paper's learners)
)
from .library import Library
from .state import (
    ESTIMATORS,
    FEATURE_ATOL,
    GENERATORS,
    MARKS,
    MATTERS,
    NOT_OF_INTEREST,
    OPTIONS,
    PREPARERS,
    TIE_BAND,
    Context,
    Estimator,
    LearnerState,
    Query,
    chebyshev_estimate,
    get,
    options_of,
    register,
)

__all__ = [
    "ESTIMATORS",
    "GENERATORS",
    "LearnerState",
    "Library",
    "MARKS",
    "MATTERS",
    "NOT_OF_INTEREST",
    "OPTIONS",
    "QUERY_SOLVER",
    "Query",
    "SAME",
    "adopt",
    "estimate",
    "estimate_kind",
    "get",
    "mark",
    "options_of",
    "prepare",
    "propose",
    "record",
    "register",
    "start",
]

#: The planner queries use unless told otherwise: the fast mode (greedy + one local-search descent). A query
#: of ``default`` plans a candidate for its posterior mean and for each of 20 samples, so each plan must be fast;
#: the iterated local search only polishes the best two (solve times: docs/benchmarks.md).
QUERY_SOLVER = "local"


def start(scenario: Scenario, method: str = "default", seed: int = 0, solver: str = QUERY_SOLVER) -> LearnerState:
    """A fresh session: ``T_curr = GTOP(w = 1)`` (every basis function valued alike), planned by ``solver``
    (kept in the state)."""
    get(method)
    plan = planning.solve(scenario, np.ones(scenario.n_features), solver=solver, seed=0)
    return LearnerState(
        method=method,
        seed=int(seed),
        solver=solver,
        dim=scenario.n_features,
        current=[[int(v) for v in t] for t in plan.tours],
    )


def prepare(
    scenario: Scenario, method: str = "default", options: Any = None, *, threads: int | None = None
) -> Library | None:
    """Do now the once-per-scenario work ``method``'s questions need (for ``default``: planning the scenario's
    plan library), so that its first question does not wait for it; nothing for the other methods. The work is
    cached per process and thread-safe: a question asked meanwhile waits for this build instead of repeating
    it, so calling this changes no query, only when the time is spent. ``options``: the learner's own
    (:func:`options_of`) unless given; ``threads``: how many threads to plan on (default every core).

    Returns what was built (picklable), or None: another process given it by :func:`adopt` skips the build."""
    get(method)
    fn = PREPARERS.get(method)
    if fn is None:
        return None
    return fn(
        scenario, options_of(method) if options is None else options, planning.CORES if threads is None else threads
    )


def adopt(prepared: Library) -> None:
    """Keep work :func:`prepare` did in another process as this process's own (its plan library)."""
    library.adopt(prepared)


def propose(
    scenario: Scenario,
    state: LearnerState,
    solver: str | None = None,
    *,
    cache: dict | None = None,
    options: Any = None,
    threads: int | None = None,
) -> Query:
    """The next query of ``state.method``; ``converged=True`` when no option differing from T_curr is found.
    ``options`` are the method's knobs (those it registered, :func:`options_of`, unless given; a variant for
    an ablation, e.g. ``options_of("default").replace(samples=200)``). ``threads``: how many threads the
    question plans on (default every core; 1 in a process that runs one session per core). No query depends
    on ``threads``."""
    if state.dim != scenario.n_features:
        raise ValueError(f"state has {state.dim} features, the scenario {scenario.n_features}")
    opts = options_of(state.method) if options is None else options
    ctx = Context(scenario, state, solver or state.solver, cache, opts, threads=threads)
    tied = [a for a in state.answers if a["choice"] == SAME and not _differ(a["phi_current"], ctx.phi_current)]
    cands = [
        c
        for c in get(state.method)(ctx)
        if ctx.differs(c.phi) and not any(not _differ(a["phi_new"], c.phi) for a in tied)
    ]
    if not cands:
        return Query(state.method, state.step, ctx.current, None, ctx.phi_current, None, None, 0.0, True)
    best = max(cands, key=lambda c: c.score)
    return Query(state.method, state.step, ctx.current, best.tours, ctx.phi_current, best.phi, best.w, best.score)


def record(scenario: Scenario, state: LearnerState, query: Query, choice: int) -> LearnerState:
    """Apply the user's answer (0 keeps T_curr, 1 takes T_new, :data:`SAME` about the same: T_curr kept, two
    cuts) and return the next state."""
    if query.converged or query.new is None:
        raise ValueError("cannot record an answer to a converged query")
    if choice not in (0, 1, SAME):
        raise ValueError(f"choice must be 0 (keep current), 1 (take new) or {SAME} (about the same), got {choice!r}")
    if query.step != state.step:
        raise ValueError(f"query is for step {query.step}, the state is at step {state.step}")
    phi_c = features(scenario, query.current)
    phi_n = features(scenario, query.new)
    d = (phi_n - phi_c) if choice == 1 else (phi_c - phi_n)
    cuts = list(state.cuts)
    informative = bool(np.any(np.abs(d) > FEATURE_ATOL))
    if informative and choice == SAME:
        cuts += [[float(x) for x in TIE_BAND + s * d] for s in (1.0, -1.0)]
    elif informative:
        cuts.append([float(x) for x in d])
    current = [[int(v) for v in t] for t in (query.new if choice == 1 else query.current)]  # SAME keeps T_curr
    answers = list(state.answers) + [
        {
            "step": state.step,
            "choice": int(choice),
            "cut": informative,
            "phi_current": [float(x) for x in phi_c],
            "phi_new": [float(x) for x in phi_n],
        }
    ]
    return LearnerState(
        state.method, state.seed, state.solver, state.dim, current, cuts, answers, state.step + 1, dict(state.marks)
    )


def mark(scenario: Scenario, state: LearnerState, region: int, what: str | None) -> LearnerState:
    """The state with region ``region``'s mark set to ``what`` (:data:`MATTERS` or :data:`NOT_OF_INTEREST`),
    or cleared with ``None``; nothing else changes."""
    if isinstance(region, bool) or not isinstance(region, (int, np.integer)) or not 0 <= region < scenario.n_regions:
        raise ValueError(f"region must be an index in 0..{scenario.n_regions - 1}, got {region!r}")
    if what is not None and what not in MARKS:
        raise ValueError(f"a mark is one of {', '.join(MARKS)} (or None to clear it), got {what!r}")
    marks = dict(state.marks)
    marks.pop(int(region), None)  # a region marked again counts as marked now
    if what is not None:
        marks[int(region)] = what
    return dataclasses.replace(state, marks=marks)


def _differ(a: object, b: np.ndarray) -> bool:
    return bool(np.max(np.abs(np.asarray(a, dtype=float) - b), initial=0.0) > FEATURE_ATOL)


def estimate_kind(method: str) -> str:
    """Which estimate :func:`estimate` returns for sessions of ``method``: ``"posterior-mean"``,
    ``"chebyshev-centre"``, or ``"custom"`` for an untagged estimator."""
    return str(getattr(_estimator_of(method), "kind", "custom"))


def _estimator_of(method: str) -> Estimator:
    """The estimator registered with ``method``'s generator; the centre for one put into ``GENERATORS`` without
    :func:`register`. An unknown method is a clear error."""
    get(method)
    return ESTIMATORS.get(method, chebyshev_estimate)


def estimate(scenario: Scenario, state: LearnerState, options: Any = None) -> np.ndarray:
    """The weight estimate shown to users and exported: the point estimate of the session learner's belief,
    as registered with its generator (:func:`register`).

    * ``default``: the posterior mean (:func:`.bayes.posterior_mean`);
    * every other method: the Chebyshev centre of the consistent polytope, the paper's belief.
    """
    if state.dim != scenario.n_features:
        raise ValueError(f"state has {state.dim} features, the scenario {scenario.n_features}")
    return _estimator_of(state.method)(scenario, state, options_of(state.method) if options is None else options)
