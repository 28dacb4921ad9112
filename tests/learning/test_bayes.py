"""The default learner: Bayesian posterior, expected improvement, lookahead, its options and estimate."""

import json

import numpy as np
import pytest

from core import learning, planning
from core.features import features
from core.learning import bayes
from core.learning.state import Candidate
from core.scenario import synthetic
from core.users import USER_TYPES, BoltzmannUser, DeterministicUser, design_weights
from tests.threads import run_in_threads

from .conftest import user_weights


@pytest.mark.slow
def test_default_learns_from_a_noisy_user(small):
    """8 answers of a Boltzmann user take the default learner's tours close to T* (the ILS plan for w*)."""
    first, last = [], []
    for seed in range(4):
        ut = list(USER_TYPES.values())[2 * seed]
        w_star = design_weights(small, ut.sigma, ut.p, np.random.default_rng(seed))
        r_star = planning.solve(small, w_star, solver="default").reward
        state = learning.start(small, "default", seed=seed, solver="greedy")
        user = BoltzmannUser(w_star, seed=seed)
        first.append(features(small, state.tours()) @ w_star / r_star)
        for _ in range(8):
            q = learning.propose(small, state)
            assert not q.converged
            state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        last.append(features(small, state.tours()) @ w_star / r_star)
    assert np.mean(first) < 0.7  # the w = 1 tours are far from T* for these users
    assert np.mean(last) >= 0.95


def _share_of_best(scen, w, w_star, r_star: float) -> float:
    """What GTOP for the estimate ``w`` collects of the person's values ``w_star``, as a share of T*'s ``r_star``."""
    return float(features(scen, planning.solve(scen, w, "default").tours) @ w_star / r_star)


@pytest.mark.slow
def test_default_estimate_plans_what_the_person_values_and_is_rebuilt_exactly(small):
    """The weights shown and exported for a default session are its posterior mean: GTOP for them collects
    what the person values (on average >= 0.95 of T* after 12 noisy answers, 16 users, two per type), more than
    GTOP for the Chebyshev centre of the consistent polytope that the paper's methods show; a rebuilt state
    gives the identical estimate; other methods show that centre. (With the first 8 users alone the two tie
    at 0.973: the difference needs the second 8.)"""
    est, centre = [], []
    for seed, ut in enumerate(list(USER_TYPES.values()) * 2):
        w_star = design_weights(small, ut.sigma, ut.p, np.random.default_rng(seed))
        r_star = planning.solve(small, w_star, solver="default").reward
        state = learning.start(small, "default", seed=seed, solver="greedy")
        user = BoltzmannUser(w_star, seed=seed)
        for _ in range(12):
            q = learning.propose(small, state)
            state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        w = learning.estimate(small, state)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        rebuilt = learning.LearnerState.from_dict(json.loads(json.dumps(state.to_dict())))
        assert learning.estimate(small, rebuilt).tolist() == w.tolist()
        cc = state.polytope().consistent().chebyshev_centre()[0]
        est.append(_share_of_best(small, w, w_star, r_star))
        centre.append(_share_of_best(small, cc, w_star, r_star))
        paper = learning.LearnerState.from_dict({**state.to_dict(), "method": "max-regret"})
        assert learning.estimate(small, paper).tolist() == cc.tolist()
    assert np.mean(est) >= 0.95 and np.mean(est) > np.mean(centre)
    with pytest.raises(ValueError, match="features"):
        learning.estimate(synthetic(3, robots=1, seed=0), state)
    with pytest.raises(ValueError, match="unknown query method 'nope'"):
        learning.estimate(small, learning.LearnerState.from_dict({**state.to_dict(), "method": "nope"}))


