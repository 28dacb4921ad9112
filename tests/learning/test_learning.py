"""The learning loop (start, propose, record, estimate) and every registered learner through it (paper Section IV)."""

import json

import numpy as np
import pytest

from core import learning, planning
from core.features import basis, features
from core.learning.polytope import Polytope
from core.planning import register_solver
from core.users import BoltzmannUser, DeterministicUser

from .conftest import user_weights

LEARNERS = sorted(learning.GENERATORS)


# -- an exact GTOP by enumeration for tiny single-robot instances (test oracle) ----------------------------------
_EXACT: dict[int, tuple[np.ndarray, list[tuple[int, ...]]]] = {}


def _feasible_visit_sets(sc):
    """Every visit-count vector psi a budget-feasible tour can reach, with one shortest tour for it (Held-Karp)."""
    key = id(sc)
    if key in _EXACT:
        return _EXACT[key]
    L, D = sc.n_points, sc.dist
    s, e = sc.start_nodes[0], sc.end_nodes[0]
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
    for (_, v), (length, path) in best.items():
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
    learning.register("test-exact-max-regret")(_exact_max_regret)


def _deterministic_loop(sc, method, w_star, seed):
    state = learning.start(sc, method, seed=seed, solver="test-exact")
    user = DeterministicUser(w_star)
    rewards = [features(sc, state.tours()) @ w_star]
    for _ in range(300):
        q = learning.propose(sc, state)
        if q.converged:
            return state, rewards
        state = learning.record(sc, state, q, user.choose(q.phi_current, q.phi_new))
        rewards.append(features(sc, state.tours()) @ w_star)
    raise AssertionError(f"{method} did not converge in 300 answers")


def _tiny_users(tiny):
    for sc in tiny:
        for seed in range(4):
            yield sc, seed, user_weights(sc, seed, "s10-uniform" if seed % 2 else "s0.5-linear")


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
    assert reached >= 12  # of 24: the bound is not exact, but usually enough (docs/research-notes.md)


@pytest.mark.parametrize("method", ["max-regret-deterministic", "max-regret", "default"])
def test_every_cut_holds_for_a_deterministic_users_weights(small, method):
    w_star = user_weights(small, 3)
    state = learning.start(small, method, seed=5, solver="greedy")
    user = DeterministicUser(w_star)
    for _ in range(8):
        q = learning.propose(small, state)
        if q.converged:
            break
        state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    assert len(state.cuts) > 0
    assert np.all(np.asarray(state.cuts).reshape(-1, w_star.size) @ w_star >= -1e-12)
    assert Polytope(small.n_features, state.cuts).contains(w_star)


@pytest.mark.parametrize("method", LEARNERS)
def test_generators_return_differing_options_or_convergence(small, method):
    w_star = user_weights(small, 1)
    state = learning.start(small, method, seed=2, solver="greedy")
    user = BoltzmannUser(w_star, seed=9)
    asked = 0
    for _ in range(5):
        q = learning.propose(small, state)
        if q.converged:
            assert q.new is None
            break
        assert q.new is not None and len(q.new) == small.n_robots
        assert not np.allclose(features(small, q.new), features(small, q.current))
        planning.check_feasible(small, q.new)
        state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        asked += 1
    assert state.step == asked


@pytest.mark.parametrize("method", LEARNERS)
def test_noisy_path_survives_contradictory_answers(small, method):
    state = learning.start(small, method, seed=4, solver="greedy")
    q = learning.propose(small, state)
    if q.converged:
        pytest.skip("converged at once")
    # The user answers both ways (contradictory), then once more: the polytope has no interior.
    s1 = learning.record(small, state, q, 1)
    s2 = learning.LearnerState.from_dict({**s1.to_dict(), "step": state.step})
    s2 = learning.record(small, s2, q, 0)
    assert not s2.polytope().has_interior()
    for _ in range(3):
        q2 = learning.propose(small, s2)
        w = learning.estimate(small, s2)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        if q2.converged:
            break
        s2 = learning.record(small, s2, q2, 1)


@pytest.mark.parametrize("method", LEARNERS)
def test_state_round_trip_gives_the_identical_next_query(small, method):
    w_star = user_weights(small, 6)
    state = learning.start(small, method, seed=11, solver="greedy")
    user = BoltzmannUser(w_star, seed=1)
    for _ in range(3):
        q = learning.propose(small, state)
        if q.converged:
            break
        state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
    rebuilt = learning.LearnerState.from_dict(json.loads(json.dumps(state.to_dict())))
    a, b = learning.propose(small, state), learning.propose(small, rebuilt)
    assert a.to_dict() == b.to_dict()
    # A stored query, read back, records the same answer as the original (what the app does after a restart).
    stored = learning.Query.from_dict(json.loads(json.dumps(a.to_dict())))
    assert stored.to_dict() == a.to_dict()
    if not a.converged:
        assert learning.record(small, state, stored, 1).to_dict() == learning.record(small, state, a, 1).to_dict()


