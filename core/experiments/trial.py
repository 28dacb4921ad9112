"""One trial of the paper's Section V experiments: one simulated user through every learning method.

A *trial* is one simulated user (a user kind and an index): it draws ``w*`` (the user design of Section V-A or
a kind of person outside it, :mod:`core.users`), computes ``T* = GTOP(w*)`` once with the strongest solver
(``--tstar-solver``, the best of ``--tstar-seeds`` runs), then runs every learning method for ``--answers``
answers of a Boltzmann user (beta = 20 unless ``--beta``; with ``--tie-band`` one who may answer "about the
same", :mod:`core.users`) and evaluates every richer-input baseline. The reward ratio after ``k`` answers is
``R(T_curr, w*) / R(T*, w*)``.

Reproducibility: every random stream of a trial comes from ``SeedSequence(seed, spawn_key=(user type index,
trial index))``: the user's weights, the scenario (synthetic runs draw one instance per trial), the learner
seed and the user's answers, which use the same stream for every method so methods see comparable users.
Results do not depend on ``--workers`` or ``--dask``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from .. import learning, planning
from ..features import features, visit_counts
from ..io.geojson import from_geojson, nearest_features
from ..learning.baselines import BASELINES, baseline_weights
from ..learning.bayes import BayesOptions, region_belief
from ..scenario import Scenario, synthetic
from ..users import BETA, SAME, BoltzmannUser, DeterministicUser, choose_marks, user_weights

LEARNERS: tuple[str, ...] = ("default", "max-regret", "information-gain", "random-posterior", "random-uniform")
ALL_METHODS: tuple[str, ...] = LEARNERS + BASELINES
#: Random queries per trial for the calibration figure (does the noisy user pick the better of two plans?).
CALIBRATION_QUERIES = 20
#: Answer counts after which the shipped learner's 90 % intervals of the region shares are checked against the
#: person's true shares (how often they hold them: the intervals' coverage).
COVERAGE_AT = (0, 5, 10, 20)
#: Runs of the T* solver per trial (seeds 0, 1, ...), the best kept: one iterated local search sometimes stalls
#: well below another seed (docs/research-notes.md, "How good is T*?"). The richer-input baselines get the same.
TSTAR_SEEDS = 4


@dataclass(frozen=True)
class ScenarioSpec:
    """How a worker rebuilds the scenario (plain data, so it travels to processes and Dask workers)."""

    regions: str | None
    depot: tuple[float, float] | None
    synthetic: int | None
    robots: int
    budget_factor: float
    scenario_seed: int
    nearest: int | None = None  # with regions: only the features nearest the depot (bigger real maps)
    travel: str = "air"  # with regions: "water" routes round land (core.geography.sea); the paper flies straight

    def build(self, trial_seed: int | None = None) -> Scenario:
        if self.synthetic is not None:
            seed = self.scenario_seed if trial_seed is None else trial_seed
            return _synthetic(self.synthetic, self.robots, seed, self.budget_factor)
        return _regions(
            self.regions, self.depot, self.robots, self.scenario_seed, self.budget_factor, self.nearest, self.travel
        )


@lru_cache(maxsize=4)
def _regions(
    path: str,
    depot: tuple[float, float],
    robots: int,
    seed: int,
    factor: float,
    nearest: int | None,
    travel: str = "air",
) -> Scenario:
    source = path if nearest is None else nearest_features(path, depot, nearest)
    return from_geojson(source, depot, robots=robots, seed=seed, budget_factor=factor, travel=travel)


@lru_cache(maxsize=64)
def _synthetic(n: int, robots: int, seed: int, factor: float) -> Scenario:
    return synthetic(n, robots=robots, seed=seed, budget_factor=factor)


@dataclass(frozen=True)
class TrialSpec:
    scenario: ScenarioSpec
    user_type: str
    type_index: int
    trial: int
    seed: int
    methods: tuple[str, ...]
    answers: int
    solver: str
    tstar_solver: str
    user: str = "boltzmann"
    beta: float = BETA
    #: Overrides of ``core.learning.bayes.BAYES_OPTIONS`` as (key, JSON text) pairs, for ablations of the
    #: default learner.
    default_options: tuple[tuple[str, str], ...] = ()
    tstar_seeds: int = TSTAR_SEEDS
    #: The users answer "about the same" when the rewards are within this band (0: forced choice, the paper's).
    tie_band: float = 0.0
    #: How many regions each person marks (:func:`core.users.choose_marks`), the share of those marks that are
    #: wrong, and when: all before the first question ("start") or spread evenly over the answers ("spread").
    marks: int = 0
    marks_wrong: float = 0.0
    marks_at: str = "start"


def run_trial(spec: TrialSpec, threads: int | None = None) -> dict[str, Any]:
    """Run one simulated user through every method, each question planning on ``threads`` threads (default
    every core). Returns rows, timings and calibration counts."""
    return _run_trial(spec, learner_options(spec.default_options), threads)


def learner_options(overrides: Sequence[tuple[str, str]]) -> BayesOptions:
    """The shipped learner's options (those ``default`` registered) with ``(key, JSON text)`` overrides applied."""
    return learning.options_of("default").replace(**{k: option_value(v) for k, v in overrides})