def test_lookahead_values_what_an_answer_teaches():
    """The knowledge gradient is >= 0, and 0 when every weight sample agrees on the best tours."""
    from types import SimpleNamespace

    rng = np.random.default_rng(1)
    ctx = SimpleNamespace(phi_current=np.zeros(2))
    pool = [Candidate(np.ones(2) / 2, (), np.array(phi), 0.0) for phi in ([1.0, 0.0], [0.0, 1.0])]
    spread = rng.dirichlet(np.ones(2), size=400)  # either option could be the better one
    kg = [c.score for c in bayes.lookahead(ctx, pool, spread, np.full(400, 20.0), 1.0)]
    assert min(kg) > 1e-3
    agree = np.tile([0.2, 0.8], (400, 1))  # every sample: the second option is best, whatever the answer
    assert np.allclose(
        [c.score for c in bayes.lookahead(ctx, pool, agree, np.full(len(agree), 20.0), 1.0)], 0.0, atol=1e-12
    )


def test_the_lookahead_of_a_pool_at_once_is_each_candidates_knowledge_gradient_by_its_definition():
    """All candidates in one pass: each gets lam x (E_answer[max_j E[R_j / s | answer]] - max_j E[R_j / s]),
    the expectations over the samples reweighted by the answer's likelihood, as written out here per answer."""
    from types import SimpleNamespace

    rng = np.random.default_rng(4)
    samples, betas = rng.dirichlet(np.ones(6), size=300), rng.uniform(2.0, 200.0, size=300)
    ctx = SimpleNamespace(phi_current=rng.uniform(0, 1, 6))
    pool = [Candidate(np.ones(6) / 6, (), rng.uniform(0, 1.5, 6), float(rng.normal())) for _ in range(7)]
    scale = rng.uniform(0.5, 2.0, size=300)
    values = samples @ np.stack([ctx.phi_current] + [c.phi for c in pool]).T / scale[:, None]
    now = values.mean(axis=0).max()
    for c, got in zip(pool, bayes.lookahead(ctx, pool, samples, betas, 0.7, scale), strict=True):
        take = 1.0 / (1.0 + np.exp(-betas * (samples @ (c.phi - ctx.phi_current))))
        kg = sum(lik.mean() * np.average(values, axis=0, weights=lik).max() for lik in (take, 1.0 - take))
        assert got.score == pytest.approx(c.score + 0.7 * (kg - now), abs=1e-12)


def test_a_questions_candidates_are_scored_at_once_as_each_one_alone():
    """Expected improvement and information of a batch of queries are those of each query on its own."""
    from core.learning import paper

    rng = np.random.default_rng(5)
    samples, betas = rng.dirichlet(np.ones(5), size=200), rng.uniform(2.0, 200.0, size=200)
    current, phis = rng.uniform(0, 1, 5), rng.uniform(0, 1.5, (9, 5))
    gains = bayes.gains_over(current, [Candidate(phi, (), phi, 0.0) for phi in phis], samples)
    scale = rng.uniform(0.5, 2.0, size=200)
    batch_ei, batch_bits = bayes.expected_improvement(gains, betas, scale), paper.information(gains, betas)
    for phi, ei, bits in zip(phis, batch_ei, batch_bits, strict=True):
        gain = samples @ (phi - current)
        take = 1.0 / (1.0 + np.exp(-betas * gain))
        assert ei == pytest.approx(np.mean(gain / scale * take), abs=1e-12)
        assert bits == pytest.approx(paper.mutual_information(current, phi, samples, betas), abs=1e-12)


def test_default_options_are_replaced_not_changed():
    variant = bayes.BAYES_OPTIONS.replace(prior="simplex", lookahead=0)
    assert variant.prior == "simplex" and variant.lookahead == 0 and bayes.BAYES_OPTIONS.prior == "decay"
    with pytest.raises(ValueError, match="unknown option.*of the Bayesian learner"):
        bayes.BAYES_OPTIONS.replace(nope=1)
    with pytest.raises(ValueError, match="prior must be"):
        bayes.BAYES_OPTIONS.replace(prior="flat")


