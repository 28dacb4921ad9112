"""The question-tree benchmark: greedy set cover, the clairvoyant tree and its exact evaluation."""

from itertools import combinations

import numpy as np
import pytest

from benchmarks.query_tree_bound import DEPTHS, _learner_ratios, greedy_cover, main, question_tree, tree_value
from core import learning
from core.experiments.trial import ScenarioSpec
from core.features import features
from core.learning.bayes import BAYES_OPTIONS


def test_greedy_cover_starts_at_first_and_its_second_pick_is_the_best_pair():
    rng = np.random.default_rng(3)
    ratios = rng.random((40, 9))
    chosen = greedy_cover(ratios, 0, 4)
    assert chosen[0] == 0 and len(set(chosen)) == 4
    best_pair = max(range(1, 9), key=lambda c: np.maximum(ratios[:, 0], ratios[:, c]).mean())
    assert chosen[1] == best_pair
    # Greedy never beats the exhaustive optimum over sets of the same size that contain column 0.
    opt = max(ratios[:, [0, *rest]].max(axis=1).mean() for rest in combinations(range(1, 9), 3))
    assert ratios[:, chosen].max(axis=1).mean() <= opt + 1e-12


def test_deterministic_tree_routes_each_user_to_the_best_tour_on_its_path():
    # 4 users; pool column 0 is T0 (0.5 for everyone), column u+1 is user u's favourite (1.0), others 0.6.
    value = np.full((4, 5), 0.6)
    value[:, 0] = 0.5
    value[np.arange(4), np.arange(1, 5)] = 1.0
    W, r_star, pool = np.eye(4), np.ones(4), value.T  # users' rewards W @ pool.T are ``value``, T* rewards 1
    tree, tree_pool = question_tree(W, r_star, pool, depth=2, beta=None)
    assert len(tree) == 3 and np.array_equal(tree_pool, pool)
    # Each path sees two proposals, so at most two users find their favourite ones: every other user ends at 0.6.
    got = tree_value(tree, W, r_star, tree_pool, None, 2)
    assert np.allclose(np.sort(got), [0.6, 0.6, 1.0, 1.0])
    assert np.allclose(tree_value(tree, W, r_star, tree_pool, None, 0), 0.5)


def test_planned_tours_join_the_pool_and_are_proposed_when_best():
    # Two users who both value dimension 2, which no pool tour offers; the plan for their mean weight does.
    W = np.array([[0.2, 0.0, 0.8], [0.0, 0.2, 0.8]])
    pool = np.array([[1.0, 1.0, 0.0], [2.0, 0.0, 0.0]])
    plan = lambda w: np.array([0.0, 0.0, 3.0]) if w[2] > 0.5 else pool[0]  # noqa: E731
    tree, tree_pool = question_tree(W, np.ones(2), pool, depth=1, beta=None, plan=plan)
    assert len(tree_pool) == 3 and tree == [2]


