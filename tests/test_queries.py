"""Query generators and the learner state (paper Section IV)."""

import json

import numpy as np
import pytest

from core import planning, queries
from core.features import basis, features
from core.planning import register_solver
from core.polytope import Polytope
from core.scenario import synthetic
from core.users import BoltzmannUser, DeterministicUser, USER_TYPES, design_weights
from tests.threads import run_in_threads

LEARNERS = sorted(queries.GENERATORS)


# -- an exact GTOP by enumeration for tiny single-robot instances (test oracle) ----------------------------------
_EXACT: dict[int, tuple[np.ndarray, list[tuple[int, ...]]]] = {}


def _feasible_visit_sets(sc):
    """Every visit-count vector psi a budget-feasible tour can reach, with one shortest tour for it (Held-Karp)."""
    key = id(sc)
    if key in _EXACT:
        return _EXACT[key]
    L, D = sc.n_points, sc.dist
    s, e = sc.start_node, sc.end_node
    best: dict[tuple[int, int], tuple[float, tuple[int, ...]]] = {}
    for v in range(L):
        best[(1 << v, v)] = (D[s, v], (v,))
    for mask in range(1, 1 << L):
        for v in range(L):
            if (mask, v) not in best:
                continue
            length, path = best[(mask, v)]
            for u in range(L):
                if mask & (1 << u):
                    continue
                cand = (length + D[v, u], path + (u,))
                k = (mask | (1 << u), u)
                if k not in best or cand[0] < best[k][0]:
                    best[k] = cand
    by_psi: dict[tuple[int, ...], tuple[int, ...]] = {(0,) * sc.n_regions: ()}
    for (mask, v), (length, path) in best.items():
        if length + D[v, e] <= sc.budgets[0] * (1 + 1e-9):
            psi = tuple(np.bincount(sc.point_region[list(path)], minlength=sc.n_regions))
            by_psi.setdefault(psi, path)
    psis = np.array(list(by_psi))
    phis = basis(psis, sc.gammas).reshape(len(psis), -1)
    _EXACT[key] = (phis, list(by_psi.values()))
    return _EXACT[key]


def _exact(sc, w, *, seed=0, **_):
    phis, tours = _feasible_visit_sets(sc)
    return [np.asarray(tours[int(np.argmax(phis @ w))], dtype=np.int64)]


@pytest.fixture(scope="module")
def tiny():
    return [synthetic(4, robots=1, seed=s, vertices=(1, 3), budget_factor=1.6) for s in range(6)]


@pytest.fixture(scope="module")
def small():
    return synthetic(8, robots=2, seed=1)


def _user_w(sc, seed, kind="s10-uniform"):
    ut = USER_TYPES[kind]
    return design_weights(sc, ut.sigma, ut.p, np.random.default_rng(seed))


def _exact_max_regret(ctx):
    """Problem (4) solved exactly on a tiny instance: every feasible visit vector, its best weights in P by LP."""
    phis, _ = _feasible_visit_sets(ctx.scenario)
    poly = ctx.polytope
    best = None
    for phi in phis:
        w = poly.minimize(ctx.phi_current - phi)
        if w is None:
            continue
        regret = float((phi - ctx.phi_current) @ w)
        if regret > 1e-9 and (best is None or regret > best[0]):
            best = (regret, w)
    return [] if best is None else [ctx.candidate(best[1], lambda w, phi: float((phi - ctx.phi_current) @ w))]


@pytest.fixture
def exact(registry):
    """The exact GTOP ("test-exact") and exact Problem (4) ("test-exact-max-regret") of tiny instances,
    registered for one test."""
    register_solver("test-exact", _exact)
    queries.register("test-exact-max-regret")(_exact_max_regret)


def _deterministic_loop(sc, method, w_star, seed):
    state = queries.start(sc, method, seed=seed, solver="test-exact")
    user = DeterministicUser(w_star)
    rewards = [features(sc, state.tours()) @ w_star]
    for _ in range(300):
        q = queries.propose(sc, state)
        if q.converged:
            return state, rewards
        state = queries.record(sc, state, q, user.choose(q.phi_current, q.phi_new))
        rewards.append(features(sc, state.tours()) @ w_star)
    raise AssertionError(f"{method} did not converge in 300 answers")


def _tiny_users(tiny):
    for sc in tiny:
        for seed in range(4):
            yield sc, seed, _user_w(sc, seed, "s10-uniform" if seed % 2 else "s0.5-linear")


