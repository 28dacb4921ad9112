"""The population-learner benchmark: its information term and sessions with an exact belief over people."""

import numpy as np
import pytest

from benchmarks.population_learner import main, mutual_information, population, session
from core import planning
from core.learning.paper import mutual_information as sampled_information
from core.scenario import synthetic
from core.users import DeterministicUser, accept_probability


def test_information_over_a_uniform_belief_is_that_of_the_members_as_samples():
    """With every member equally likely, the bits of each candidate's answer are the Biyik et al. estimate with
    the members as the weight samples."""
    rng = np.random.default_rng(2)
    W = rng.dirichlet(np.ones(6), size=50)
    current, cands = rng.random(6), rng.random((4, 6))
    p = accept_probability(W @ (cands - current).T, 20.0)
    got = mutual_information(np.full(50, 1 / 50), p)
    want = [sampled_information(current, c, W, 20.0) for c in cands]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    # A belief on one member: its answer tells nothing more.
    one = np.zeros(50)
    one[7] = 1.0
    np.testing.assert_allclose(mutual_information(one, p), 0.0, atol=1e-12)


@pytest.fixture(scope="module")
def scene():
    return synthetic(6, robots=2, seed=3)


def test_a_learner_that_knows_the_person_proposes_its_best_tours_at_once(scene):
    """A population of one (the person): the first question offers the person's T*, which a deterministic
    person takes, and T_curr stays there."""
    w = population(scene, "focused", 1, 4)[0]
    tstar = planning.solve(scene, w, solver="default", seed=0)
    ratios = session(scene, w[None], tstar.features(scene)[None], DeterministicUser(w), w, tstar.reward, 3, 20.0)
    assert ratios[0] < 0.99 and min(ratios[1:]) >= 1.0 - 1e-9


def test_the_answers_tell_the_population_learner_whom_it_asks(scene):
    """Among 30 focused people the learner finds the one it asks: a deterministic person among them ends at
    their own T* (ratio 1) after 8 answers, for each of three people."""
    W = population(scene, "focused", 30, 5)
    phis = np.array([planning.solve(scene, w, solver="default", seed=0).features(scene) for w in W])
    for u in (0, 11, 22):
        r_star = float(W[u] @ phis[u])
        ratios = session(scene, W, phis, DeterministicUser(W[u]), W[u], r_star, 8, 200.0, info=0.1, lookahead=2.0)
        assert ratios[0] < 0.95 and ratios[-1] >= 0.999, (u, ratios)


def test_bad_flags_are_clear_errors(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--synthetic", "5", "--trials", "1"])
    assert exc.value.code == 2 and "--synthetic" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["--trials", "1", "--population", "0"])
    assert exc.value.code == 2 and "--population" in capsys.readouterr().err


def test_with_the_person_in_the_population_a_careful_person_is_found(capsys):
    """``--with-person``: the population holds the person asked besides one other member; a careful person
    (beta 1000) is told apart within five answers, so the population learner ends at the person's T*."""
    main(
        ["--user-types", "focused", "--trials", "2", "--answers", "6", "--beta", "1000"]
        + ["--population", "1", "--with-person", "--tstar-seeds", "1"]
    )
    out = capsys.readouterr().out
    assert "and the person asked" in out
    row = next(line for line in out.splitlines() if line.startswith("| 5 |"))
    assert float(row.split("|")[2]) >= 0.999, out
