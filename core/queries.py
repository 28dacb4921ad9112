"""Query generation for learning from choice (paper Section IV, Algorithm 2; SPEC sections 3-4).

Contract (stable; the web app codes against it)
------------------------------------------------
The learner state is plain, JSON-serialisable data::

    state = start(scenario, method="default", seed=0, solver="default")   # T_curr = GTOP(w = 1)
    query = propose(scenario, state)             # -> Query; query.converged means nothing informative is left
    state = record(scenario, state, query, choice)   # choice 0: the user keeps T_curr, 1: prefers T_new
    w_hat = estimate(scenario, state)            # weight estimate shown to users and exported
    blob = state.to_dict(); state = LearnerState.from_dict(blob)   # store / rebuild exactly

* ``propose`` never mutates the state and is a pure function of ``(scenario, state, solver)``: its randomness
  comes from ``numpy.random.default_rng([state.seed, state.step])``, so a rebuilt state proposes the identical
  query. Planner calls use ``seed=0``, so a plan depends only on its weights (this also makes them cacheable).
* A query's two options never have identical features: if a generator finds only such options it proposes
  something else (see each generator), and when nothing is left the returned query has ``converged=True``
  and ``new is None``. Recording a converged query is an error.
* ``record`` returns a new state: the answer is appended, the cut ``phi(preferred) - phi(other)`` is added
  (never a zero cut; SPEC section 2), the preferred tours become ``T_curr`` and ``step`` advances by one.
* Inconsistent answers never make the loop fail: generators work on probable regions (which skip empty
  polyhedra) or on :meth:`core.polytope.Polytope.consistent`, which always gives a non-empty polytope.
* The final answer of a session is ``state.current`` (T_curr).

Generators are registered by name (``GENERATORS``, :func:`register`, :func:`get`), like APReL's query
optimisers. Each one maps a :class:`Context` to a list of :class:`Candidate` plans with scores; the common
driver keeps the best-scoring candidate whose features differ from ``phi(T_curr)``. A generator may register
the point estimate of its belief with it (``ESTIMATORS``, used by :func:`estimate`); the others get the
Chebyshev centre.

``max-regret``
    The paper's Algorithm 2: N = 10 probable regions (each cut kept with P(c) = 0.8), for each the LP
    ``w_j = argmin_{w in P_j} phi(T_curr) . w`` (Problem 5, the max-regret upper bound), ``T_j = GTOP(w_j)``,
    score ``P(P_j) (phi(T_j) - phi(T_curr)) . w_j``.
``max-regret-deterministic``
    Section IV-A: N = 1, no flips, the LP over P(Q) itself. If ``T_new`` equals ``T_curr`` it has converged
    (Proposition 1: with an exact GTOP solver T_curr is then optimal).
``random-uniform``
    ``w_new`` uniform on the simplex, ignoring the cuts.
``random-posterior``
    One probable region, ``w_new = argmin d . w`` for ``d`` uniform in ``[-1, 1]^D``.
``information-gain``
    N = 10 Random-Posterior candidates scored by the mutual information of Biyik et al. 2019 (CoRL,
    "Asking Easy Questions", Eq. 4) over M = 300 hit-and-run samples of one probable region, Boltzmann
    likelihood with beta = 20.
``default``
    The project's learner (see :func:`_default`): a Bayesian posterior with the paper's one-decay-per-region
    user model (:mod:`core.posterior`), candidates planned for the posterior mean and posterior samples, each
    scored by its expected improvement under Boltzmann acceptance plus a one-step lookahead.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import planning
from .features import features
from .polytope import Polytope
from . import posterior
from .posterior import ParticleCache
from .scenario import Scenario
from .users import BETA, decays_of, region_weights

#: Probability that a recorded cut is correct (Algorithm 2, Section V-A).
P_CUT = 0.8
#: Probable regions per max-regret query (Section V-A).
N_REGIONS = 10
#: Weight samples for information gain (Section V-B).
M_SAMPLES = 300
#: Attempts for the random generators to find a plan that differs from T_curr before reporting convergence.
RANDOM_TRIES = 10
#: Two feature vectors closer than this are the same tours as far as any reward can tell.
FEATURE_ATOL = 1e-9


# -- state and queries ---------------------------------------------------------------------------------------
@dataclass
class LearnerState:
    """Everything a learning session needs, as plain data (lists, numbers, strings)."""

    method: str
    seed: int
    solver: str
    dim: int
    current: list[list[int]]
    cuts: list[list[float]] = field(default_factory=list)
    answers: list[dict[str, Any]] = field(default_factory=list)
    step: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method, "seed": int(self.seed), "solver": self.solver, "dim": int(self.dim),
            "current": [[int(v) for v in t] for t in self.current],
            "cuts": [[float(x) for x in c] for c in self.cuts],
            "answers": [dict(a) for a in self.answers],
            "step": int(self.step),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "LearnerState":
        try:
            return cls(
                method=str(data["method"]), seed=int(data["seed"]), solver=str(data["solver"]),
                dim=int(data["dim"]), current=[[int(v) for v in t] for t in data["current"]],
                cuts=[[float(x) for x in c] for c in data.get("cuts", [])],
                answers=[dict(a) for a in data.get("answers", [])], step=int(data.get("step", 0)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a learner state: {exc}") from None

    def tours(self) -> tuple[np.ndarray, ...]:
        return tuple(np.asarray(t, dtype=np.int64) for t in self.current)

    def polytope(self) -> Polytope:
        return Polytope(self.dim, np.asarray(self.cuts, dtype=float).reshape(-1, self.dim))


@dataclass(frozen=True)
class Query:
    """Two options for the user: ``current`` (T_curr) and ``new`` (T_new), or a convergence report."""

    method: str
    step: int
    current: tuple[np.ndarray, ...]
    new: tuple[np.ndarray, ...] | None
    phi_current: np.ndarray
    phi_new: np.ndarray | None
    w_new: np.ndarray | None
    score: float = 0.0
    converged: bool = False

    def to_dict(self) -> dict[str, Any]:
        as_list = lambda a: None if a is None else [float(x) for x in a]  # noqa: E731
        return {
            "method": self.method, "step": self.step, "converged": self.converged, "score": float(self.score),
            "current": [[int(v) for v in t] for t in self.current],
            "new": None if self.new is None else [[int(v) for v in t] for t in self.new],
            "phi_current": as_list(self.phi_current), "phi_new": as_list(self.phi_new),
            "w_new": as_list(self.w_new),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Query":
        """The inverse of :meth:`to_dict` (a query stored with the question it was shown as)."""
        arr = lambda x: None if x is None else np.asarray(x, dtype=float)  # noqa: E731
        tours = lambda ts: None if ts is None else tuple(np.asarray(t, dtype=np.int64) for t in ts)  # noqa: E731
        return cls(
            method=d["method"], step=int(d["step"]), current=tours(d["current"]), new=tours(d["new"]),
            phi_current=arr(d["phi_current"]), phi_new=arr(d["phi_new"]), w_new=arr(d["w_new"]),
            score=float(d.get("score", 0.0)), converged=bool(d.get("converged", False)),
        )


@dataclass(frozen=True)
class Candidate:
    w: np.ndarray
    tours: tuple[np.ndarray, ...]
    phi: np.ndarray
    score: float


class Context:
    """What a generator sees: the scenario, state, its random stream and a (cached) planner."""

    def __init__(self, scenario: Scenario, state: LearnerState, solver: str, cache: dict | None,
                 options: "DefaultOptions | None" = None) -> None:
        self.scenario = scenario
        self.state = state
        self.solver = solver
        self.options = DEFAULT_OPTIONS if options is None else options
        self.rng = np.random.default_rng([int(state.seed), int(state.step)])
        self.cache = {} if cache is None else cache
        self.current = state.tours()
        self.phi_current = features(scenario, self.current)
        self.polytope = state.polytope()
        self.dim = state.dim

    def plan(
        self, w: np.ndarray, solver: str | None = None, **options: Any
    ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """GTOP(w) with the session's solver (or ``solver``); memoised on the exact weights."""
        w = np.asarray(w, dtype=float)
        solver = solver or self.solver
        key = (solver, tuple(sorted(options.items())), w.tobytes())
        hit = self.cache.get(key)
        if hit is None:
            p = planning.solve(self.scenario, w, solver=solver, seed=0, **options)
            hit = (p.tours, p.features(self.scenario))
            self.cache[key] = hit
        return hit

    def plan_many(self, ws: list[np.ndarray]) -> list[tuple[tuple[np.ndarray, ...], np.ndarray]]:
        """:meth:`plan` for several weight vectors with the session's solver, the ones not memoised yet
        planned in one call (:func:`core.planning.solve_many`): the same plans, less overhead."""
        ws = [np.asarray(w, dtype=float) for w in ws]
        keys = [(self.solver, (), w.tobytes()) for w in ws]
        todo = [i for i, k in enumerate(keys) if k not in self.cache]
        fresh: dict[bytes, int] = {}
        for i in todo:
            fresh.setdefault(keys[i][2], i)  # equal weights are planned once
        order = list(fresh.values())
        for i, p in zip(order, planning.solve_many(self.scenario, [ws[i] for i in order], self.solver, seed=0)):
            self.cache[keys[i]] = (p.tours, p.features(self.scenario))
        return [self.cache[k] for k in keys]

    def candidate(self, w: np.ndarray, score_fn: Callable[[np.ndarray, np.ndarray], float]) -> Candidate:
        tours, phi = self.plan(w)
        return Candidate(np.asarray(w, dtype=float), tours, phi, float(score_fn(w, phi)))

    def candidates(self, ws: list[np.ndarray], score_fn: Callable[[np.ndarray, np.ndarray], float]) -> list[Candidate]:
        """:meth:`candidate` for several weight vectors, planned together."""
        return [Candidate(np.asarray(w, dtype=float), tours, phi, float(score_fn(w, phi)))
                for w, (tours, phi) in zip(ws, self.plan_many(ws))]

    def differs(self, phi: np.ndarray) -> bool:
        # not allclose(phi, phi_current, atol, rtol=0), written out: it runs for every candidate
        return bool(np.max(np.abs(np.asarray(phi) - self.phi_current), initial=0.0) > FEATURE_ATOL)

    def flip_draws(self, n: int, p: float = P_CUT) -> list[tuple[Polytope, float]]:
        """``n`` probable regions as (polytope, probability), emptiness not checked (an LP on an empty one
        returns None, which the caller skips: one LP instead of two)."""
        cuts = self.polytope.cuts
        out = []
        for _ in range(n):
            flips = self.rng.random(len(cuts)) < (1.0 - p)
            prob = float(np.prod(np.where(flips, 1.0 - p, p)))
            out.append((Polytope(self.dim, cuts * np.where(flips, -1.0, 1.0)[:, None]), prob))
        return out


