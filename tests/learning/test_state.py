"""The learner state and the context a generator sees: Algorithm 2's probable regions (``Context.flip_draws``),
planning on threads."""

import numpy as np
import pytest

from core.learning.state import P_CUT, Context, LearnerState
from core.scenario import synthetic
from core.users import BoltzmannUser

from .conftest import user_weights


@pytest.fixture(scope="module")
def scenario():
    return synthetic(3, robots=1, seed=0)


def _context(scenario, cuts, step=0, seed=5):
    state = LearnerState(
        method="max-regret",
        seed=seed,
        solver="greedy",
        dim=scenario.n_features,
        current=[[0]],
        cuts=[list(map(float, c)) for c in cuts],
        step=step,
    )
    return Context(scenario, state, "greedy", None)  # max-regret has no options


def test_flip_draws_flip_each_cut_with_probability_one_minus_p(scenario):
    cuts = np.random.default_rng(0).normal(size=(4, scenario.n_features))
    draws = _context(scenario, cuts).flip_draws(2000)
    assert len(draws) == 2000
    flipped = []
    for poly, prob in draws:
        signs = poly.cuts[:, 0] / cuts[:, 0]
        assert np.allclose(np.abs(signs), 1.0)  # every cut kept or reversed, nothing else
        assert np.allclose(poly.cuts, cuts * signs[:, None])
        k = int((signs < 0).sum())
        assert prob == pytest.approx(P_CUT ** (4 - k) * (1 - P_CUT) ** k)
        flipped.append(signs < 0)
    assert np.mean(flipped) == pytest.approx(1 - P_CUT, abs=0.02)
    assert np.mean(np.all(~np.array(flipped), axis=1)) == pytest.approx(P_CUT**4, abs=0.04)


def test_flip_draws_come_from_the_state_alone(scenario):
    cuts = np.random.default_rng(1).normal(size=(6, scenario.n_features))
    signs = lambda ctx: [tuple(np.sign(p.cuts[:, 0])) for p, _ in ctx.flip_draws(20)]  # noqa: E731
    assert signs(_context(scenario, cuts)) == signs(_context(scenario, cuts))  # a rebuilt state draws the same
    assert signs(_context(scenario, cuts)) != signs(_context(scenario, cuts, step=1))
    assert signs(_context(scenario, cuts)) != signs(_context(scenario, cuts, seed=6))


def test_flip_draws_keep_empty_regions_for_the_caller_to_skip(scenario):
    # d . w = 1 > 0 on the whole simplex: kept, the region is the simplex; flipped, it is empty.
    draws = _context(scenario, [np.ones(scenario.n_features)]).flip_draws(200, p=0.5)
    assert len(draws) == 200
    empty = [poly.minimize(np.ones(scenario.n_features)) is None for poly, _ in draws]
    assert 0 < sum(empty) < 200
    assert all(poly.feasible() != e for (poly, _), e in zip(draws, empty, strict=True))


def test_a_session_asks_the_same_questions_on_any_number_of_planning_threads(small, monkeypatch) -> None:
    """The candidates (``Context.plan_many``), their polish (``Context.map``) and the plan library are planned
    on ``propose(..., threads=)`` threads: one thread or more than there are plans gives every query bit for bit."""
    from core import learning
    from core.learning import library

    user = BoltzmannUser(user_weights(small, 3), seed=4)

    def session(threads: int) -> list[dict]:
        monkeypatch.setattr(library, "_CACHE", type(library._CACHE)(maxsize=8))  # the library planned anew
        s, asked = learning.start(small, "default", seed=11), []
        for _ in range(3):
            q = learning.propose(small, s, threads=threads)
            asked.append(q.to_dict())
            s = learning.record(small, s, q, user.choose(q.phi_current, q.phi_new))
        return asked

    assert session(1) == session(5)


def test_each_learner_owns_its_options_and_the_registry_passes_them_along(small) -> None:
    """``register(..., options=)`` is where a learner's knobs live: ``propose`` hands them (or a caller's
    variant) to that learner's generator through ``Context.options``, which knows nothing of their type."""
    from core import learning
    from core.learning import bayes, state

    assert learning.options_of("default") is bayes.BAYES_OPTIONS
    assert learning.options_of("max-regret") is None
    seen = []

    @state.register("test-own-options", options=("mine", 3))
    def own(ctx):
        seen.append(ctx.options)
        return learning.get("random-uniform")(ctx)

    try:
        s = learning.start(small, "test-own-options", seed=1)
        learning.propose(small, s)
        learning.propose(small, s, options=("variant", 4))
        assert seen == [("mine", 3), ("variant", 4)]
        with pytest.raises(ValueError, match="unknown query method"):
            learning.options_of("no-such-learner")
    finally:
        for registry in (state.GENERATORS, state.ESTIMATORS, state.OPTIONS, state.PREPARERS):
            registry.pop("test-own-options", None)
