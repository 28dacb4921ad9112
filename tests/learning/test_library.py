"""The plan library: tours planned once per scenario for draws of the default learner's prior."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from core import learning, planning
from core.features import features
from core.learning import bayes, library
from core.scenario import synthetic


@pytest.fixture(scope="module")
def scen():
    return synthetic(10, robots=2, seed=7)


def test_library_plans_are_feasible_and_polished_for_their_own_weights(scen):
    lib = library.plan_library(scen, 12)
    assert lib.weights.shape == (12, scen.n_features) and lib.phis.shape == (12, scen.n_features)
    np.testing.assert_allclose(lib.weights.sum(axis=1), 1.0)
    fast = planning.solve_many(scen, list(lib.weights), "local", seed=0)
    for w, tours, phi, f in zip(lib.weights, lib.tours, lib.phis, fast, strict=True):
        planning.check_feasible(scen, tours)
        np.testing.assert_allclose(features(scen, tours), phi)
        assert phi @ w >= f.features(scen) @ w - 1e-9  # the polish never loses reward
    # people of different kinds: the draws do not all plan the same tours
    assert len({phi.tobytes() for phi in lib.phis}) > 3


def test_library_is_planned_once_per_scenario_and_size(scen):
    a = library.plan_library(scen, 6)
    assert library.plan_library(scen, 6) is a
    rebuilt = synthetic(10, robots=2, seed=7)  # the same content, another object: the same library
    assert library.plan_library(rebuilt, 6) is a
    tighter = scen.with_budget_factor(1.0)
    assert library.scenario_key(tighter) != library.scenario_key(scen)
    b = library.plan_library(tighter, 6)
    np.testing.assert_allclose(b.weights, a.weights)  # the same people ...
    for tours in b.tours:  # ... planned within the other budgets
        planning.check_feasible(tighter, tours)


def test_default_learner_offers_the_library_plans(scen):
    options = bayes.BAYES_OPTIONS.replace(library=8, samples=100, moves=5)
    state = learning.start(scen, "default", seed=2)
    ctx = learning.Context(scen, state, state.solver, None, options)
    pool = {c.phi.tobytes() for c in bayes.bayes_queries(ctx)}
    lib = library.plan_library(scen, 8)
    assert all(phi.tobytes() in pool for phi in lib.phis)
    off = learning.Context(scen, state, state.solver, None, options.replace(library=0))
    assert not all(phi.tobytes() in {c.phi.tobytes() for c in bayes.bayes_queries(off)} for phi in lib.phis)
    q = learning.propose(scen, state, options=options)
    assert not q.converged and not np.allclose(q.phi_new, q.phi_current)
    assert learning.propose(scen, state, options=options).phi_new.tobytes() == q.phi_new.tobytes()
    with pytest.raises(ValueError, match="library >= 0"):
        bayes.BAYES_OPTIONS.replace(library=-1)


def test_sessions_asking_at_once_share_one_build(monkeypatch):
    scen = synthetic(9, robots=2, seed=11)  # a scenario no other test has built a library for
    builds = []
    real = library.build

    def counted(*args, **kwargs):
        builds.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(library, "build", counted)
    with ThreadPoolExecutor(4) as pool:
        libs = list(pool.map(lambda _: library.plan_library(scen, 40), range(8)))
    assert len(builds) == 1 and all(lib is libs[0] for lib in libs)


def test_prepare_plans_the_default_learner_s_library_ahead_and_nothing_for_other_methods(monkeypatch):
    scen = synthetic(8, robots=2, seed=13)  # a scenario no other test has built a library for
    builds = []
    real = library.build
    monkeypatch.setattr(library, "build", lambda *args, **kw: builds.append(args[1]) or real(*args, **kw))
    assert learning.prepare(scen, "max-regret") is None
    assert builds == []  # the paper's learners have no once-per-scenario work
    options = bayes.BAYES_OPTIONS.replace(library=10, samples=100, moves=5)
    built = learning.prepare(scen, "default", options)
    assert builds == [10] and built is library.plan_library(scen, 10)  # what it built, for another process
    state = learning.start(scen, "default", seed=4)
    learning.propose(scen, state, options=options)  # the first question finds the library planned
    assert builds == [10]
    assert learning.prepare(scen, "default", options.replace(library=0)) is None  # library off: nothing to plan
    assert builds == [10]
    with pytest.raises(ValueError, match="unknown query method"):
        learning.prepare(scen, "no-such-method")


def _plan_elsewhere(size: int) -> library.Library:
    """In a spawned process: the library of the scenario below, planned there."""
    return learning.prepare(synthetic(9, robots=2, seed=17), "default", bayes.BAYES_OPTIONS.replace(library=size))


def test_a_library_planned_in_another_process_is_adopted_and_not_planned_again(monkeypatch):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        built = pool.submit(_plan_elsewhere, 14).result(timeout=120)  # pickled back, as the app sends it
    scen = synthetic(9, robots=2, seed=17)  # a scenario no other test has built a library for
    assert built.key == (library.scenario_key(scen), 14)
    here = library.build(scen, 14, threads=1)  # what this process would plan: the same library
    np.testing.assert_array_equal(built.weights, here.weights)
    np.testing.assert_array_equal(built.phis, here.phis)
    assert all(
        np.array_equal(a, b)
        for ta, tb in zip(built.tours, here.tours, strict=True)
        for a, b in zip(ta, tb, strict=True)
    )
    builds = []
    monkeypatch.setattr(library, "build", lambda *args, **kw: builds.append(args) or here)
    learning.adopt(built)
    assert library.plan_library(scen, 14) is built and builds == []
    assert library.plan_library(scen, 15) is here and len(builds) == 1  # another size is another library