Generator = Callable[[Context], list[Candidate]]
#: The point estimate of a learner's belief (shown to users and exported), a pure function of its state.
Estimator = Callable[[Scenario, "LearnerState", "DefaultOptions"], np.ndarray]
GENERATORS: dict[str, Generator] = {}
ESTIMATORS: dict[str, Estimator] = {}


def register(name: str, estimate: Estimator | None = None) -> Callable[[Generator], Generator]:
    """Register a query generator under ``name``, with the estimate of its belief (default: the Chebyshev
    centre of the consistent polytope, SPEC section 3)."""

    def deco(fn: Generator) -> Generator:
        GENERATORS[name] = fn
        ESTIMATORS[name] = estimate or _chebyshev_estimate
        return fn

    return deco


def get(name: str) -> Generator:
    try:
        return GENERATORS[name]
    except KeyError:
        raise ValueError(f"unknown query method {name!r}; choose one of {sorted(GENERATORS)}") from None


# -- the loop ------------------------------------------------------------------------------------------------
#: The planner queries use unless told otherwise: the fast mode (greedy + one local-search descent). A
#: query of ``default`` plans about 15 candidates, so the ~0.5 s iterated local search would be too slow.
QUERY_SOLVER = "local"


def start(scenario: Scenario, method: str = "default", seed: int = 0, solver: str = QUERY_SOLVER) -> LearnerState:
    """A fresh session: ``T_curr = GTOP(w = 1)`` (SPEC section 3), planned by ``solver`` (kept in the state)."""
    get(method)
    plan = planning.solve(scenario, np.ones(scenario.n_features), solver=solver, seed=0)
    return LearnerState(
        method=method, seed=int(seed), solver=solver, dim=scenario.n_features,
        current=[[int(v) for v in t] for t in plan.tours],
    )


