"""The compiled scoring of the default learner's pool (core/learning/scoring.py) asks the questions the numpy
scoring asked: the reference here is that scoring as it was written before the kernels (separate numpy passes
for the reward scale, the gains, the expected improvement, the information and the lookahead), run on the
same real candidate pools of seeded sessions.

The kernels add in numpy's order, so on this project's machines the scores are the reference's bit for bit;
the tolerance is for a numpy whose ``log2`` is its own SIMD code (AVX-512 builds), not libm's."""

import numpy as np
import pytest
from scipy.special import expit

from core import learning, planning
from core.io.geojson import gbr17
from core.learning import bayes, library, scoring
from core.learning.paper import max_regret
from core.learning.state import Candidate, Context
from core.users import USER_TYPES, BoltzmannUser, design_weights

#: Scores may differ from the reference's in the last digits (the order of the sums), nothing more.
RTOL, ATOL = 1e-9, 1e-12


# The numpy scoring of the default learner before the kernels, kept verbatim as the reference.


def ref_reward_scale(samples, phi_current, cands):
    phis = np.stack([phi_current] + [c.phi for c in cands])
    return np.maximum((samples @ phis.T).max(axis=1), 1e-12)


def ref_gains_over(phi_current, cands, samples):
    return (np.stack([c.phi for c in cands]) - phi_current) @ samples.T


def ref_expected_improvement(gain, beta, scale=1.0):
    return np.asarray((gain / scale * expit(beta * gain)).mean(axis=-1))


