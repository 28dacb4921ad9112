"""The project's shipped learner, "bayes": Bayesian, over the soft posterior of :mod:`core.learning.posterior`
with the paper's one-decay-per-region user model (Section V-A). It is the method sessions get unless they ask
for another, so it is registered under the public name ``default`` (the API's and the CLI's ``method``); in
code it is named for what it is (:func:`bayes_queries`, :class:`BayesOptions`, :data:`BAYES_OPTIONS`).

Candidates are planned for the posterior mean and posterior samples, each scored by its expected improvement
under Boltzmann acceptance (the paper's Definition 2, with the person's beta inferred from their answers) plus a
one-step lookahead; its estimate is
the posterior mean (:func:`posterior_mean`). :class:`BayesOptions` are its knobs, registered with it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import planning
from ..scenario import Scenario
from ..users import BETA, accept_probability
from . import library, posterior, scoring
from .marks import MARK_SLIP, Marks
from .paper import max_regret
from .posterior import ParticleCache
from .state import Candidate, Context, LearnerState, estimate_of_kind, register


@dataclass(frozen=True)
class BayesOptions:
    """Knobs of the Bayesian learner (docs/research-notes.md measures them). Immutable and passed explicitly
    (``propose(..., options=)``, ``estimate(..., options=)``), so trials running side by side in one process
    cannot change each other's learner; :meth:`replace` makes a variant for an ablation."""

    prior: str = "decay"  # "decay": one decay per region (paper Sec. V-A); "simplex": uniform on all weights
    shared: float | None = 1.0  # decay prior: Dirichlet concentration of a person's decay shares (None: independent)
    beta: float | None = None  # the person's consistency (Definition 2); None: unknown, inferred (log-uniform prior)
    concentration: float | None = None  # Dirichlet concentration of the region weights (1: uniform); None: inferred
    beta_spread: float | None = None  # inferred beta: log-normal prior (median 20, sd of log beta); None: log-uniform
    samples: int = 600  # posterior particles the candidates are scored on
    moves: int = 20  # Markov moves of every particle per tempering step of an answer (core.learning.posterior)
    thompson: int = 20  # candidates planned for single posterior samples, besides the posterior mean
    tempered: tuple[float, ...] = ()  # and for mean + t (sample - mean), each t, each sample (off: no consistent gain)
    # Weight of the query's mutual information (bits, Biyik et al. 2019) against its expected improvement, which
    # is in units of the reward ratio (``ratio``): a bit is worth this share of a hypothesis' best reward, which
    # means the same on every map whatever its rewards. The term is what asks about regions no question has
    # touched, where a focused person's value may sit on a big map; weighed much higher it spends the last
    # answers of people who answer at random often on information instead of reward (docs/research-notes.md,
    # "Information in units of the reward ratio").
    info: float = 0.05
    lookahead: float = 2.0  # weight of the one-step lookahead value over the candidate pool
    # Also plan every candidate's weights by a local-search descent from T_curr, the tours the person holds. Off:
    # a descent per candidate lengthens every question for a gain within noise (docs/research-notes.md, "The
    # planner inside the learner").
    warm: bool = False
    # Re-plan the best candidates with the iterated local search, from their own tours (None: off). 100
    # iterations: on maps with four robots a shorter polish leaves reward on the table that the person would
    # take (docs/research-notes.md, "The planner inside the learner").
    polish: tuple[str, dict[str, Any]] | None = ("ils", {"iterations": 100})
    polish_top: int = 2  # how many candidates are polished
    # Value a query's gains in units of each hypothesis' best reward over T_curr, the candidates and the plan
    # library (a stand-in for its R(T*)), i.e. in reward ratio, what the experiments measure, instead of raw
    # reward, which weighs hypotheses whose total reward is large over those with a few reachable regions. Meant
    # with the library (below), whose plans give a hypothesis whose value sits where no posterior plan goes a
    # closer stand-in for its R(T*) (docs/research-notes.md, "Scoring in reward ratio", "The plan library").
    ratio: bool = True
    # Also offer the tours of the scenario's plan library, planned once for this many draws of the prior
    # (core.learning.library; 0: off): questions about regions the posterior has not found yet, the pool of
    # the clairvoyant reference with the learner's prior as its population.
    library: int = 200
    # The chance that a mark is made at random, not from the person's weights (core.learning.moves.marks_ll):
    # what bounds the cost of a wrong mark.
    mark_slip: float = MARK_SLIP

    def __post_init__(self) -> None:
        if self.prior not in ("decay", "simplex"):
            raise ValueError(f"Bayesian-learner option prior must be 'decay' or 'simplex', got {self.prior!r}")
        for name in ("beta", "concentration", "beta_spread"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"Bayesian-learner option {name} must be a positive number or null, got {value!r}")
        if not (isinstance(self.mark_slip, (int, float)) and 0 < self.mark_slip <= 1):
            raise ValueError(f"Bayesian-learner option mark_slip must be in (0, 1], got {self.mark_slip!r}")
        for name in ("warm", "ratio"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"Bayesian-learner option {name} must be true or false, got {getattr(self, name)!r}")
        if (
            int(self.samples) < 1
            or int(self.moves) < 0
            or int(self.thompson) < 0
            or int(self.polish_top) < 0
            or int(self.library) < 0
        ):
            raise ValueError(
                "Bayesian-learner options samples >= 1, moves, thompson, polish_top and library >= 0 are needed"
            )

    def replace(self, **overrides: Any) -> BayesOptions:
        """These options with some knobs changed; an unknown knob is a clear error."""
        names = [f.name for f in dataclasses.fields(self)]
        unknown = set(overrides) - set(names)
        if unknown:
            raise ValueError(
                f"unknown option(s) of the Bayesian learner ('default') {sorted(unknown)}; choose from {names}"
            )
        return dataclasses.replace(self, **overrides)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The Bayesian learner's options as shipped (what ``register`` gives every session of ``default``).