def propose(
    scenario: Scenario, state: LearnerState, solver: str | None = None, *, cache: dict | None = None,
    options: DefaultOptions | None = None,
) -> Query:
    """The next query of ``state.method``; ``converged=True`` when no option differing from T_curr is found.
    ``options`` are the default learner's knobs (:data:`DEFAULT_OPTIONS` unless given)."""
    if state.dim != scenario.n_features:
        raise ValueError(f"state has {state.dim} features, the scenario {scenario.n_features}")
    ctx = Context(scenario, state, solver or state.solver, cache, options)
    cands = [c for c in get(state.method)(ctx) if ctx.differs(c.phi)]
    if not cands:
        return Query(state.method, state.step, ctx.current, None, ctx.phi_current, None, None, 0.0, True)
    best = max(cands, key=lambda c: c.score)
    return Query(state.method, state.step, ctx.current, best.tours, ctx.phi_current, best.phi, best.w, best.score)


def record(scenario: Scenario, state: LearnerState, query: Query, choice: int) -> LearnerState:
    """Apply the user's answer (0 keeps T_curr, 1 takes T_new) and return the next state."""
    if query.converged or query.new is None:
        raise ValueError("cannot record an answer to a converged query")
    if choice not in (0, 1):
        raise ValueError(f"choice must be 0 (keep current) or 1 (take new), got {choice!r}")
    if query.step != state.step:
        raise ValueError(f"query is for step {query.step}, the state is at step {state.step}")
    phi_c = features(scenario, query.current)
    phi_n = features(scenario, query.new)
    d = (phi_n - phi_c) if choice == 1 else (phi_c - phi_n)
    cuts = list(state.cuts)
    informative = bool(np.any(np.abs(d) > FEATURE_ATOL))
    if informative:
        cuts.append([float(x) for x in d])
    current = [[int(v) for v in t] for t in (query.new if choice == 1 else query.current)]
    answers = list(state.answers) + [{
        "step": state.step, "choice": int(choice), "cut": informative,
        "phi_current": [float(x) for x in phi_c], "phi_new": [float(x) for x in phi_n],
    }]
    return LearnerState(state.method, state.seed, state.solver, state.dim, current, cuts, answers, state.step + 1)