def test_exact_max_regret_loop_reaches_the_optimum(tiny, exact):
    """Proposition 1: when Problem (4)'s optimum is no valid cut, T_curr is optimal (exact GTOP, exact (4))."""
    for sc, seed, w_star in _tiny_users(tiny):
        opt = planning.solve(sc, w_star, solver="test-exact").reward
        state, rewards = _deterministic_loop(sc, "test-exact-max-regret", w_star, seed)
        assert rewards[-1] == pytest.approx(opt, abs=1e-9)
        assert np.all(np.asarray(state.cuts).reshape(-1, w_star.size) @ w_star >= -1e-12)


def test_lp_bound_max_regret_converges_without_losing_reward(tiny, exact):
    """The paper's LP upper bound (Problem 5) in place of (4): the loop ends and T_curr never gets worse."""
    reached = 0
    for sc, seed, w_star in _tiny_users(tiny):
        opt = planning.solve(sc, w_star, solver="test-exact").reward
        _, rewards = _deterministic_loop(sc, "max-regret-deterministic", w_star, seed)
        assert np.all(np.diff(rewards) >= -1e-12)
        assert rewards[-1] <= opt + 1e-9
        reached += rewards[-1] >= opt - 1e-9
    assert reached >= 12  # of 24: the bound is not exact, but usually enough (docs/experiments.md)


@pytest.mark.parametrize("method", ["max-regret-deterministic", "max-regret", "default"])
def test_every_cut_holds_for_a_deterministic_users_weights(small, method):
    w_star = _user_w(small, 3)
    state = queries.start(small, method, seed=5, solver="greedy")
    user = DeterministicUser(w_star)
    for _ in range(8):
        q = queries.propose(small, state)
        if q.converged:
            break
        state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    assert len(state.cuts) > 0
    assert np.all(np.asarray(state.cuts).reshape(-1, w_star.size) @ w_star >= -1e-12)
    assert Polytope(small.n_features, state.cuts).contains(w_star)


@pytest.mark.parametrize("method", LEARNERS)
def test_generators_return_differing_options_or_convergence(small, method):
    w_star = _user_w(small, 1)
    state = queries.start(small, method, seed=2, solver="greedy")
    user = BoltzmannUser(w_star, seed=9)
    asked = 0
    for _ in range(5):
        q = queries.propose(small, state)
        if q.converged:
            assert q.new is None
            break
        assert q.new is not None and len(q.new) == small.n_robots
        assert not np.allclose(features(small, q.new), features(small, q.current))
        planning.check_feasible(small, q.new)
        state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        asked += 1
    assert state.step == asked


@pytest.mark.parametrize("method", LEARNERS)
def test_noisy_path_survives_contradictory_answers(small, method):
    state = queries.start(small, method, seed=4, solver="greedy")
    q = queries.propose(small, state)
    if q.converged:
        pytest.skip("converged at once")
    # The user answers both ways (contradictory), then once more: the polytope has no interior.
    s1 = queries.record(small, state, q, 1)
    s2 = queries.LearnerState.from_dict({**s1.to_dict(), "step": state.step})
    s2 = queries.record(small, s2, q, 0)
    assert not s2.polytope().has_interior()
    for _ in range(3):
        q2 = queries.propose(small, s2)
        w = queries.estimate(small, s2)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        if q2.converged:
            break
        s2 = queries.record(small, s2, q2, 1)


@pytest.mark.parametrize("method", LEARNERS)
def test_state_round_trip_gives_the_identical_next_query(small, method):
    w_star = _user_w(small, 6)
    state = queries.start(small, method, seed=11, solver="greedy")
    user = BoltzmannUser(w_star, seed=1)
    for _ in range(3):
        q = queries.propose(small, state)
        if q.converged:
            break
        state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    rebuilt = queries.LearnerState.from_dict(json.loads(json.dumps(state.to_dict())))
    a, b = queries.propose(small, state), queries.propose(small, rebuilt)
    assert a.to_dict() == b.to_dict()
    # A stored query, read back, records the same answer as the original (what the app does after a restart).
    stored = queries.Query.from_dict(json.loads(json.dumps(a.to_dict())))
    assert stored.to_dict() == a.to_dict()
    if not a.converged:
        assert queries.record(small, state, stored, 1).to_dict() == queries.record(small, state, a, 1).to_dict()


def test_record_adds_the_cut_of_the_preferred_option(small):
    state = queries.start(small, "random-uniform", seed=0, solver="greedy")
    q = queries.propose(small, state)
    keep = queries.record(small, state, q, 0)
    take = queries.record(small, state, q, 1)
    d = features(small, q.new) - features(small, q.current)
    assert np.allclose(keep.cuts[-1], -d) and np.allclose(take.cuts[-1], d)
    assert keep.current == state.current and take.current == [list(t) for t in q.new]
    assert keep.step == take.step == state.step + 1
    with pytest.raises(ValueError, match="choice"):
        queries.record(small, state, q, 2)
    with pytest.raises(ValueError, match="step"):
        queries.record(small, keep, q, 0)
    with pytest.raises(ValueError, match="unknown query method"):
        queries.start(small, "nope")