def test_boltzmann_evaluation_is_the_expectation_over_answers():
    rng = np.random.default_rng(0)
    reward = rng.random((6, 7))
    value = reward / reward.max(axis=1, keepdims=True)
    beta = 5.0
    W, r_star, pool = np.eye(6), reward.max(axis=1), reward.T
    tree, _ = question_tree(W, r_star, pool, depth=3, beta=beta)
    exact = tree_value(tree, W, r_star, pool, beta, 3)
    # Monte Carlo: walk each user down the tree with sampled Boltzmann answers.
    runs = 20000
    total = np.zeros(len(value))
    for u in range(len(value)):
        for _ in range(runs // 10):
            c, node = 0, 0
            for _ in range(3):
                t = tree[node]
                p = 1.0 / (1.0 + np.exp(-beta * (reward[u, t] - reward[u, c])))
                took = rng.random() < p
                node = 2 * node + 1 + int(took)
                c = t if took else c
            total[u] += value[u, c]
    assert np.allclose(total / (runs // 10), exact, atol=0.02)


@pytest.mark.parametrize("flag", ["--tstar-seeds", "--users", "--workers"])
def test_a_count_below_one_is_a_clear_error_before_any_work(flag, monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["query_tree_bound", "--synthetic", "4", flag, "0"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2 and f"{flag} must be at least 1, got 0" in capsys.readouterr().err


def test_learner_sessions_start_at_the_trees_first_tours_and_replay_from_their_seed():
    spec = ScenarioSpec(None, None, 5, 2, 2.0, 0)
    sc = spec.build(11)
    w = np.random.default_rng(2).dirichlet(np.ones(sc.n_features))
    got = _learner_ratios((spec, 11, w, 1.0, 7, BAYES_OPTIONS))
    assert got.shape == (len(DEPTHS),)
    # k = 0 is T0, the first T_curr of every learner and the tree's root
    assert got[0] == pytest.approx(float(features(sc, learning.start(sc).tours()) @ w))
    assert np.array_equal(
        got, _learner_ratios((spec, 11, w, 1.0, 7, BAYES_OPTIONS))
    )  # a seeded session replays exactly
    assert np.allclose(_learner_ratios((spec, 11, w, 2.0, 7, BAYES_OPTIONS)), got / 2)  # ratios to the given T* reward


@pytest.mark.slow
def test_learner_column_is_paired_with_the_tree_on_the_same_users(monkeypatch, capsys):
    # one user per type in each half, all of them met by the learner: the paired tree column is the table's
    monkeypatch.setattr(
        "sys.argv", ["query_tree_bound", "--synthetic", "4", "--users", "1", "--workers", "1", "--learner", "1"]
    )
    assert main() == 0
    out = capsys.readouterr().out
    table, paired = out.split("the default learner (as shipped) on 8 of the held-out users")
    rows = {
        int(line.split("|")[1]): line.split("|")[2:]
        for line in table.splitlines()
        if line.startswith("| ") and line[2].isdigit()
    }
    paired_rows = [line.split("|") for line in paired.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [int(cells[1]) for cells in paired_rows] == list(DEPTHS) == sorted(rows)
    for cells in paired_rows:
        k = int(cells[1])
        assert cells[2].strip() == rows[k][2].split("±")[0].strip()  # the Boltzmann tree over the same 8 users
    assert paired_rows[0][4].strip() in ("+0.000 ± 0.000", "-0.000 ± 0.000")  # both start from T0


def _paired_column(out: str, column: int) -> list[str]:
    paired = out.split("held-out users, against the Boltzmann tree")[1]
    return [
        line.split("|")[column].strip() for line in paired.splitlines() if line.startswith("| ") and line[2].isdigit()
    ]


@pytest.mark.slow
def test_a_tree_built_for_the_learners_prior_meets_the_same_held_out_people(monkeypatch, capsys):
    args = ["query_tree_bound", "--synthetic", "4", "--users", "1", "--workers", "1", "--learner", "1"]
    outs = {}
    for population in ("design", "prior"):
        monkeypatch.setattr("sys.argv", [*args, "--population", population])
        assert main() == 0
        outs[population] = capsys.readouterr().out
        assert f"users select ({population})" in outs[population]
    # who the tree is built for changes nothing about the held-out people, their T* or the learner's sessions
    assert _paired_column(outs["prior"], 3) == _paired_column(outs["design"], 3)
    assert len(_paired_column(outs["prior"], 3)) == len(DEPTHS)


def test_a_negative_learner_count_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["query_tree_bound", "--synthetic", "4", "--learner", "-1"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2 and "--learner must be 0 or more, got -1" in capsys.readouterr().err


@pytest.mark.slow
def test_a_changed_learner_meets_the_same_people_and_the_same_trees(monkeypatch, capsys):
    args = ["query_tree_bound", "--synthetic", "4", "--users", "1", "--workers", "1", "--learner", "1"]
    outs = {}
    for extra in ([], ["--default-option", "thompson=0", "--default-option", "lookahead=0"]):
        monkeypatch.setattr("sys.argv", [*args, *extra])
        assert main() == 0
        outs[len(extra)] = capsys.readouterr().out
    assert "the default learner (thompson=0, lookahead=0) on 8" in outs[4]
    assert _paired_column(outs[4], 2) == _paired_column(outs[0], 2)  # the tree on the same people
    assert _paired_column(outs[4], 3) != _paired_column(outs[0], 3)  # another learner's sessions


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--default-option", "lookahead=0"], "--default-option changes the learner of --learner N"),
        (["--learner", "1", "--default-option", "colour=1"], "--default-option must be KEY=JSON with KEY one of"),
        (["--learner", "1", "--default-option", "ratio=1"], "ratio must be true or false"),
    ],
)
def test_a_bad_learner_override_is_a_clear_error_before_any_work(extra, message, monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["query_tree_bound", "--synthetic", "4", *extra])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2 and message in capsys.readouterr().err