def _estimator(kind: str) -> Callable[[Estimator], Estimator]:
    """Tag an estimator with the name of the estimate it returns (shown on result pages and in exports)."""

    def deco(fn: Estimator) -> Estimator:
        fn.kind = kind  # type: ignore[attr-defined]
        return fn

    return deco


def estimate_kind(method: str) -> str:
    """Which estimate :func:`estimate` returns for sessions of ``method``: ``"posterior-mean"``,
    ``"chebyshev-centre"``, or ``"custom"`` for an untagged estimator."""
    return str(getattr(_estimator_of(method), "kind", "custom"))


def _estimator_of(method: str) -> Estimator:
    """The estimator registered with ``method``'s generator; the centre for one put into ``GENERATORS`` without
    :func:`register`. An unknown method is a clear error."""
    get(method)
    return ESTIMATORS.get(method, _chebyshev_estimate)


def estimate(scenario: Scenario, state: LearnerState, options: DefaultOptions | None = None) -> np.ndarray:
    """The weight estimate shown to users and exported: the point estimate of the session learner's belief,
    as registered with its generator (:func:`register`).

    * ``default``: the posterior mean (:func:`_posterior_mean`);
    * every other method: the Chebyshev centre of the consistent polytope (SPEC section 3), the paper's belief.
    """
    if state.dim != scenario.n_features:
        raise ValueError(f"state has {state.dim} features, the scenario {scenario.n_features}")
    return _estimator_of(state.method)(scenario, state, DEFAULT_OPTIONS if options is None else options)