def test_mutual_information_prefers_a_query_that_splits_the_samples():
    rng = np.random.default_rng(0)
    samples = rng.dirichlet(np.ones(2), size=300)
    a = np.array([0.0, 0.0])
    split = np.array([1.0, -1.0])  # half the samples prefer each option
    agree = np.array([1.0, 1.0])  # every sample prefers it: no information
    assert queries.mutual_information(a, split, samples) > 5 * queries.mutual_information(a, agree, samples)
    assert 0 <= queries.mutual_information(a, split, samples) <= 1


def test_richer_input_baselines(small):
    w_star = _user_w(small, 2)
    W = w_star.reshape(small.n_regions, 3)
    dec = queries.baseline_weights("decay", small, w_star).reshape(-1, 3)
    assert np.array_equal(dec.argmax(1), W.argmax(1)) and np.all(dec.sum(1) == 1)
    rk = queries.baseline_weights("ranking-decay", small, w_star).reshape(-1, 3).sum(1)
    assert sorted(rk) == list(range(1, small.n_regions + 1))
    assert rk[np.argmax(W.sum(1))] == small.n_regions
    rw = queries.baseline_weights("reward", small, w_star).reshape(-1, 3)
    assert np.allclose(rw, W.sum(1, keepdims=True))
    assert np.array_equal(queries.baseline_weights("reward-decay", small, w_star), w_star)


def test_default_learns_from_a_noisy_user(small):
    """8 answers of a Boltzmann user take the default learner's tours close to T* (the ILS plan for w*)."""
    first, last = [], []
    for seed in range(4):
        ut = list(USER_TYPES.values())[2 * seed]
        w_star = design_weights(small, ut.sigma, ut.p, np.random.default_rng(seed))
        r_star = planning.solve(small, w_star, solver="default").reward
        state = queries.start(small, "default", seed=seed, solver="greedy")
        user = BoltzmannUser(w_star, seed=seed)
        first.append(features(small, state.tours()) @ w_star / r_star)
        for _ in range(8):
            q = queries.propose(small, state)
            assert not q.converged
            state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        last.append(features(small, state.tours()) @ w_star / r_star)
    assert np.mean(first) < 0.7  # the w = 1 tours are far from T* for these users
    assert np.mean(last) >= 0.95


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
        state = queries.start(small, "default", seed=seed, solver="greedy")
        user = BoltzmannUser(w_star, seed=seed)
        for _ in range(12):
            q = queries.propose(small, state)
            state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        w = queries.estimate(small, state)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        rebuilt = queries.LearnerState.from_dict(json.loads(json.dumps(state.to_dict())))
        assert queries.estimate(small, rebuilt).tolist() == w.tolist()
        cc = state.polytope().consistent().chebyshev_centre()[0]
        value = lambda v: features(small, planning.solve(small, v, "default").tours) @ w_star / r_star  # noqa: E731
        est.append(value(w))
        centre.append(value(cc))
        paper = queries.LearnerState.from_dict({**state.to_dict(), "method": "max-regret"})
        assert queries.estimate(small, paper).tolist() == cc.tolist()
    assert np.mean(est) >= 0.95 and np.mean(est) > np.mean(centre)
    with pytest.raises(ValueError, match="features"):
        queries.estimate(synthetic(3, robots=1, seed=0), state)
    with pytest.raises(ValueError, match="unknown query method 'nope'"):
        queries.estimate(small, queries.LearnerState.from_dict({**state.to_dict(), "method": "nope"}))


def test_a_generator_registers_the_estimate_of_its_belief(small, registry):
    """``register(name, estimate=...)`` is what ``estimate`` returns for sessions of that method; without one a
    generator's sessions show the Chebyshev centre of the consistent polytope."""
    fixed = np.full(small.n_features, 1.0 / small.n_features)
    queries.register("test-own", estimate=lambda sc, st, opts: fixed)(queries.GENERATORS["random-uniform"])
    queries.register("test-plain")(queries.GENERATORS["random-uniform"])
    state = queries.start(small, "test-own", seed=3, solver="greedy")
    q = queries.propose(small, state)
    state = queries.record(small, state, q, 1)
    assert queries.estimate(small, state) is fixed
    plain = queries.LearnerState.from_dict({**state.to_dict(), "method": "test-plain"})
    cc = plain.polytope().consistent().chebyshev_centre()[0]
    assert queries.estimate(small, plain).tolist() == cc.tolist() and not np.allclose(cc, fixed)
    assert [queries.estimate_kind(m) for m in ("test-own", "test-plain", "default", "max-regret")] == [
        "custom", "chebyshev-centre", "posterior-mean", "chebyshev-centre"]


