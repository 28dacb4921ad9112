"""One trial: T* is the best of its seeds, as the experiment command stores it."""

import json

import pytest

from core import planning
from core.cli import main
from core.experiments.report import read_csv
from core.experiments.trial import ScenarioSpec, TrialSpec, trial_user
from core.users import USER_TYPES


@pytest.mark.slow
def test_tstar_is_the_best_of_its_seeds_for_every_trial(tmp_path):
    """T* (and the richer-input baselines) come from ``planning.best_of`` over ``--tstar-seeds`` ILS runs: per
    trial, the stored T* reward is the best of those seeds, and more seeds never lower it."""
    args = [
        "experiment",
        "--synthetic",
        "12",
        "--robots",
        "2",
        "--user-types",
        "s0.5-step,s10-uniform",
        "--trials",
        "2",
        "--answers",
        "0",
        "--methods",
        "reward-decay,ranking-decay",
        "--tstar-solver",
        "ils",
        "--seed",
        "5",
        "--quiet",
    ]
    stored = {}
    for seeds in (1, 3):
        assert main([*args, "--tstar-seeds", str(seeds), "--out", str(tmp_path / str(seeds))]) == 0
        rows = read_csv(tmp_path / str(seeds) / "results.csv")
        stored[seeds] = {(r["user_type"], r["trial"]): r["tstar_reward"] for r in rows}
        assert json.loads((tmp_path / str(seeds) / "summary.json").read_text())["run"]["tstar_seeds"] == seeds
        assert all(r["ratio"] == pytest.approx(1.0) for r in rows if r["method"] == "reward-decay")
    assert len(stored[1]) == 4 and all(stored[3][k] >= stored[1][k] for k in stored[1])
    scen = ScenarioSpec(None, None, 12, 2, 2.0, 0)
    better = False
    for (t, i), r_star in stored[3].items():
        sc, w, _ = trial_user(TrialSpec(scen, t, list(USER_TYPES).index(t), i, 5, (), 0, "local", "ils"))
        runs = [planning.solve(sc, w, "ils", seed=s).reward for s in range(3)]
        assert r_star == pytest.approx(max(runs), rel=1e-12)
        assert stored[1][(t, i)] == pytest.approx(runs[0], rel=1e-12)
        better |= max(runs) > runs[0] * (1 + 1e-9)
    assert better, "seeds 1-2 beat seed 0 in no trial: the comparison shows nothing"