@_estimator("chebyshev-centre")
def _chebyshev_estimate(scenario: Scenario, state: LearnerState, options: DefaultOptions | None = None) -> np.ndarray:
    """The Chebyshev centre of the consistent polytope (SPEC section 3)."""
    cc = state.polytope().consistent().chebyshev_centre()
    assert cc is not None  # consistent() is never empty
    return cc[0]


# -- generators ----------------------------------------------------------------------------------------------
def _regret(ctx: Context) -> Callable[[np.ndarray, np.ndarray], float]:
    return lambda w, phi: float((phi - ctx.phi_current) @ w)


@register("max-regret")
def _max_regret(ctx: Context, n: int = N_REGIONS, p: float = P_CUT) -> list[Candidate]:
    """Algorithm 2 with N probable regions and static P(c)."""
    ws, probs = [], []
    for poly, prob in ctx.flip_draws(n, p):
        w = poly.minimize(ctx.phi_current)
        if w is None:
            continue  # empty probable region: skipped, as in Algorithm 2
        ws.append(w)
        probs.append(prob)
    out = [Candidate(w, tours, phi, prob * float((phi - ctx.phi_current) @ w))
           for w, prob, (tours, phi) in zip(ws, probs, ctx.plan_many(ws))]
    if not out:  # every draw empty: fall back to the consistent polytope
        w = ctx.polytope.consistent().minimize(ctx.phi_current)
        if w is not None:
            out.append(ctx.candidate(w, _regret(ctx)))
    return out


#: A cut whose regret at its own weights is below this does not remove them (Lemma 1: not a valid cut).
REGRET_TOL = 1e-9
#: Interior samples the deterministic method tries when the LP vertex gives no valid cut.
DETERMINISTIC_SAMPLES = 5


@register("max-regret-deterministic")
def _max_regret_deterministic(ctx: Context) -> list[Candidate]:
    """Section IV-A: ``w_new = argmin_{w in P(Q)} phi(T_curr) . w`` (its consistent part if a noisy answer
    emptied it), ``T_new = GTOP(w_new)``.

    If ``T_new`` has no regret at ``w_new`` the cut is not valid (Lemma 1): the user keeps ``T_curr``, the cut
    does not remove ``w_new`` and the same query would repeat forever. The method then tries the midpoint of
    the vertex and the Chebyshev centre, the centre and a few uniform samples of P(Q), and reports
    convergence when ``T_curr`` has no regret at any of them.
    """
    poly = ctx.polytope.consistent()
    vertex = poly.minimize(ctx.phi_current)
    cc = poly.chebyshev_centre()
    if vertex is None or cc is None:
        return []
    tries = [vertex, 0.5 * (vertex + cc[0]), cc[0]]
    seen = []
    for w in tries + list(poly.sample(DETERMINISTIC_SAMPLES, ctx.rng)):
        c = ctx.candidate(w, _regret(ctx))
        if c.score > REGRET_TOL and ctx.differs(c.phi):
            return [c]
        seen.append(c.phi)
    # Alternating maximisation of Problem (4) (convex in w, Lemma 3): for every tour set seen so far, the
    # weights in P where it beats T_curr most; GTOP there has at least that regret.
    seen += [np.asarray(a[key]) for a in ctx.state.answers for key in ("phi_current", "phi_new")]
    for phi in seen:
        w = poly.minimize(ctx.phi_current - phi)
        if w is not None and float((phi - ctx.phi_current) @ w) > REGRET_TOL:
            c = ctx.candidate(w, _regret(ctx))
            if c.score > REGRET_TOL and ctx.differs(c.phi):
                return [c]
    return []


def _first_differing(ctx: Context, draw: Callable[[], np.ndarray | None]) -> list[Candidate]:
    for _ in range(RANDOM_TRIES):
        w = draw()
        if w is None:
            continue
        c = ctx.candidate(w, lambda w, phi: 0.0)
        if ctx.differs(c.phi):
            return [c]
    return []