def test_learners_with_different_options_run_side_by_side_in_threads(small):
    """Two trials in threads of one process (a Dask worker) each get their own learner's options: the
    questions equal those of the same learners run one after the other."""
    variants = {
        "decay": bayes.BAYES_OPTIONS.replace(samples=150, moves=5),
        "simplex": bayes.BAYES_OPTIONS.replace(prior="simplex", samples=150, moves=5, lookahead=0),
    }

    def session(name: str, out: dict) -> None:
        state = learning.start(small, "default", seed=11, solver="greedy")
        user = BoltzmannUser(user_weights(small, 7), seed=7)
        phis = []
        for _ in range(3):
            q = learning.propose(small, state, options=variants[name])
            phis.append(q.phi_new)
            state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        out[name] = np.array(phis)

    alone: dict = {}
    for name in variants:
        session(name, alone)
    assert not np.allclose(alone["decay"], alone["simplex"])  # the options matter, so the test can fail
    together: dict = {}
    run_in_threads(session, [(name, together) for name in variants])
    for name in variants:
        assert np.allclose(together[name], alone[name]), name


def test_posterior_samples_follow_the_configured_prior_and_the_answers(small):
    """The default learner's belief: one decay per region under the decay prior, dense under the simplex
    prior, and in both the answers of a deterministic user move the belief towards them."""
    w_star = user_weights(small, 3)
    state = learning.start(small, "random-uniform", seed=3, solver="greedy")
    user = DeterministicUser(w_star)
    for _ in range(4):
        q = learning.propose(small, state)
        state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    cuts = state.polytope().cuts
    assert len(cuts) >= 3
    for prior in ("decay", "simplex"):
        opts = bayes.BAYES_OPTIONS.replace(prior=prior, samples=200, moves=10)
        w, _ = bayes.posterior_samples(small, cuts, 0, opts)
        w0, _ = bayes.posterior_samples(small, cuts[:0], 0, opts)
        assert w.shape == (200, small.n_features) and np.allclose(w.sum(axis=1), 1.0) and np.all(w >= 0)
        nonzero = (w.reshape(200, small.n_regions, -1) > 0).sum(axis=2)
        if prior == "decay":
            assert np.all(nonzero == 1)
        else:
            assert np.all(nonzero == len(small.gammas))
        agree, agree0 = (w @ cuts.T > 0).mean(axis=0), (w0 @ cuts.T > 0).mean(axis=0)
        assert np.all(agree >= agree0 - 0.05) and agree.mean() > agree0.mean() + 0.1, (agree, agree0)


def test_default_with_tempered_candidates_still_proposes_valid_queries(small):
    """The measured-but-off option (docs/research-notes.md) keeps the generator contract."""
    w_star = user_weights(small, 5)
    user = BoltzmannUser(w_star, seed=5)
    opts = bayes.BAYES_OPTIONS.replace(tempered=(0.3, 0.6), samples=100, moves=5)
    state = learning.start(small, "default", seed=5, solver="greedy")
    for _ in range(3):
        q = learning.propose(small, state, options=opts)
        assert not q.converged and not np.allclose(q.phi_new, q.phi_current)
        state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    assert len(state.cuts) == 3


def test_candidates_include_tours_at_least_as_good_as_t_curr_under_the_posterior_mean():
    """With T_curr better than what the fast planner finds from scratch (here the ILS plan the person holds),
    the pool still offers, for the posterior mean, tours no worse than T_curr under that mean: every
    candidate's weights are also planned from T_curr. The pool planned from scratch alone falls short on some
    of these maps, so the check has teeth."""
    short_cold = 0
    for seed in range(6):
        scen = synthetic(20, robots=4, seed=seed)
        held = planning.solve(scen, np.ones(scen.n_features), "ils", iterations=300).tours
        state = learning.LearnerState("default", seed, "local", scen.n_features, [t.tolist() for t in held])
        for warm in (True, False):
            options = bayes.BAYES_OPTIONS.replace(warm=warm, samples=200, polish=None)
            ctx = learning.Context(scen, state, "local", None, options)
            mean = bayes.posterior_samples(scen, ctx.polytope.cuts, seed, options)[0].mean(axis=0)
            pool = [c for c in bayes.bayes_queries(ctx) if np.array_equal(c.w, mean)]
            best = max(float(c.phi @ mean) for c in pool)
            if warm:
                assert best >= float(ctx.phi_current @ mean) - 1e-9
            else:
                short_cold += best < float(ctx.phi_current @ mean) - 1e-9
    assert short_cold > 0