def ref_information(gains, beta):
    pa = expit(beta * gains)
    M = pa.shape[-1]
    total = 0.0
    for p in (pa, 1.0 - pa):
        tot = p.sum(axis=-1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            total = total + np.where(p > 0, p * np.log2(M * p / tot), 0.0).sum(axis=-1)
    return np.asarray(total / M)


def ref_lookahead(ctx, cands, samples, betas, lam, scale=1.0, gains=None):
    if lam == 0 or not cands:
        return cands
    phis = np.stack([ctx.phi_current] + [c.phi for c in cands])
    values = samples @ phis.T / np.reshape(scale, (-1, 1))
    now = float(values.mean(axis=0).max())
    if gains is None:
        gains = ref_gains_over(ctx.phi_current, cands, samples)
    p_new = expit(betas * gains)
    take = p_new @ values
    keep = values.sum(axis=0) - take
    kg = (take.max(axis=1) + keep.max(axis=1)) / len(samples)
    return [Candidate(c.w, c.tours, c.phi, c.score + lam * (float(g) - now)) for c, g in zip(cands, kg, strict=True)]


def ref_bayes_queries(ctx):
    cfg = ctx.options
    samples, betas = bayes.state_samples(ctx.scenario, ctx.state, cfg)
    k = min(int(cfg.thompson), len(samples))
    mean = samples.mean(axis=0)
    picks = [samples[i] for i in ctx.rng.choice(len(samples), size=k, replace=False)]
    weights = [mean] + picks + [mean + float(t) * (x - mean) for t in cfg.tempered for x in picks]
    out = ctx.candidates(weights, lambda w, phi: 0.0)
    if cfg.warm and ctx.solver in planning.WARM_STARTS:
        out += ctx.candidates(weights, lambda w, phi: 0.0, start=ctx.current)
    if cfg.library:
        lib = library.plan_library(ctx.scenario, int(cfg.library), threads=ctx.threads)
        out += [Candidate(w, tours, phi, 0.0) for w, tours, phi in zip(lib.weights, lib.tours, lib.phis, strict=True)]
    scale = ref_reward_scale(samples, ctx.phi_current, out) if cfg.ratio else np.ones(len(samples))

    def rescored(cands, gains):
        scores = ref_expected_improvement(gains, betas, scale) + float(cfg.info) * ref_information(gains, betas)
        return [Candidate(c.w, c.tours, c.phi, float(v)) for c, v in zip(cands, scores, strict=True)]

    gains = ref_gains_over(ctx.phi_current, out, samples)
    out = rescored(out, gains)
    ranked = sorted((c for c in out if ctx.differs(c.phi)), key=lambda c: -c.score)
    if not ranked:
        return max_regret(ctx)
    if cfg.polish:
        name, opts = cfg.polish
        top = ranked[: int(cfg.polish_top)]

        def polish(best):
            start = best.tours if name in planning.WARM_STARTS else None
            return ctx.plan(best.w, solver=name, start=start, **opts)

        plans = zip(top, ctx.map(polish, top), strict=True)
        polished = [Candidate(best.w, tours, phi, 0.0) for best, (tours, phi) in plans if ctx.differs(phi)]
        if polished:
            if cfg.ratio:
                scale = ref_reward_scale(samples, ctx.phi_current, out + polished)
                out = rescored(out, gains)
            polished_gains = ref_gains_over(ctx.phi_current, polished, samples)
            out += rescored(polished, polished_gains)
            gains = np.concatenate([gains, polished_gains])
    return ref_lookahead(ctx, out, samples, betas, float(cfg.lookahead), scale, gains)


def _same_pool(got, want) -> bool:
    """The same candidates in the same order, scored alike, and the same one chosen: the reference's best, or
    (scores that tie within the tolerance) one with the same tours. Returns whether it is the reference's
    very candidate (else only its weights may differ)."""
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert np.array_equal(g.phi, w.phi) and np.array_equal(g.w, w.w)
        assert all(np.array_equal(a, b) for a, b in zip(g.tours, w.tours, strict=True))
    scores, ref = np.array([c.score for c in got]), np.array([c.score for c in want])
    np.testing.assert_allclose(scores, ref, rtol=RTOL, atol=ATOL)
    i, j = int(np.argmax(scores)), int(np.argmax(ref))
    if i != j:
        assert ref[i] == pytest.approx(ref[j], rel=RTOL, abs=ATOL)
        assert np.array_equal(got[i].phi, want[j].phi)
        assert all(np.array_equal(a, b) for a, b in zip(got[i].tours, want[j].tours, strict=True))
    return i == j


def _sessions(scen, sessions, answers, options=None, seed=0):
    """Seeded sessions of design users, each question's pool compared with the reference's, and the question
    itself (``propose``, what a person is shown and what is stored) with the one the reference proposes."""
    types = list(USER_TYPES.values())
    questions = 0
    for i in range(sessions):
        ut = types[(seed + i) % len(types)]
        w = design_weights(scen, ut.sigma, ut.p, np.random.default_rng([seed, i]))
        state = learning.start(scen, "default", seed=seed + i)
        user = BoltzmannUser(w, seed=[seed, i])
        opts = bayes.BAYES_OPTIONS if options is None else options
        for _ in range(answers):
            plans: dict = {}  # shared: the plans are the same, only the scoring differs
            got = bayes.bayes_queries(Context(scen, state, state.solver, plans, opts, threads=1))
            want = ref_bayes_queries(Context(scen, state, state.solver, plans, opts, threads=1))
            same = _same_pool(got, want)
            q = learning.propose(scen, state, cache=plans, options=options, threads=1)
            d, e = q.to_dict(), _propose_with(ref_bayes_queries, scen, state, plans, options).to_dict()
            assert d.pop("score") == pytest.approx(e.pop("score"), rel=RTOL, abs=ATOL)
            if not same:  # a tie of the same tours planned for other weights
                d.pop("w_new"), e.pop("w_new")
            assert d == e
            questions += 1
            if q.converged:
                break
            state = learning.record(scen, state, q, user.choose(q.phi_current, q.phi_new))
    return questions


def _propose_with(generator, scen, state, plans, options):
    saved = learning.GENERATORS["default"]
    learning.GENERATORS["default"] = generator
    try:
        return learning.propose(scen, state, cache=plans, options=options, threads=1)
    finally:
        learning.GENERATORS["default"] = saved


def test_the_compiled_scoring_asks_the_questions_the_numpy_scoring_asked(small):
    assert _sessions(small, sessions=2, answers=3) == 6


@pytest.mark.parametrize(
    "overrides",
    [
        {"ratio": False},
        {"polish": None},
        {"lookahead": 0.0, "info": 0.0},
        {"warm": True, "polish_top": 3},
        {"library": 0, "samples": 50},
    ],
    ids=["raw-reward", "no-polish", "no-lookahead-no-information", "warm-three-polished", "no-library"],
)
def test_every_branch_of_the_scoring_asks_the_same_questions(small, overrides):
    options = bayes.BAYES_OPTIONS.replace(**{"samples": 150, "moves": 5, **overrides})
    assert _sessions(small, sessions=1, answers=3, options=options, seed=3) == 3


@pytest.mark.slow
def test_the_compiled_scoring_asks_the_same_questions_on_the_17_zones():
    assert _sessions(gbr17(), sessions=4, answers=6, seed=11) == 24


def test_the_kernel_is_the_numpy_definitions_where_the_logistic_saturates():
    """Gains whose acceptance rounds to 0 or to 1 (terms of probability 0 count 0), a scalar beta, and one
    query's gains (0-d results)."""
    rng = np.random.default_rng(2)
    gains = np.concatenate([rng.normal(0, 0.05, (3, 40)), np.full((1, 40), 500.0), np.full((1, 40), -500.0)])
    gains[0, :5] = [40.0, -40.0, 1e-3, 0.0, -1e-3]
    betas, scale = rng.uniform(2.0, 200.0, 40), rng.uniform(0.5, 2.0, 40)
    p, ei, bits = scoring.scores(gains, betas, scale)
    assert np.array_equal(p, expit(betas * gains))
    np.testing.assert_allclose(ei, ref_expected_improvement(gains, betas, scale), rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(bits, ref_information(gains, betas), rtol=RTOL, atol=ATOL)
    assert bits[3] == 0.0 and bits[4] == 0.0  # every sample sure of the answer: nothing to learn
    p1, ei1, bits1 = scoring.scores(gains[0], 20.0)
    assert p1.shape == (40,) and ei1.shape == () and bits1.shape == ()
    assert float(bits1) == pytest.approx(float(ref_information(gains[0], 20.0)), rel=RTOL)
    again = np.empty(len(gains))
    scoring.improvement_rows(gains, p, np.ones(40), again)
    np.testing.assert_allclose(again, ref_expected_improvement(gains, betas), rtol=RTOL, atol=ATOL)