@register("random-uniform")
def _random_uniform(ctx: Context) -> list[Candidate]:
    return _first_differing(ctx, lambda: ctx.rng.dirichlet(np.ones(ctx.dim)))


def _random_direction_weight(ctx: Context) -> np.ndarray | None:
    poly, _ = ctx.flip_draws(1)[0]
    return poly.minimize(ctx.rng.uniform(-1.0, 1.0, ctx.dim))


@register("random-posterior")
def _random_posterior(ctx: Context) -> list[Candidate]:
    return _first_differing(ctx, lambda: _random_direction_weight(ctx))


def mutual_information(phi_a: np.ndarray, phi_b: np.ndarray, samples: np.ndarray, beta: float = BETA) -> float:
    """Biyik et al. 2019, Eq. 4, for a pairwise query (a, b) and M weight samples (bits)::

        (1/M) sum_w sum_q P(q | w) log2( M P(q | w) / sum_w' P(q | w') )
    """
    pa = accept_probability(samples @ (np.asarray(phi_a) - np.asarray(phi_b)), beta)  # P(choose a | w)
    P = np.stack([pa, 1.0 - pa])  # (2, M)
    M = samples.shape[0]
    tot = P.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(P > 0, P * np.log2(M * P / tot), 0.0)
    return float(terms.sum() / M)


@register("information-gain")
def _information_gain(ctx: Context) -> list[Candidate]:
    poly, _ = ctx.flip_draws(1)[0]
    if not poly.feasible():
        poly = ctx.polytope.consistent()
    samples = poly.sample(M_SAMPLES, ctx.rng)
    ws = [w for w in (_random_direction_weight(ctx) for _ in range(N_REGIONS)) if w is not None]
    return ctx.candidates(ws, lambda w, phi: mutual_information(ctx.phi_current, phi, samples))


@dataclass(frozen=True)
class DefaultOptions:
    """Knobs of the default learner (docs/experiments.md measures them). Immutable and passed explicitly
    (``propose(..., options=)``, ``estimate(..., options=)``), so trials running side by side in one process
    cannot change each other's learner; :meth:`replace` makes a variant for an ablation."""

    prior: str = "decay"        # "decay": one decay per region (paper Sec. V-A); "simplex": uniform on all weights
    shared: float | None = 1.0  # decay prior: Dirichlet concentration of a person's decay shares (None: independent)
    samples: int = 600          # posterior particles the candidates are scored on
    moves: int = 20             # Markov moves of every particle per tempering step of an answer (core.posterior)
    thompson: int = 20          # candidates planned for single posterior samples, besides the posterior mean
    tempered: tuple[float, ...] = ()  # and for mean + t (sample - mean), each t, each sample (off: no consistent gain)
    info: float = 0.02          # weight of the query's mutual information (bits, Biyik et al. 2019)
    lookahead: float = 2.0      # weight of the one-step lookahead value over the candidate pool
    polish: tuple[str, dict[str, Any]] | None = ("ils", {"iterations": 30})  # re-plan the best candidates (None: off)
    polish_top: int = 2         # how many candidates are polished

    def __post_init__(self) -> None:
        if self.prior not in ("decay", "simplex"):
            raise ValueError(f"default-learner option prior must be 'decay' or 'simplex', got {self.prior!r}")
        if int(self.samples) < 1 or int(self.moves) < 0 or int(self.thompson) < 0 or int(self.polish_top) < 0:
            raise ValueError("default-learner options samples >= 1, moves, thompson and polish_top >= 0 are needed")

    def replace(self, **overrides: Any) -> "DefaultOptions":
        """These options with some knobs changed; an unknown knob is a clear error."""
        names = [f.name for f in dataclasses.fields(self)]
        unknown = set(overrides) - set(names)
        if unknown:
            raise ValueError(f"unknown default-learner option(s) {sorted(unknown)}; choose from {names}")
        return dataclasses.replace(self, **overrides)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The default learner as shipped.
DEFAULT_OPTIONS = DefaultOptions()


