"""The Chao TOP reader: mapping onto a Scenario, round trip of a generated file, errors, the shared files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core import planning as P
from core.io import top
from core.io.geojson import SHARED_DATA
from core.scenario import ScenarioError

CHAO = SHARED_DATA / "top" / "chao"
BKS = SHARED_DATA / "top" / "chao_bks.txt"
needs_chao = pytest.mark.skipif(not BKS.is_file(), reason=f"shared TOP data not found at {BKS}")


def write_instance(path: Path, xy: np.ndarray, scores: np.ndarray, m: int, tmax: float) -> Path:
    lines = [f"n {len(xy)}", f"m {m}", f"tmax {tmax}"] + [
        f"{x:.3f}\t{y:.3f}\t{s:g}" for (x, y), s in zip(xy, scores, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_round_trip_of_a_generated_file(tmp_path):
    rng = np.random.default_rng(0)
    xy = np.round(rng.uniform(0, 20, size=(9, 2)), 3)
    scores = np.r_[0, rng.integers(1, 30, 7), 0]
    scen, w = top.load(write_instance(tmp_path / "p9.2.a.txt", xy, scores, 2, 31.5))
    assert scen.n_points == 7 and scen.n_robots == 2 and scen.n_regions == 7
    np.testing.assert_array_equal(scen.starts[0], xy[0])
    np.testing.assert_array_equal(scen.ends[0], xy[-1])
    np.testing.assert_array_equal(scen.points, xy[1:-1])
    np.testing.assert_array_equal(w, scores[1:-1])
    assert scen.gammas == (0.0,) and not scen.geographic
    np.testing.assert_array_equal(scen.budgets, [31.5, 31.5])
    # Euclidean, not rounded: node L is the start, L + 1 the end
    assert scen.dist[scen.start_nodes[0], 0] == pytest.approx(np.hypot(*(xy[0] - xy[1])), rel=1e-15)
    assert scen.dist[scen.start_nodes[0], scen.end_nodes[0]] == pytest.approx(np.hypot(*(xy[0] - xy[-1])), rel=1e-15)
    # routes in file order with start and end; score counts a location once across the fleet
    assert top.file_route(scen, np.array([2, 0])) == [0, 3, 1, 8]
    assert top.score(scen, [np.array([0, 1]), np.array([1])]) == scores[1] + scores[2]
    assert P.solve(scen, w, "greedy").reward == pytest.approx(top.score(scen, list(P.solve(scen, w, "greedy").tours)))


def test_a_second_visit_by_another_robot_earns_nothing(tmp_path):
    xy = np.array([[0, 0], [1, 0], [2, 0]], dtype=float)
    scen, w = top.load(write_instance(tmp_path / "p1.2.a.txt", xy, np.array([0, 10, 0]), 2, 5))
    from core.features import features

    assert float(features(scen, [np.array([0]), np.array([0])]) @ w) == 10.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "missing header line 'n"),
        ("n 3\nm 1\n", "missing header line 'tmax"),
        ("n 3\nk 1\ntmax 2\n0 0 0\n1 1 1\n2 2 0\n", "line 2: expected 'm <value>'"),
        ("n 3\nm 1\ntmax 2\n0 0 0\n1 1 1\n", "header says n 3 but 2 vertex lines"),
        ("n 3\nm 1\ntmax 2\n0 0 0\n1 x 1\n2 2 0\n", "line 5: y 'x' is not a number"),
        ("n 3\nm 1\ntmax 2\n0 0 0\n1 1\n2 2 0\n", "line 5: expected 'x y score'"),
        ("n 3\nm 0\ntmax 2\n0 0 0\n1 1 1\n2 2 0\n", "m must be an integer >= 1"),
        ("n 3\nm 1\ntmax -2\n0 0 0\n1 1 1\n2 2 0\n", "tmax must be >= 0"),
        ("n 2\nm 1\ntmax 2\n0 0 0\n2 2 0\n", "n must be an integer >= 3"),
        ("n 3\nm 1\ntmax 2\n0 0 0\n1 1 -1\n2 2 0\n", "scores must be >= 0"),
    ],
)
def test_malformed_files_are_rejected_with_the_line(tmp_path, text, message):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        top.read_instance(f)


def test_missing_file_and_reference_errors(tmp_path):
    with pytest.raises(ScenarioError, match="no such TOP instance file"):
        top.read_instance(tmp_path / "nope.txt")
    with pytest.raises(ScenarioError, match="no such reference file"):
        top.read_reference(tmp_path / "nope.txt")
    ref = tmp_path / "ref.txt"
    ref.write_text("p1.2.a.txt 10\n\n# comment\np1.2.b.txt 15.5\n")
    assert top.read_reference(ref) == {"p1.2.a.txt": 10.0, "p1.2.b.txt": 15.5}
    ref.write_text("p1.2.a.txt 10 extra\n")
    with pytest.raises(ScenarioError, match="line 1: expected '<instance name> <value>'"):
        top.read_reference(ref)
    ref.write_text("p1.2.a.txt ten\n")
    with pytest.raises(ScenarioError, match="line 1: value 'ten' is not a number"):
        top.read_reference(ref)


def test_instance_key():
    assert top.instance_key("x/p4.3.k.txt") == (4, 3, "k")
    assert top.instance_key("TOP_format.txt") is None


@needs_chao
def test_shared_files_read_and_references_cover_them():
    ref = top.read_reference(BKS)
    assert len(ref) == 387
    files = sorted(CHAO.rglob("p*.txt"))
    assert len(files) == 387 and all(f.name in ref for f in files)
    scen, w = top.load(CHAO / "Set4" / "p4.2.a.txt")
    assert scen.n_points == 98 and scen.n_robots == 2 and scen.budgets[0] == 25.0 and w.size == 98


@needs_chao
def test_solvers_on_a_chao_instance_are_feasible_and_score_what_they_report():
    scen, w = top.load(CHAO / "Set5" / "p5.2.k.txt")
    for name in ("greedy", "local", "ils"):
        plan = P.solve(scen, w, name, iterations=20)
        P.check_feasible(scen, plan.tours)
        visited = np.concatenate(plan.tours)
        assert len(np.unique(visited)) == len(visited)  # gamma = 0: no location twice across the fleet
        assert plan.reward > 0 and top.score(scen, list(plan.tours)) == pytest.approx(plan.reward)