def option_value(text: str) -> Any:
    value = json.loads(text)
    return tuple(value) if isinstance(value, list) else value


def trial_user(spec: TrialSpec) -> tuple[Scenario, np.ndarray, tuple[np.random.SeedSequence, ...]]:
    """The scenario and hidden weights ``w*`` of one trial, and the seed streams of its learner, user answers
    and calibration queries (all from ``SeedSequence(seed, spawn_key=(type index, trial))``)."""
    ss = np.random.SeedSequence(spec.seed, spawn_key=(spec.type_index, spec.trial))
    s_weights, s_scen, s_learn, s_user, s_calib = ss.spawn(5)
    scen_seed = int(s_scen.generate_state(1)[0]) if spec.scenario.synthetic is not None else None
    sc = spec.scenario.build(scen_seed)
    w_star = user_weights(sc, spec.user_type, np.random.default_rng(s_weights))
    return sc, w_star, (s_learn, s_user, s_calib)


def trial_marks(spec: TrialSpec, sc: Scenario, w_star: np.ndarray) -> dict[int, list[tuple[int, str]]]:
    """The marks the trial's person makes, by the answer they come before (1: before the first question), from
    a stream of their own (the sixth child of the trial's seed), so that people, answers and learners are those
    of the same trial without marks."""
    if spec.marks <= 0:
        return {}
    ss = np.random.SeedSequence(spec.seed, spawn_key=(spec.type_index, spec.trial))
    marks = choose_marks(sc, w_star, spec.marks, np.random.default_rng(ss.spawn(6)[5]), wrong=spec.marks_wrong)
    out: dict[int, list[tuple[int, str]]] = {}
    for j, m in enumerate(marks):
        k = 1 if spec.marks_at == "start" else 1 + (j * spec.answers) // len(marks)
        out.setdefault(k, []).append(m)
    return out


def strongest_plan(spec: TrialSpec, sc: Scenario, w: np.ndarray) -> planning.Plan:
    """GTOP(w) as a trial plans ``T*`` and the richer-input baselines: the best of ``spec.tstar_seeds`` runs of
    ``spec.tstar_solver``."""
    return planning.best_of(sc, w, spec.tstar_solver, seeds=spec.tstar_seeds)


def start_session(
    spec: TrialSpec,
    sc: Scenario,
    w_star: np.ndarray,
    s_learn: np.random.SeedSequence,
    s_user: np.random.SeedSequence,
    method: str,
) -> tuple[learning.LearnerState, Any]:
    """A trial's learner state for ``method`` and its simulated user, seeded from the trial's streams (every
    method of a trial gets the same learner seed and the same answers stream)."""
    state = learning.start(sc, method, seed=int(s_learn.generate_state(1)[0]), solver=spec.solver)
    if spec.user == "deterministic":
        return state, DeterministicUser(w_star, band=spec.tie_band)
    return state, BoltzmannUser(w_star, beta=spec.beta, seed=int(s_user.generate_state(1)[0]), band=spec.tie_band)


@dataclass(frozen=True)
class Step:
    """One question of a simulated session: the ``k``-th query, the user's answer and the state after it."""

    k: int
    query: learning.Query
    #: The user's answer (0 = keep ``T_curr``, 1 = take ``T_new``, :data:`core.users.SAME` = about the same);
    #: ``None`` when the learner converged.
    choice: int | None
    #: The learner state after the answer (before it when converged).
    state: learning.LearnerState
    #: Wall-clock seconds ``learning.propose`` took for this query.
    seconds: float

    @property
    def converged(self) -> bool:
        return self.choice is None


def answer_steps(
    sc: Scenario,
    state: learning.LearnerState,
    user: Any,
    answers: int,
    options: Any = None,
    threads: int | None = None,
    marks: dict[int, list[tuple[int, str]]] | None = None,
) -> Iterator[Step]:
    """The question loop of every simulated session: propose, let ``user`` answer, record; ``answers`` times.
    ``options``: the method's own unless given; ``threads``: the threads each question plans on (default every
    core); ``marks``: the person's marks on regions by the question they are made before (:func:`trial_marks`).

    Stops after a converged query (which is yielded, with ``choice=None``, so callers see why it stopped).
    The trial runner and the research scripts built on it iterate this one loop."""
    cache: dict = {}
    marks = marks or {}
    for k in range(1, answers + 1):
        for region, word in marks.get(k, ()):
            state = learning.mark(sc, state, region, word)
        t0 = time.perf_counter()
        q = learning.propose(sc, state, cache=cache, options=options, threads=threads)
        seconds = time.perf_counter() - t0
        if q.converged:
            yield Step(k, q, None, state, seconds)
            return
        choice = user.choose(q.phi_current, q.phi_new)
        state = learning.record(sc, state, q, choice)
        yield Step(k, q, choice, state, seconds)