#: Particles of recent answer sequences, shared by every session of the process: the next question of a session
#: continues from its previous answers' particles (the cache only saves work, see core.posterior.sample).
PARTICLES = ParticleCache(max_bytes=64 * 2**20)


def posterior_samples(scenario: Scenario, cuts: np.ndarray, seed: int,
                      options: DefaultOptions = DEFAULT_OPTIONS) -> np.ndarray:
    """The default learner's belief: weight samples (rows) from the posterior of ``options.prior`` given the
    recorded ``cuts`` in answer order (Boltzmann likelihood, beta = 20), a function of ``(seed, cuts, options)``."""
    cuts = np.asarray(cuts, dtype=float).reshape(-1, scenario.n_features)
    prior = options.prior
    R, G = (scenario.n_regions, len(scenario.gammas)) if prior == "decay" else (scenario.n_features, 1)
    return posterior.sample(prior, R, G, cuts, BETA, int(options.samples), int(seed), moves=int(options.moves),
                            shared=options.shared if prior == "decay" else None, cache=PARTICLES)


@_estimator("posterior-mean")
def _posterior_mean(scenario: Scenario, state: LearnerState, options: DefaultOptions = DEFAULT_OPTIONS) -> np.ndarray:
    """The default learner's estimate: its posterior mean, the weights it plans its own best tours for. The
    random stream comes from the state (seed, step), so a rebuilt state gives the identical estimate.

    Why not the Chebyshev centre (docs/experiments.md, "Which weights to export"): with noisy answers the
    consistent polytope keeps the newest cuts that agree, not the most probable weights; on the 17 zones GTOP
    for the centre after 20 answers reached 0.921 of ``T*``, GTOP for the posterior mean 0.986.
    """
    return posterior_samples(scenario, state.polytope().cuts, state.seed, options).mean(axis=0)


@register("default", estimate=_posterior_mean)
def _default(ctx: Context) -> list[Candidate]:
    """The project's learner: Bayesian, over a soft posterior with the paper's one-decay-per-region user model.

    Why (measured on the 17-zone scenario, docs/experiments.md): the paper's LP optimum is a vertex of P(Q)
    with all weight on one or two basis functions, so T_new chases a single region, the user rejects it and
    the reward ratio stays at its initial value. Here:

    * the belief is the posterior of the Boltzmann user model (:mod:`core.posterior`), so contradictory
      answers only down-weight weights instead of emptying a polytope. Its prior is the paper's model of a
      scientist (Section V-A): each region's value follows one decay, with a person's decay shares unknown
      but shared across regions (``DefaultOptions.prior``, ``.shared``);
    * candidate tours are planned for the posterior mean (the Bayes plan: the reward is linear in ``w``, so
      the tours with the best expected reward are those for the mean weights) and for single posterior
      samples (Thompson-style diversity); optionally (``tempered``) also for points between the mean and
      those samples, which docs/experiments.md measures: no consistent gain for 1.5x the query time, so off. The
      best two are re-planned with the iterated local search
      (the fast planner alone reaches about 0.93 of T* even with the true weights);
    * a candidate's score is the improvement the answer brings in expectation, ``E_w[g P(accept | w)]`` with
      ``g = (phi(T) - phi(T_curr)) . w`` and the Boltzmann acceptance, plus a small mutual-information term
      and a one-step lookahead (:func:`_lookahead`): how much better the best candidate of the pool is
      expected to be once the answer is known. A rejected query then still pays if it tells the pool apart.
      The ablation in docs/experiments.md shows the prior carries the gain; the polish and the lookahead made
      no difference there that 48 users can show;
    * when nothing differs from T_curr the paper's probable regions are the fallback.
    """
    cfg = ctx.options
    samples = posterior_samples(ctx.scenario, ctx.polytope.cuts, ctx.state.seed, cfg)
    k = min(int(cfg.thompson), len(samples))
    mean = samples.mean(axis=0)
    picks = [samples[i] for i in ctx.rng.choice(len(samples), size=k, replace=False)]
    # Tempered Thompson candidates (off by default): a sample's tours are usually a long shot (most of the
    # posterior says the user rejects them); a point between the mean and a sample keeps its direction at less risk.
    weights = [mean] + picks + [mean + float(t) * (x - mean) for t in cfg.tempered for x in picks]

    def score(phi: np.ndarray) -> float:
        gain = samples @ (phi - ctx.phi_current)
        value = expected_improvement(gain)
        return value + float(cfg.info) * mutual_information(ctx.phi_current, phi, samples)

    out = ctx.candidates(weights, lambda w, phi: score(phi))
    ranked = sorted((c for c in out if ctx.differs(c.phi)), key=lambda c: -c.score)
    if not ranked:
        return _max_regret(ctx)
    if cfg.polish:
        name, opts = cfg.polish
        for best in ranked[: int(cfg.polish_top)]:
            tours, phi = ctx.plan(best.w, solver=name, **opts)
            if ctx.differs(phi):
                out.append(Candidate(best.w, tours, phi, score(phi)))
    return _lookahead(ctx, out, samples, float(cfg.lookahead))


