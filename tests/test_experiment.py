"""``tourpref experiment``: outputs, reproducibility across local processes and a Dask cluster, bad flags."""

import csv
import json
import math
import statistics

import pytest

from core.cli import main

FAST = ["--synthetic", "5", "--robots", "2", "--user-types", "s0.5-uniform,s10-linear", "--trials", "2",
        "--answers", "3", "--methods", "default,random-uniform,max-regret,decay,reward-decay",
        "--solver", "greedy", "--tstar-solver", "local", "--seed", "7", "--quiet"]


def _rows(path):
    with open(path / "results.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    assert main(["experiment", *FAST, "--out", str(out)]) == 0
    return out


def test_results_csv_reads_back_typed_and_bad_files_name_the_problem(serial, tmp_path):
    from core.experiment import read_csv

    rows = read_csv(serial / "results.csv")
    raw = _rows(serial)
    assert len(rows) == len(raw) > 0
    for typed, text in zip(rows, raw):
        assert typed["trial"] == int(text["trial"]) and typed["answers"] == int(text["answers"])
        assert typed["ratio"] == float(text["ratio"]) and typed["converged"] == (text["converged"] == "True")
    (tmp_path / "a.csv").write_text("method,ratio\ndefault,0.9\n")
    with pytest.raises(ValueError, match="missing columns"):
        read_csv(tmp_path / "a.csv")
    lines = (serial / "results.csv").read_text().splitlines()
    (tmp_path / "b.csv").write_text("\n".join([lines[0], lines[1].replace(lines[1].split(",")[4], "nan?")]) + "\n")
    with pytest.raises(ValueError, match="line 2"):
        read_csv(tmp_path / "b.csv")


def test_outputs(serial):
    rows = _rows(serial)
    # 5 methods x 2 user types x 2 trials x 4 answer counts
    assert len(rows) == 5 * 2 * 2 * 4
    assert {r["method"] for r in rows} == {"default", "random-uniform", "max-regret", "decay", "reward-decay"}
    assert all(float(r["ratio"]) > 0 for r in rows)
    # Reward+Decay is T* itself: ratio 1 by construction
    assert all(float(r["ratio"]) == pytest.approx(1.0) for r in rows if r["method"] == "reward-decay")
    # every learner starts from the same w = 1 tours in a trial
    for t in ("0", "1"):
        start = {r["ratio"] for r in rows if r["answers"] == "0" and r["trial"] == t and r["user_type"] == "s10-linear"
                 and r["method"] in ("default", "random-uniform", "max-regret")}
        assert len(start) == 1
    s = json.loads((serial / "summary.json").read_text())
    per_k = s["methods"]["default"]
    assert [p["answers"] for p in per_k] == [0, 1, 2, 3] and all(p["n"] == 4 for p in per_k)
    # The 95 % interval is Student's t over the 4 ratios of (default, k=3) in results.csv, computed here by
    # hand: t(0.975, 3 degrees of freedom) = 3.18245 from the table, sample standard deviation (n - 1).
    ratios = [float(r["ratio"]) for r in rows if r["method"] == "default" and r["answers"] == "3"]
    assert len(ratios) == 4
    mean = statistics.fmean(ratios)
    half = 3.182446305284 * statistics.stdev(ratios) / math.sqrt(len(ratios))
    assert per_k[3]["mean"] == pytest.approx(mean, rel=1e-12)
    assert per_k[3]["ci95"] == pytest.approx([mean - half, mean + half], rel=1e-9, abs=1e-12)
    assert 0 <= s["calibration"]["share"] <= 1 and s["calibration"]["queries"] > 0
    assert s["run"]["wall_time_s"] > 0 and "default" in s["query_time"]
    assert (serial / "reward_ratio.png").stat().st_size > 1000
    table = (serial / "table.md").read_text().splitlines()
    assert table[0].startswith("| method | k=0 | k=2 | k=3 |") and len(table) == 2 + 5
    row = next(line for line in table if line.startswith("| default |"))
    assert f"{per_k[3]['mean']:.3f}" in row


def test_reproducible_with_local_workers(serial, tmp_path):
    assert main(["experiment", *FAST, "--workers", "2", "--out", str(tmp_path)]) == 0
    assert _rows(tmp_path) == _rows(serial)


def test_dask_cluster_gives_the_same_results(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        assert main(["experiment", *FAST, "--dask", c.scheduler_address, "--out", str(tmp_path)]) == 0
    assert _rows(tmp_path) == _rows(serial)


def test_default_option_changes_the_default_learner_only(serial, tmp_path):
    """An ablation knob reaches the trials (also in worker processes) and is recorded in summary.json."""
    assert main(["experiment", *FAST, "--workers", "2", "--default-option", 'prior="simplex"',
                 "--default-option", "lookahead=0", "--out", str(tmp_path)]) == 0
    base, ablated = _rows(serial), _rows(tmp_path)
    key = lambda r: (r["method"], r["user_type"], r["trial"], r["answers"])  # noqa: E731
    other = {key(r): r["ratio"] for r in base if r["method"] != "default"}
    assert {key(r): r["ratio"] for r in ablated if r["method"] != "default"} == other
    assert [r["ratio"] for r in ablated if r["method"] == "default"] != [r["ratio"] for r in base if r["method"] == "default"]
    cfg = json.loads((tmp_path / "summary.json").read_text())["run"]["default_config"]
    assert cfg["prior"] == "simplex" and cfg["lookahead"] == 0


def test_tstar_is_the_best_of_its_seeds_for_every_trial(tmp_path):
    """T* (and the richer-input baselines) come from ``planning.best_of`` over ``--tstar-seeds`` ILS runs: per
    trial, the stored T* reward is the best of those seeds, and more seeds never lower it."""
    from core import planning
    from core.experiment import ScenarioSpec, TrialSpec, read_csv, trial_user
    from core.users import USER_TYPES

    args = ["experiment", "--synthetic", "12", "--robots", "2", "--user-types", "s0.5-step,s10-uniform",
            "--trials", "2", "--answers", "0", "--methods", "reward-decay,ranking-decay", "--tstar-solver", "ils",
            "--seed", "5", "--quiet"]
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


@pytest.mark.parametrize("flags, message", [
    (["--methods", "default,nope"], "--methods"),
    (["--user-types", "s3-uniform"], "--user-types"),
    (["--trials", "0"], "--trials"),
    (["--tstar-seeds", "0"], "--tstar-seeds"),
    (["--budget-factor", "-1"], "--budget-factor"),
    (["--solver", "magic"], "--solver"),
    (["--regions", "missing.geojson", "--depot", "146,-18"], "--regions"),
    (["--regions", "x.geojson"], "--depot"),
    (["--synthetic", "5", "--depot", "146,-18"], "--depot"),
    (["--synthetic", "5", "--regions", "x.geojson"], "not allowed"),
    (["--depot", "146"], "--depot"),
    (["--default-option", "nope=1"], "--default-option"),
    (["--default-option", "prior=simplex"], "not JSON"),
])
def test_bad_flags_exit_2_naming_the_flag(flags, message, tmp_path, capsys):
    args = ["experiment", "--out", str(tmp_path / "o"), *flags]
    if "--synthetic" not in flags and "--regions" not in flags:
        args += ["--synthetic", "5"]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.csv").exists()