def _count_coverage(coverage: dict[str, list[int]], k: str, belief: Any, true_share: np.ndarray) -> None:
    """Add to ``coverage[k]`` how many regions' intervals hold the true share, of how many, and the same for the
    regions the person values (a share of at least a thousandth)."""
    held = (belief.low <= true_share) & (true_share <= belief.high)
    valued = true_share >= 1e-3
    acc = coverage.setdefault(k, [0, 0, 0, 0])
    acc[0] += int(held.sum())
    acc[1] += int(held.size)
    acc[2] += int((held & valued).sum())
    acc[3] += int(valued.sum())


def _run_trial(spec: TrialSpec, options: BayesOptions, threads: int | None) -> dict[str, Any]:
    sc, w_star, (s_learn, s_user, s_calib) = trial_user(spec)
    tstar = strongest_plan(spec, sc, w_star)
    r_star = float(tstar.reward)
    rows: list[dict[str, Any]] = []
    qtimes: dict[str, list[float]] = {}
    same: dict[str, int] = {}
    # questions whose trade (the regions T_new visits more, the regions it visits less) was asked before, and
    # how many were asked, per learner; the shipped learner's interval coverage as [held, regions] per count
    repeats: dict[str, list[int]] = {}
    coverage: dict[str, list[int]] = {}
    true_share = w_star.reshape(sc.n_regions, -1).sum(axis=1) / w_star.sum()
    base = dict(user_type=spec.user_type, trial=spec.trial, tstar_reward=r_star)
    marks = trial_marks(spec, sc, w_star)
    # Marks made by the time of each row's answer count (a mark counts as one interaction, like an answer).
    made = np.cumsum([len(marks.get(k, ())) for k in range(spec.answers + 2)])
    for method in spec.methods:
        if method in BASELINES:
            # Richer-input baselines are planned with the T* solver: Reward+Decay is then T* itself (ratio 1).
            w = baseline_weights(method, sc, w_star)
            plan = tstar if method == "reward-decay" else strongest_plan(spec, sc, w)
            r = float(features(sc, plan.tours) @ w_star)
            rows += [
                dict(base, method=method, answers=k, reward=r, ratio=r / r_star, converged=False, marks=0)
                for k in range(spec.answers + 1)
            ]
            continue
        state, user = start_session(spec, sc, w_star, s_learn, s_user, method)
        r = float(features(sc, state.tours()) @ w_star)
        rows.append(dict(base, method=method, answers=0, reward=r, ratio=r / r_star, converged=False, marks=0))
        times = qtimes.setdefault(method, [])
        k = 0
        # The ablation's options are the shipped learner's; every other method keeps its own.
        own = options if method == "default" else None
        if method == "default" and 0 in COVERAGE_AT:
            first = state
            for region, word in marks.get(1, ()):
                first = learning.mark(sc, first, region, word)
            _count_coverage(coverage, "0", region_belief(sc, first, options), true_share)
        trades: set[tuple[tuple[int, ...], tuple[int, ...]]] = set()
        rep = repeats.setdefault(method, [0, 0])
        for step in answer_steps(sc, state, user, spec.answers, own, threads, marks):
            times.append(step.seconds)
            if step.converged:
                break
            k = step.k
            q = step.query
            assert q.new is not None
            now, new = visit_counts(sc, q.current), visit_counts(sc, q.new)
            trade = (tuple(np.flatnonzero(new > now).tolist()), tuple(np.flatnonzero(new < now).tolist()))
            rep[0] += int(trade in trades)
            rep[1] += 1
            trades.add(trade)
            if method == "default" and k in COVERAGE_AT:
                _count_coverage(coverage, str(k), region_belief(sc, step.state, options), true_share)
            same[method] = same.get(method, 0) + int(step.choice == SAME)
            r = float(features(sc, step.state.tours()) @ w_star)
            row = dict(base, method=method, answers=k, reward=r, ratio=r / r_star, converged=False)
            rows.append(dict(row, marks=int(made[k])))
        # A converged learner asks nothing more: T_curr stays, rows continue to the last answer count.
        rows += [
            dict(base, method=method, answers=j, reward=r, ratio=r / r_star, converged=True, marks=int(made[k]))
            for j in range(k + 1, spec.answers + 1)
        ]
    # Calibration: GTOP for two uniform random weights, does the noisy user pick the better one?
    rng = np.random.default_rng(s_calib)
    agree = total = 0
    for _ in range(CALIBRATION_QUERIES):
        a, b = (planning.solve(sc, rng.dirichlet(np.ones(sc.n_features)), solver=spec.solver, seed=0) for _ in range(2))
        fa, fb = features(sc, a.tours), features(sc, b.tours)
        ra, rb = float(fa @ w_star), float(fb @ w_star)
        if math.isclose(ra, rb, rel_tol=0, abs_tol=1e-12):
            continue
        pick_a = rng.random() < BoltzmannUser.probability(fa, fb, w_star, spec.beta)
        agree += int(pick_a == (ra > rb))
        total += 1
    return {
        "rows": rows,
        "query_times": qtimes,
        "calibration": (agree, total),
        "same_answers": same,
        "repeats": repeats,
        "coverage": coverage,
    }