def accept_probability(gain: np.ndarray, beta: float = BETA) -> np.ndarray:
    """P(a Boltzmann user takes T_new) for each weight sample's gain (stable logistic)."""
    return np.exp(-np.logaddexp(0.0, -beta * gain))


def expected_improvement(gain: np.ndarray, beta: float = BETA) -> float:
    """The change of T_curr a query is expected to bring, ``E_w[g P(accept | w)]``, from the gains ``g`` of its
    T_new over T_curr under each weight sample: a proposal only pays if the user takes it."""
    return float((gain * accept_probability(gain, beta)).mean())


def _lookahead(ctx: Context, cands: list[Candidate], samples: np.ndarray, lam: float) -> list[Candidate]:
    """Add ``lam`` x the knowledge gradient of each candidate to its score.

    For a query (T_curr, T_c), both answers reweight the posterior samples by their Boltzmann likelihood; the
    knowledge gradient is ``E_answer[max_j E[R(T_j) | answer]] - max_j E[R(T_j)]`` over the pool ``T_j``
    (the candidates and T_curr): the value of what the answer teaches about which tours to propose next.
    It is never negative; it is zero when no answer could change which tours look best.
    """
    if lam == 0 or not cands:
        return cands
    phis = np.stack([ctx.phi_current] + [c.phi for c in cands])
    values = samples @ phis.T  # (samples, pool)
    now = float(values.mean(axis=0).max())
    out = []
    for c in cands:
        p_new = accept_probability(samples @ (c.phi - ctx.phi_current))
        kg = 0.0
        for lik in (p_new, 1.0 - p_new):
            total = float(lik.sum())
            if total > 0:
                kg += total / len(lik) * float((lik @ values / total).max())
        out.append(Candidate(c.w, c.tours, c.phi, c.score + lam * (kg - now)))
    return out


# -- richer-input baselines (fixed weights from w*; SPEC section 4) -----------------------------------------
def baseline_weights(name: str, scenario: Scenario, w_star: np.ndarray) -> np.ndarray:
    """The fixed weights of a richer-input baseline: ``decay``, ``ranking-decay``, ``reward``, ``reward-decay``."""
    n, G = scenario.n_regions, len(scenario.gammas)
    region_w = region_weights(scenario, w_star)
    decay = decays_of(scenario, w_star)
    out = np.zeros((n, G))
    if name == "decay":
        out[np.arange(n), decay] = 1.0
    elif name == "ranking-decay":
        # rank 1 (largest weight) gets n, rank n gets 1; stable order so ties are deterministic
        order = np.argsort(-region_w, kind="stable")
        score = np.empty(n)
        score[order] = np.arange(n, 0, -1)
        out[np.arange(n), decay] = score
    elif name == "reward":
        out[:] = region_w[:, None]
    elif name == "reward-decay":
        out = np.asarray(w_star, dtype=float).reshape(n, G).copy()
    else:
        raise ValueError(f"unknown baseline {name!r}; choose one of {sorted(BASELINES)}")
    return out.reshape(-1)


BASELINES: tuple[str, ...] = ("decay", "ranking-decay", "reward", "reward-decay")
