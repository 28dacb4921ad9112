"""The learner state and the context a generator sees: Algorithm 2's probable regions (``Context.flip_draws``),
planning on threads."""

import numpy as np
import pytest

from core.learning.bayes import DEFAULT_OPTIONS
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
    return Context(scenario, state, "greedy", None, DEFAULT_OPTIONS)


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
    on ``PLAN_THREADS`` threads: one thread or more than there are plans gives every query bit for bit."""
    from core import learning
    from core.learning import library, state

    user = BoltzmannUser(user_weights(small, 3), seed=4)

    def session(threads: int) -> list[dict]:
        monkeypatch.setattr(state, "PLAN_THREADS", threads)
        monkeypatch.setattr(library, "_CACHE", type(library._CACHE)(maxsize=8))  # the library planned anew
        s, asked = learning.start(small, "default", seed=11), []
        for _ in range(3):
            q = learning.propose(small, s)
            asked.append(q.to_dict())
            s = learning.record(small, s, q, user.choose(q.phi_current, q.phi_new))
        return asked

    assert session(1) == session(5)