def test_lookahead_values_what_an_answer_teaches():
    """The knowledge gradient is >= 0, and 0 when every weight sample agrees on the best tours."""
    from types import SimpleNamespace

    rng = np.random.default_rng(1)
    ctx = SimpleNamespace(phi_current=np.zeros(2))
    pool = [queries.Candidate(np.ones(2) / 2, (), np.array(phi), 0.0) for phi in ([1.0, 0.0], [0.0, 1.0])]
    spread = rng.dirichlet(np.ones(2), size=400)  # either option could be the better one
    kg = [c.score for c in queries._lookahead(ctx, pool, spread, 1.0)]
    assert min(kg) > 1e-3
    agree = np.tile([0.2, 0.8], (400, 1))  # every sample: the second option is best, whatever the answer
    assert np.allclose([c.score for c in queries._lookahead(ctx, pool, agree, 1.0)], 0.0, atol=1e-12)


def test_default_options_are_replaced_not_changed():
    variant = queries.DEFAULT_OPTIONS.replace(prior="simplex", lookahead=0)
    assert variant.prior == "simplex" and variant.lookahead == 0 and queries.DEFAULT_OPTIONS.prior == "decay"
    with pytest.raises(ValueError, match="unknown default-learner option"):
        queries.DEFAULT_OPTIONS.replace(nope=1)
    with pytest.raises(ValueError, match="prior must be"):
        queries.DEFAULT_OPTIONS.replace(prior="flat")


def test_learners_with_different_options_run_side_by_side_in_threads(small):
    """Two trials in threads of one process (a Dask worker) each get their own learner's options: the
    questions equal those of the same learners run one after the other."""
    variants = {"decay": queries.DEFAULT_OPTIONS.replace(samples=150, moves=5),
                "simplex": queries.DEFAULT_OPTIONS.replace(prior="simplex", samples=150, moves=5, lookahead=0)}

    def session(name: str, out: dict) -> None:
        state = queries.start(small, "default", seed=11, solver="greedy")
        user = BoltzmannUser(_user_w(small, 7), seed=7)
        phis = []
        for _ in range(3):
            q = queries.propose(small, state, options=variants[name])
            phis.append(q.phi_new)
            state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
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
    w_star = _user_w(small, 3)
    state = queries.start(small, "random-uniform", seed=3, solver="greedy")
    user = DeterministicUser(w_star)
    for _ in range(4):
        q = queries.propose(small, state)
        state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    cuts = state.polytope().cuts
    assert len(cuts) >= 3
    for prior in ("decay", "simplex"):
        opts = queries.DEFAULT_OPTIONS.replace(prior=prior, samples=200, moves=10)
        w = queries.posterior_samples(small, cuts, 0, opts)
        w0 = queries.posterior_samples(small, cuts[:0], 0, opts)
        assert w.shape == (200, small.n_features) and np.allclose(w.sum(axis=1), 1.0) and np.all(w >= 0)
        nonzero = (w.reshape(200, small.n_regions, -1) > 0).sum(axis=2)
        if prior == "decay":
            assert np.all(nonzero == 1)
        else:
            assert np.all(nonzero == len(small.gammas))
        agree, agree0 = (w @ cuts.T > 0).mean(axis=0), (w0 @ cuts.T > 0).mean(axis=0)
        assert np.all(agree >= agree0 - 0.05) and agree.mean() > agree0.mean() + 0.1, (agree, agree0)


def test_default_with_tempered_candidates_still_proposes_valid_queries(small):
    """The measured-but-off option (docs/experiments.md) keeps the generator contract."""
    w_star = _user_w(small, 5)
    user = BoltzmannUser(w_star, seed=5)
    opts = queries.DEFAULT_OPTIONS.replace(tempered=(0.3, 0.6), samples=100, moves=5)
    state = queries.start(small, "default", seed=5, solver="greedy")
    for _ in range(3):
        q = queries.propose(small, state, options=opts)
        assert not q.converged and not np.allclose(q.phi_new, q.phi_current)
        state = queries.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    assert len(state.cuts) == 3


def test_no_test_strategy_outlives_its_test():
    """The oracles above are registered through the ``registry`` fixture only: outside their tests the
    registries hold the product's strategies alone (what the API's method and solver enums list)."""
    leaked = [n for n in [*queries.GENERATORS, *queries.ESTIMATORS, *planning.SOLVERS] if n.startswith("test-")]
    assert leaked == []
    assert {"default", "max-regret", "random-uniform"} <= set(queries.GENERATORS) and "ils" in planning.SOLVERS