def test_a_polish_by_a_solver_without_warm_starts_still_proposes(small):
    """``polish`` may name any registered solver; one that builds from empty tours (the greedy) polishes from
    scratch instead of refusing the candidate's tours."""
    options = bayes.BAYES_OPTIONS.replace(polish=("greedy", {}), samples=100, warm=True)
    state = learning.start(small, "default", seed=3)
    q = learning.propose(small, state, options=options)
    assert not q.converged and q.new is not None
    planning.check_feasible(small, q.new)


def test_reward_scale_is_each_samples_best_reward_over_t_curr_and_the_candidates():
    rng = np.random.default_rng(4)
    samples = rng.dirichlet(np.ones(5), size=30)
    current = rng.random(5)
    cands = [Candidate(np.ones(5) / 5, (), rng.random(5) * 2, 0.0) for _ in range(4)]
    phis = np.stack([current] + [c.phi for c in cands])
    expect = [max(float(w @ phi) for phi in phis) for w in samples]
    assert np.allclose(bayes.reward_scale(samples, current, cands), expect)


def test_ratio_scoring_values_a_gain_by_the_share_it_adds_to_a_hypothesis_best_reward():
    """Two hypotheses, one whose best tours are worth 0.2 and one worth 2.0: a query that adds 0.1 for the first
    (half its best) beats one that adds 0.12 for the second (6 %) in ratio units, not in raw reward."""
    samples = np.eye(2)
    current = np.array([0.1, 1.9])
    a, b = np.array([0.2, 1.9]), np.array([0.1, 2.02])  # a: +0.1 for sample 0; b: +0.12 for sample 1
    pool = [
        Candidate(samples[0], (), a, 0.0),
        Candidate(samples[1], (), b, 0.0),
        Candidate(samples[1], (), [0.1, 2.0], 0.0),
    ]
    scale = bayes.reward_scale(samples, current, pool)
    assert np.allclose(scale, [0.2, 2.02])
    betas = np.full(2, 200.0)  # near-deterministic people: a proposal a hypothesis gains from is taken

    def ei(phi, s=1.0):
        return bayes.expected_improvement(samples @ (phi - current), betas, s)

    assert ei(b) > ei(a)  # raw reward
    assert ei(a, scale) > ei(b, scale)  # reward ratio


def test_default_with_ratio_scoring_still_proposes_valid_queries(small):
    """The measured-but-off option keeps the generator contract, and it changes the questions."""
    w_star = user_weights(small, 5)
    phis = {}
    for ratio in (False, True):
        user = BoltzmannUser(w_star, seed=5)
        opts = bayes.BAYES_OPTIONS.replace(ratio=ratio, samples=150, moves=5)
        state = learning.start(small, "default", seed=5, solver="greedy")
        phis[ratio] = []
        for _ in range(4):
            q = learning.propose(small, state, options=opts)
            assert not q.converged and not np.allclose(q.phi_new, q.phi_current)
            phis[ratio].append(q.phi_new)
            state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    assert not np.allclose(np.array(phis[False]), np.array(phis[True]))
    with pytest.raises(ValueError, match="ratio must be true or false"):
        bayes.BAYES_OPTIONS.replace(ratio=1)