BAYES_OPTIONS = BayesOptions()


#: Particles of recent answer sequences, shared by every session of the process: the next question of a session
#: continues from its previous answers' particles (the cache only saves work, see core.learning.posterior.particles).
PARTICLES = ParticleCache(max_bytes=64 * 2**20)


def posterior_samples(
    scenario: Scenario,
    cuts: np.ndarray,
    seed: int,
    options: BayesOptions = BAYES_OPTIONS,
    marks: Sequence[tuple[int, str]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The Bayesian learner's belief: weight samples (rows) from the posterior of ``options.prior`` given the
    recorded ``cuts`` in answer order (Boltzmann likelihood) and the person's ``marks`` (``(region, mark)`` in
    the order made, ``LearnerState.marks.items()``; the decay prior reads them), and each sample's beta
    (``options.beta`` when it is known); a function of ``(seed, cuts, marks, options)``."""
    cuts = np.asarray(cuts, dtype=float).reshape(-1, scenario.n_features)
    prior = options.prior
    R, G = (scenario.n_regions, len(scenario.gammas)) if prior == "decay" else (scenario.n_features, 1)
    parts = posterior.particles(
        prior,
        R,
        G,
        cuts,
        options.beta,
        int(options.samples),
        int(seed),
        moves=int(options.moves),
        shared=options.shared if prior == "decay" else None,
        concentration=options.concentration,
        beta_spread=options.beta_spread,
        cache=PARTICLES,
        marks=Marks.of(marks, options.mark_slip),
    )
    return parts.weights(G), parts.betas


def state_samples(
    scenario: Scenario, state: LearnerState, options: BayesOptions = BAYES_OPTIONS
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`posterior_samples` of a session's state: its cuts and its marks."""
    return posterior_samples(scenario, state.polytope().cuts, state.seed, options, list(state.marks.items()))


@estimate_of_kind("posterior-mean")
def posterior_mean(scenario: Scenario, state: LearnerState, options: BayesOptions = BAYES_OPTIONS) -> np.ndarray:
    """The Bayesian learner's estimate: its posterior mean, the weights it plans its own best tours for. The
    random stream comes from the state (seed, step), so a rebuilt state gives the identical estimate.

    Why not the Chebyshev centre (docs/research-notes.md, "Which weights to export"): with noisy answers the
    consistent polytope keeps the newest cuts that agree, not the most probable weights, so its centre plans
    worse tours than the posterior mean, and the more answers the worse.
    """
    return state_samples(scenario, state, options)[0].mean(axis=0)


#: Shares below this (a thousandth of the weight) are shown, and taken, as 0.
SHARE_FLOOR = 1e-3


@dataclass(frozen=True)
class RegionBelief:
    """What the shipped learner knows about each region's share of a person's weight: the posterior mean, the
    shortest interval holding ``level`` of the posterior (its lower end 0 below :data:`SHARE_FLOOR`), whether
    any recorded answer involved the region (an
    untouched region's belief is the prior's, moved only by marks and by what the answers say of the others)
    and the person's mark (``""`` for none)."""

    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    touched: np.ndarray
    marks: tuple[str, ...]
    level: float


def region_belief(
    scenario: Scenario, state: LearnerState, options: BayesOptions = BAYES_OPTIONS, level: float = 0.9
) -> RegionBelief:
    """Each region's share of the weight under the shipped learner's posterior (its particles), with the
    shortest interval holding ``level`` of it: where the learner is sure, where it guesses, and which regions
    no answer has touched. The shortest interval, not the central one: a region worth nothing has its
    posterior piled at 0, which a central interval would leave out."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    samples, _ = state_samples(scenario, state, options)
    R = scenario.n_regions
    shares = np.sort(samples.reshape(len(samples), R, -1).sum(axis=2), axis=0)
    n = len(shares)
    m = min(n, max(1, int(np.ceil(level * n))))
    widths = shares[m - 1 :] - shares[: n - m + 1]
    start = widths.argmin(axis=0)
    cols = np.arange(R)
    lo, hi = shares[start, cols], shares[start + m - 1, cols]
    lo = np.where(lo < SHARE_FLOOR, 0.0, lo)
    touched = state.answered_regions(R)
    return RegionBelief(
        mean=samples.reshape(n, R, -1).sum(axis=2).mean(axis=0),
        low=lo,
        high=hi,
        touched=touched,
        marks=tuple(state.marks.get(r, "") for r in range(R)),
        level=float(level),
    )


def plan_ahead(
    scenario: Scenario, options: BayesOptions = BAYES_OPTIONS, threads: int | None = None
) -> library.Library | None:
    """The Bayesian learner's once-per-scenario work, done ahead of its first question: the scenario's plan
    library (returned; None with the library off), planned on ``threads`` threads (default every core)."""
    if not options.library:
        return None
    return library.plan_library(scenario, int(options.library), threads=threads)


@register("default", estimate=posterior_mean, prepare=plan_ahead, options=BAYES_OPTIONS)
def bayes_queries(ctx: Context) -> list[Candidate]:
    """The project's learner: Bayesian, over a soft posterior with the paper's one-decay-per-region user model.

    Why not the paper's method (docs/experiments.md, "Where and why the results differ from the paper"): its
    LP optimum is a vertex of P(Q) with all weight on one or two basis functions, so T_new chases a single
    region, the user rejects it and the reward ratio stays at its initial value. Here:

    * the belief is the posterior of the Boltzmann user model (:mod:`core.learning.posterior`), so contradictory
      answers only down-weight weights instead of emptying a polytope. Its prior is the paper's model of a
      scientist (Section V-A): each region's value follows one decay, with a person's decay shares unknown
      but shared across regions (``BayesOptions.prior``, ``.shared``);
    * candidate tours are planned for the posterior mean (the Bayes plan: the reward is linear in ``w``, so
      the tours with the best expected reward are those for the mean weights) and for single posterior
      samples (Thompson-style diversity); optionally (``tempered``) also for points between the mean and
      those samples (off: no consistent gain for longer questions; docs/research-notes.md, "Tempered
      Thompson candidates");
      and (``library``) the plans of the scenario's plan library (:mod:`core.learning.library`): the
      tours of 200 people drawn from the prior, questions about regions the posterior has not found yet.
      With ``warm`` every candidate's weights are also planned by a descent from T_curr, so the pool holds,
      for the posterior mean, tours at least as good as T_curr under it (off: no gain beyond noise). The best
      two are re-planned with 100 iterations of the iterated local search from their own tours, since the fast
      planner leaves reward on the table even for the true weights;
    * a candidate's score is the improvement the answer brings in expectation, ``E_w[g P(accept | w)]`` with
      ``g = (phi(T) - phi(T_curr)) . w`` and the Boltzmann acceptance, plus a mutual-information term
      (questions that tell the hypotheses apart, also about regions no answer has touched yet) and a one-step
      lookahead (:func:`lookahead`): how much better the best candidate of the pool is
      expected to be once the answer is known. A rejected query then still pays if it tells the pool apart.
      The prior is what carries the gain (docs/research-notes.md, "Ablation of the default learner on 48
      users");
    * when nothing differs from T_curr the paper's probable regions are the fallback.
    """
    cfg = ctx.options
    samples, betas = state_samples(ctx.scenario, ctx.state, cfg)
    k = min(int(cfg.thompson), len(samples))
    mean = samples.mean(axis=0)
    picks = [samples[i] for i in ctx.rng.choice(len(samples), size=k, replace=False)]
    # Tempered Thompson candidates (off by default): a sample's tours are usually a long shot (most of the
    # posterior says the user rejects them); a point between the mean and a sample keeps its direction at less risk.
    weights = [mean] + picks + [mean + float(t) * (x - mean) for t in cfg.tempered for x in picks]

    out = ctx.candidates(weights, lambda w, phi: 0.0)
    if cfg.warm and ctx.solver in planning.WARM_STARTS:
        out += ctx.candidates(weights, lambda w, phi: 0.0, start=ctx.current)
    if cfg.library:
        lib = library.plan_library(ctx.scenario, int(cfg.library), threads=ctx.threads)
        out += [Candidate(w, tours, phi, 0.0) for w, tours, phi in zip(lib.weights, lib.tours, lib.phis, strict=True)]
    # Every term of a score reads the same gains and acceptance probabilities: they are computed once for the
    # pool (the kernels of core.learning.scoring), and so is every sample's reward of T_curr and the pool,
    # which the reward scale and the lookahead share.
    rewards = _rewards(samples, ctx.phi_current, out)  # (samples, 1 + candidates)
    scale = np.maximum(rewards.max(axis=1), 1e-12) if cfg.ratio else np.ones(len(samples))
    gains = gains_over(ctx.phi_current, out, samples)  # (candidates, samples)
    p, ei, bits = scoring.scores(gains, betas, scale)
    info = float(cfg.info)

    def scored(cands: list[Candidate], ei: np.ndarray, bits: np.ndarray) -> list[Candidate]:
        return [Candidate(c.w, c.tours, c.phi, float(v)) for c, v in zip(cands, ei + info * bits, strict=True)]

    out = scored(out, ei, bits)
    ranked = sorted((c for c in out if ctx.differs(c.phi)), key=lambda c: -c.score)
    if not ranked:
        return max_regret(ctx)
    if cfg.polish:
        name, opts = cfg.polish
        top = ranked[: int(cfg.polish_top)]

        def polish(best: Candidate) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
            # From the candidate's own tours (for a plan from scratch the same tours as re-planning it), where
            # the polishing solver takes a start.
            start = best.tours if name in planning.WARM_STARTS else None
            return ctx.plan(best.w, solver=name, start=start, **opts)

        # The polishes run side by side: on a big map they are most of a question.
        plans = zip(top, ctx.map(polish, top), strict=True)
        polished = [Candidate(best.w, tours, phi, 0.0) for best, (tours, phi) in plans if ctx.differs(phi)]
        if polished:
            # One product for the whole pool again rather than two columns more: a matrix product's last bits
            # depend on its shape, and these are the rewards the scale and the lookahead were defined on.
            rewards = _rewards(samples, ctx.phi_current, out + polished)
            if cfg.ratio:  # better tours can raise a hypothesis' best reward: rescore the others too
                scale = np.maximum(rewards.max(axis=1), 1e-12)
                scoring.improvement_rows(gains, p, scale, ei)  # the information does not depend on the scale
                out = scored(out, ei, bits)
            polished_p, polished_ei, polished_bits = scoring.scores(
                gains_over(ctx.phi_current, polished, samples), betas, scale
            )
            out += scored(polished, polished_ei, polished_bits)
            p = np.concatenate([p, polished_p])
    return _add_lookahead(out, rewards, scale, p, float(cfg.lookahead))


def _rewards(samples: np.ndarray, phi_current: np.ndarray, cands: list[Candidate]) -> np.ndarray:
    """``(samples, 1 + candidates)``: each weight sample's reward of ``T_curr`` (first column) and of each
    candidate."""
    return samples @ np.stack([phi_current] + [c.phi for c in cands]).T


def reward_scale(samples: np.ndarray, phi_current: np.ndarray, cands: list[Candidate]) -> np.ndarray:
    """Each weight sample's best reward over ``T_curr`` and the candidates: its stand-in for ``R(T*)``, so that
    gains divided by it are in units of the reward ratio (planning ``T*`` for every sample would take one
    GTOP solve per particle; the candidates include plans for single samples and the posterior mean)."""
    return np.maximum(_rewards(samples, phi_current, cands).max(axis=1), 1e-12)


def gains_over(phi_current: np.ndarray, cands: list[Candidate], samples: np.ndarray) -> np.ndarray:
    """``(candidates, samples)``: each candidate's reward over T_curr under each weight sample."""
    return (np.stack([c.phi for c in cands]) - phi_current) @ samples.T


def expected_improvement(
    gain: np.ndarray, beta: float | np.ndarray = BETA, scale: float | np.ndarray = 1.0
) -> np.ndarray:
    """The change of T_curr a query is expected to bring, ``E_w[g / s P(accept | w)]``, from the gains ``g`` of
    its T_new over T_curr under each weight sample (last axis; with that sample's beta), each in units of its
    ``scale`` ``s`` (:func:`reward_scale`; 1: raw reward): a proposal only pays if the user takes it. One value
    per query (a 0-d value for the gains of one)."""
    return np.asarray((gain / scale * accept_probability(gain, beta)).mean(axis=-1))


def lookahead(
    ctx: Context,
    cands: list[Candidate],
    samples: np.ndarray,
    betas: np.ndarray,
    lam: float,
    scale: float | np.ndarray = 1.0,
    gains: np.ndarray | None = None,
) -> list[Candidate]:
    """Add ``lam`` x the knowledge gradient of each candidate to its score.

    For a query (T_curr, T_c), both answers reweight the posterior samples by their Boltzmann likelihood; the
    knowledge gradient is ``E_answer[max_j E[R(T_j) | answer]] - max_j E[R(T_j)]`` over the pool ``T_j``
    (the candidates and T_curr): the value of what the answer teaches about which tours to propose next.
    It is never negative; it is zero when no answer could change which tours look best. Rewards are in units
    of each sample's ``scale``, as the expected improvement's. ``gains``: the candidates' :func:`gains_over`
    ``T_curr``, when the caller has them.
    """
    if lam == 0 or not cands:
        return cands
    if gains is None:
        gains = gains_over(ctx.phi_current, cands, samples)
    rewards = _rewards(samples, ctx.phi_current, cands)
    return _add_lookahead(cands, rewards, scale, accept_probability(gains, betas), lam)


def _add_lookahead(
    cands: list[Candidate], rewards: np.ndarray, scale: float | np.ndarray, p_new: np.ndarray, lam: float
) -> list[Candidate]:
    """:func:`lookahead` from the samples' ``rewards`` of T_curr and the candidates (:func:`_rewards`) and the
    candidates' acceptance probabilities ``p_new`` (candidates, samples)."""
    if lam == 0 or not cands:
        return cands
    values = rewards / np.reshape(scale, (-1, 1))  # (samples, pool)
    totals = values.sum(axis=0)
    now = float((totals / len(values)).max())  # the pool's best expected value, values.mean(axis=0).max()
    # An answer's probability times the best pool value under the samples reweighted by it is the best of the
    # likelihood-weighted sums, lik @ values / M: one product for all candidates at once (the other answer's
    # likelihood is 1 - p, so its sums are the column totals less the first's).
    take = p_new @ values
    keep = totals - take
    kg = (take.max(axis=1) + keep.max(axis=1)) / len(values)
    return [Candidate(c.w, c.tours, c.phi, c.score + lam * (float(g) - now)) for c, g in zip(cands, kg, strict=True)]
