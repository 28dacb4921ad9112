"""Learner state, queries, the context a query generator sees, and the registry of generators by name
(paper Section IV: the loop of Algorithm 2 keeps T_curr and the cuts ``phi(preferred) - phi(other)``).

A generator maps a :class:`Context` to a list of :class:`Candidate` plans with scores and is registered under
a name (:func:`register`), like APReL's query optimisers; experiments and the app pick learners by that name.
A generator may register the point estimate of its belief with it (``ESTIMATORS``); the others get the
Chebyshev centre of the consistent polytope, the paper's belief. A generator with knobs registers its options
too (``OPTIONS``: any immutable value, typically a frozen dataclass with ``replace`` and ``to_dict``); the
registry and :class:`Context` pass them along without knowing what they are.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import planning
from ..features import features
from ..scenario import Scenario
from .polytope import Polytope

#: Probability that a recorded cut is correct (Algorithm 2, Section V-A).
P_CUT = 0.8
#: The learners' band of "about the same" (:data:`core.users.SAME`), in reward units (weights on the simplex):
#: the answer says ``|R(T_new, w) - R(T_curr, w)| <= TIE_BAND``. Small against the best tours' reward, so
#: "same" says only that the person cannot tell the plans apart: it cuts away the weights under which one plan
#: is clearly better (its size on the 17 zones: docs/research-notes.md, "'About the same' answers, by learner").
TIE_BAND = 0.03
#: Two feature vectors closer than this are the same tours as far as any reward can tell.
FEATURE_ATOL = 1e-9
#: What a person may say about a region besides their answers: it matters to them, or it is not of interest.
MATTERS, NOT_OF_INTEREST = "matters", "not-of-interest"
MARKS = (MATTERS, NOT_OF_INTEREST)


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
    #: The person's marks on regions, by region index (``MATTERS`` or ``NOT_OF_INTEREST``), in the order made
    #: (a region marked again moves to the end); an unmarked region is unknown, not unimportant.
    marks: dict[int, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "seed": int(self.seed),
            "solver": self.solver,
            "dim": int(self.dim),
            "current": [[int(v) for v in t] for t in self.current],
            "cuts": [[float(x) for x in c] for c in self.cuts],
            "answers": [dict(a) for a in self.answers],
            "step": int(self.step),
            "marks": [[int(r), str(m)] for r, m in self.marks.items()],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnerState:
        try:
            return cls(
                method=str(data["method"]),
                seed=int(data["seed"]),
                solver=str(data["solver"]),
                dim=int(data["dim"]),
                current=[[int(v) for v in t] for t in data["current"]],
                cuts=[[float(x) for x in c] for c in data.get("cuts", [])],
                answers=[dict(a) for a in data.get("answers", [])],
                step=int(data.get("step", 0)),
                marks={int(r): _mark_word(m) for r, m in data.get("marks", [])},
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a learner state: {exc}") from None

    def answered_regions(self, n_regions: int) -> np.ndarray:
        """Which regions some recorded answer traded (a cut with weight on them), per region: of the others the
        learner knows only what its prior and the marks say."""
        cuts = np.asarray(self.cuts, dtype=float)
        if not len(cuts):
            return np.zeros(n_regions, dtype=bool)
        return np.any(cuts.reshape(len(cuts), n_regions, -1) != 0.0, axis=(0, 2))

    def tours(self) -> tuple[np.ndarray, ...]:
        return tuple(np.asarray(t, dtype=np.int64) for t in self.current)

    def polytope(self) -> Polytope:
        return Polytope(self.dim, np.asarray(self.cuts, dtype=float).reshape(-1, self.dim))


def _mark_word(mark: object) -> str:
    if mark not in MARKS:
        raise ValueError(f"a mark is one of {', '.join(MARKS)}, got {mark!r}")
    return str(mark)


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
            "method": self.method,
            "step": self.step,
            "converged": self.converged,
            "score": float(self.score),
            "current": [[int(v) for v in t] for t in self.current],
            "new": None if self.new is None else [[int(v) for v in t] for t in self.new],
            "phi_current": as_list(self.phi_current),
            "phi_new": as_list(self.phi_new),
            "w_new": as_list(self.w_new),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Query:
        """The inverse of :meth:`to_dict` (a query stored with the question it was shown as)."""
        arr = lambda x: None if x is None else np.asarray(x, dtype=float)  # noqa: E731
        tours = lambda ts: None if ts is None else tuple(np.asarray(t, dtype=np.int64) for t in ts)  # noqa: E731
        return cls(
            method=d["method"],
            step=int(d["step"]),
            current=tuple(np.asarray(t, dtype=np.int64) for t in d["current"]),
            new=tours(d["new"]),
            phi_current=np.asarray(d["phi_current"], dtype=float),
            phi_new=arr(d["phi_new"]),
            w_new=arr(d["w_new"]),
            score=float(d.get("score", 0.0)),
            converged=bool(d.get("converged", False)),
        )


@dataclass(frozen=True)
class Candidate:
    w: np.ndarray
    tours: tuple[np.ndarray, ...]
    phi: np.ndarray
    score: float


class Context:
    """What a generator sees: the scenario, state, its random stream, a (cached) planner, and the options the
    session's learner registered (or the caller's variant of them), which only the learner reads.

    ``threads``: how many threads a question plans on (:meth:`plan_many`, :meth:`map`); every core by default,
    since a person or a script waits for the question; a process that already runs one session per core (the
    experiment runner's workers) passes 1. No question or plan depends on it."""

    def __init__(
        self,
        scenario: Scenario,
        state: LearnerState,
        solver: str,
        cache: dict | None,
        options: Any = None,
        *,
        threads: int | None = None,
    ) -> None:
        self.scenario = scenario
        self.state = state
        self.solver = solver
        self.options = options
        self.threads = planning.CORES if threads is None else max(1, int(threads))
        self.rng = np.random.default_rng([int(state.seed), int(state.step)])
        self.cache = {} if cache is None else cache
        self.current = state.tours()
        self.phi_current = features(scenario, self.current)
        self.polytope = state.polytope()
        self.dim = state.dim

    def plan(
        self,
        w: np.ndarray,
        solver: str | None = None,
        start: tuple[np.ndarray, ...] | None = None,
        **options: Any,
    ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """GTOP(w) with the session's solver (or ``solver``), from ``start`` tours when given (a warm start,
        :func:`core.planning.solve`); memoised on the exact weights and start."""
        w = np.asarray(w, dtype=float)
        solver = solver or self.solver
        key = (solver, tuple(sorted(options.items())), _tours_key(start), w.tobytes())
        hit = self.cache.get(key)
        if hit is None:
            p = planning.solve(self.scenario, w, solver=solver, seed=0, start=start, **options)
            hit = (p.tours, p.features(self.scenario))
            self.cache[key] = hit
        return hit

    def plan_many(
        self, ws: list[np.ndarray], start: tuple[np.ndarray, ...] | None = None
    ) -> list[tuple[tuple[np.ndarray, ...], np.ndarray]]:
        """:meth:`plan` for several weight vectors with the session's solver, the ones not memoised yet
        planned in one call (:func:`core.planning.solve_many`): the same plans, less overhead."""
        ws = [np.asarray(w, dtype=float) for w in ws]
        keys = [(self.solver, (), _tours_key(start), w.tobytes()) for w in ws]
        todo = [i for i, k in enumerate(keys) if k not in self.cache]
        fresh: dict[bytes, int] = {}
        for i in todo:
            fresh.setdefault(keys[i][3], i)  # equal weights are planned once
        order = list(fresh.values())
        plans = planning.solve_many(
            self.scenario, [ws[i] for i in order], self.solver, seed=0, start=start, threads=self.threads
        )
        for i, p in zip(order, plans, strict=True):
            self.cache[keys[i]] = (p.tours, p.features(self.scenario))
        return [self.cache[k] for k in keys]

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``[fn(x) for x in items]``, on :attr:`threads` threads when there are several: for planning
        calls (:meth:`plan`), whose compiled planners release the GIL and whose plans depend on their
        arguments alone, so the results are the same in any order."""
        n = min(self.threads, len(items))
        if n <= 1:
            return [fn(x) for x in items]
        with ThreadPoolExecutor(max_workers=n, thread_name_prefix="tourpref-question") as pool:
            return list(pool.map(fn, items))

    def candidate(self, w: np.ndarray, score_fn: Callable[[np.ndarray, np.ndarray], float]) -> Candidate:
        tours, phi = self.plan(w)
        return Candidate(np.asarray(w, dtype=float), tours, phi, float(score_fn(w, phi)))

    def candidates(
        self,
        ws: list[np.ndarray],
        score_fn: Callable[[np.ndarray, np.ndarray], float],
        start: tuple[np.ndarray, ...] | None = None,
    ) -> list[Candidate]:
        """:meth:`candidate` for several weight vectors, planned together (from ``start`` when given)."""
        return [
            Candidate(np.asarray(w, dtype=float), tours, phi, float(score_fn(w, phi)))
            for w, (tours, phi) in zip(ws, self.plan_many(ws, start), strict=True)
        ]

    def differs(self, phi: np.ndarray) -> bool:
        # not allclose(phi, phi_current, atol, rtol=0), written out: it runs for every candidate
        return bool(np.max(np.abs(np.asarray(phi) - self.phi_current), initial=0.0) > FEATURE_ATOL)

    def flip_draws(self, n: int, p: float = P_CUT) -> list[tuple[Polytope, float]]:
        """Algorithm 2's ProbableRegions: ``n`` draws that reverse each cut independently with probability
        ``1 - p``, as (polytope, probability ``prod p (kept) (1 - p) (reversed)``). Emptiness is not checked
        (an LP on an empty one returns None, which the caller skips: one LP instead of two)."""
        cuts = self.polytope.cuts
        out = []
        for _ in range(n):
            flips = self.rng.random(len(cuts)) < (1.0 - p)
            prob = float(np.prod(np.where(flips, 1.0 - p, p)))
            out.append((Polytope(self.dim, cuts * np.where(flips, -1.0, 1.0)[:, None]), prob))
        return out


Generator = Callable[[Context], list[Candidate]]
#: The point estimate of a learner's belief (shown to users and exported), a pure function of its state and
#: the learner's options.
Estimator = Callable[[Scenario, "LearnerState", Any], np.ndarray]
GENERATORS: dict[str, Generator] = {}
ESTIMATORS: dict[str, Estimator] = {}
#: Once-per-scenario work of a generator, by name, that can be done ahead of its first question, given its
#: options and the threads to plan on; it returns what it built (picklable, e.g. a plan library), which
#: another process can adopt instead of building it again, or None.
Preparer = Callable[[Scenario, Any, int], Any]
PREPARERS: dict[str, Preparer] = {}
#: Each generator's options as registered (None for a learner without knobs).
OPTIONS: dict[str, Any] = {}


def register(
    name: str, estimate: Estimator | None = None, prepare: Preparer | None = None, options: Any = None
) -> Callable[[Generator], Generator]:
    """Register a query generator under ``name``, with the estimate of its belief (default: the Chebyshev
    centre of the consistent polytope), its options (what :attr:`Context.options` holds unless a caller
    passes a variant) and, if it has any, its once-per-scenario work (``prepare``)."""

    def deco(fn: Generator) -> Generator:
        GENERATORS[name] = fn
        ESTIMATORS[name] = estimate or chebyshev_estimate
        OPTIONS[name] = options
        if prepare is not None:
            PREPARERS[name] = prepare
        else:
            PREPARERS.pop(name, None)
        return fn

    return deco


def options_of(name: str) -> Any:
    """The options ``name``'s generator registered (None when it has none); an unknown name is a clear error."""
    get(name)
    return OPTIONS.get(name)


def get(name: str) -> Generator:
    try:
        return GENERATORS[name]
    except KeyError:
        raise ValueError(f"unknown query method {name!r}; choose one of {sorted(GENERATORS)}") from None


def estimate_of_kind(kind: str) -> Callable[[Estimator], Estimator]:
    """Tag an estimator with the name of the estimate it returns (shown on result pages and in exports)."""

    def deco(fn: Estimator) -> Estimator:
        fn.kind = kind  # type: ignore[attr-defined]
        return fn

    return deco


@estimate_of_kind("chebyshev-centre")
def chebyshev_estimate(scenario: Scenario, state: LearnerState, options: Any = None) -> np.ndarray:
    """The Chebyshev centre of the consistent polytope (the paper's belief; never empty, so never None)."""
    cc = state.polytope().consistent().chebyshev_centre()
    assert cc is not None  # consistent() is never empty
    return cc[0]


def _tours_key(tours: tuple[np.ndarray, ...] | None) -> tuple[bytes, ...] | None:
    """A hashable key of a fleet's tours (robot boundaries kept)."""
    return None if tours is None else tuple(np.asarray(t, dtype=np.int64).tobytes() for t in tours)