def test_record_adds_the_cut_of_the_preferred_option(small):
    state = learning.start(small, "random-uniform", seed=0, solver="greedy")
    q = learning.propose(small, state)
    keep = learning.record(small, state, q, 0)
    take = learning.record(small, state, q, 1)
    d = features(small, q.new) - features(small, q.current)
    assert np.allclose(keep.cuts[-1], -d) and np.allclose(take.cuts[-1], d)
    assert keep.current == state.current and take.current == [list(t) for t in q.new]
    assert keep.step == take.step == state.step + 1
    with pytest.raises(ValueError, match="choice"):
        learning.record(small, state, q, 3)
    with pytest.raises(ValueError, match="step"):
        learning.record(small, keep, q, 0)
    with pytest.raises(ValueError, match="unknown query method"):
        learning.start(small, "nope")


def test_a_generator_registers_the_estimate_of_its_belief(small, registry):
    """``register(name, estimate=...)`` is what ``estimate`` returns for sessions of that method; without one a
    generator's sessions show the Chebyshev centre of the consistent polytope."""
    fixed = np.full(small.n_features, 1.0 / small.n_features)
    learning.register("test-own", estimate=lambda sc, st, opts: fixed)(learning.GENERATORS["random-uniform"])
    learning.register("test-plain")(learning.GENERATORS["random-uniform"])
    state = learning.start(small, "test-own", seed=3, solver="greedy")
    q = learning.propose(small, state)
    state = learning.record(small, state, q, 1)
    assert learning.estimate(small, state) is fixed
    plain = learning.LearnerState.from_dict({**state.to_dict(), "method": "test-plain"})
    cc = plain.polytope().consistent().chebyshev_centre()[0]
    assert learning.estimate(small, plain).tolist() == cc.tolist() and not np.allclose(cc, fixed)
    assert [learning.estimate_kind(m) for m in ("test-own", "test-plain", "default", "max-regret")] == [
        "custom",
        "chebyshev-centre",
        "posterior-mean",
        "chebyshev-centre",
    ]


def test_no_test_strategy_outlives_its_test():
    """The oracles above are registered through the ``registry`` fixture only: outside their tests the
    registries hold the product's strategies alone (what the API's method and solver enums list)."""
    leaked = [n for n in [*learning.GENERATORS, *learning.ESTIMATORS, *planning.SOLVERS] if n.startswith("test-")]
    assert leaked == []
    assert {"default", "max-regret", "random-uniform"} <= set(learning.GENERATORS) and "ils" in planning.SOLVERS


def test_marks_are_kept_in_order_and_the_last_mark_of_a_region_wins(small):
    """A mark sets or clears one region's mark, keeps the order in which the marks were made (a region marked
    again moves to the end), survives a round trip, and a bad region or word is a clear error."""
    state = learning.start(small, "default", seed=3, solver="greedy")
    state = learning.mark(small, state, 2, learning.MATTERS)
    state = learning.mark(small, state, 0, learning.NOT_OF_INTEREST)
    state = learning.mark(small, state, 2, learning.NOT_OF_INTEREST)
    assert list(state.marks.items()) == [(0, "not-of-interest"), (2, "not-of-interest")]
    assert state.step == 0 and state.cuts == []
    cleared = learning.mark(small, state, 0, None)
    assert list(cleared.marks.items()) == [(2, "not-of-interest")]
    rebuilt = learning.LearnerState.from_dict(json.loads(json.dumps(state.to_dict())))
    assert list(rebuilt.marks.items()) == list(state.marks.items())
    for region in (-1, small.n_regions, True, 1.0):
        with pytest.raises(ValueError, match="region must be an index"):
            learning.mark(small, state, region, learning.MATTERS)
    with pytest.raises(ValueError, match="a mark is one of"):
        learning.mark(small, state, 1, "important")
    with pytest.raises(ValueError, match="a mark is one of"):
        learning.LearnerState.from_dict({**state.to_dict(), "marks": [[1, "important"]]})


def test_a_mark_changes_the_shipped_learners_estimate_and_not_the_papers(small):
    """The shipped learner reads marks (a region marked as mattering gains in its estimate, one marked of no
    interest loses); the paper's max-regret learner ignores them."""
    for method, moves in (("default", True), ("max-regret", False)):
        state = learning.start(small, method, seed=4, solver="greedy")
        before = learning.estimate(small, state).reshape(small.n_regions, -1).sum(axis=1)
        marked = learning.mark(small, learning.mark(small, state, 1, learning.MATTERS), 2, learning.NOT_OF_INTEREST)
        after = learning.estimate(small, marked).reshape(small.n_regions, -1).sum(axis=1)
        if moves:
            assert after[1] > before[1] + 0.05 and after[2] < before[2] - 0.02
        else:
            np.testing.assert_array_equal(after, before)
