"""``tourpref experiment``: outputs, reproducibility across local processes and a Dask cluster, bad flags."""

import json
import math
import statistics

import pytest

from core.cli import main

from ..conftest import GREEN_ZONES, needs_green_zones
from .conftest import FAST, result_rows


@pytest.mark.slow
def test_outputs(serial):
    rows = result_rows(serial)
    # 5 methods x 2 user types x 2 trials x 4 answer counts
    assert len(rows) == 5 * 2 * 2 * 4
    assert {r["method"] for r in rows} == {"default", "random-uniform", "max-regret", "decay", "reward-decay"}
    assert all(float(r["ratio"]) > 0 for r in rows)
    # Reward+Decay is T* itself: ratio 1 by construction
    assert all(float(r["ratio"]) == pytest.approx(1.0) for r in rows if r["method"] == "reward-decay")
    # every learner starts from the same w = 1 tours in a trial
    for t in ("0", "1"):
        start = {
            r["ratio"]
            for r in rows
            if r["answers"] == "0"
            and r["trial"] == t
            and r["user_type"] == "s10-linear"
            and r["method"] in ("default", "random-uniform", "max-regret")
        }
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
    assert result_rows(tmp_path) == result_rows(serial)


@pytest.mark.slow
def test_dask_cluster_gives_the_same_results(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        assert main(["experiment", *FAST, "--dask", c.scheduler_address, "--out", str(tmp_path)]) == 0
    assert result_rows(tmp_path) == result_rows(serial)


def test_default_option_changes_the_default_learner_only(serial, tmp_path):
    """An ablation knob reaches the trials (also in worker processes) and is recorded in summary.json."""
    assert (
        main(
            [
                "experiment",
                *FAST,
                "--workers",
                "2",
                "--default-option",
                'prior="simplex"',
                "--default-option",
                "lookahead=0",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    base, ablated = result_rows(serial), result_rows(tmp_path)
    key = lambda r: (r["method"], r["user_type"], r["trial"], r["answers"])  # noqa: E731
    other = {key(r): r["ratio"] for r in base if r["method"] != "default"}
    assert {key(r): r["ratio"] for r in ablated if r["method"] != "default"} == other
    assert [r["ratio"] for r in ablated if r["method"] == "default"] != [
        r["ratio"] for r in base if r["method"] == "default"
    ]
    cfg = json.loads((tmp_path / "summary.json").read_text())["run"]["default_config"]
    assert cfg["prior"] == "simplex" and cfg["lookahead"] == 0


def test_tie_band_users_answer_same_and_the_run_counts_them(serial, tmp_path, capsys):
    """With --tie-band the users answer "about the same" for close pairs; summary.json counts those answers
    per method, and the baselines (no answers) are unchanged."""
    assert main(["experiment", *FAST, "--tie-band", "0.5", "--out", str(tmp_path)]) == 0
    run = json.loads((tmp_path / "summary.json").read_text())["run"]
    assert run["tie_band"] == 0.5 and run["same_answers"]["default"] > 0 and run["same_answers"]["decay"] == 0
    assert '"about the same" answers (band 0.5)' in capsys.readouterr().out
    base = {(r["method"], r["user_type"], r["trial"], r["answers"]): r["ratio"] for r in result_rows(serial)}
    for r in result_rows(tmp_path):
        if r["method"] in ("decay", "reward-decay"):
            assert r["ratio"] == base[(r["method"], r["user_type"], r["trial"], r["answers"])]
    forced = json.loads((serial / "summary.json").read_text())["run"]
    assert forced["tie_band"] == 0 and set(forced["same_answers"].values()) == {0}


def test_marks_keep_the_people_and_answers_and_the_run_reports_them(serial, tmp_path, capsys):
    """With --marks every person marks regions before the first question: the rows count the marks, the
    baselines and the start are those of the run without marks (the same people), the shipped learner's rows
    change, and the summary reports interval coverage and repeated trades."""
    assert main(["experiment", *FAST, "--marks", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "marks per person by the last answer" in out and "90% intervals of the region shares" in out
    base = {(r["method"], r["user_type"], r["trial"], r["answers"]): r for r in result_rows(serial)}
    changed, per_person = 0, {}
    for r in result_rows(tmp_path):
        b = base[(r["method"], r["user_type"], r["trial"], r["answers"])]
        if r["method"] in ("decay", "reward-decay") or r["answers"] == "0":
            assert r["ratio"] == b["ratio"] and r["marks"] == "0"
        else:  # every learner sees the same person's marks (at most 2; a person may have fewer to make)
            per_person.setdefault((r["user_type"], r["trial"]), set()).add(int(r["marks"]))
        changed += r["method"] == "default" and r["ratio"] != b["ratio"]
    assert changed > 0
    assert all(len(m) == 1 and 0 < m.pop() <= 2 for m in per_person.values())
    summary = json.loads((tmp_path / "summary.json").read_text())
    cov = summary["coverage90"]
    assert set(cov) == {"0"} and 0 < cov["0"]["held"] <= cov["0"]["regions"]
    assert summary["repeated_trades"]["default"]["questions"] > 0


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--methods", "default,nope"], "--methods"),
        (["--user-types", "s3-uniform"], "--user-types"),
        (["--trials", "0"], "--trials"),
        (["--tstar-seeds", "0"], "--tstar-seeds"),
        (["--budget-factor", "-1"], "--budget-factor"),
        (["--tie-band", "-0.1"], "--tie-band"),
        (["--solver", "magic"], "--solver"),
        (["--regions", "missing.geojson", "--depot", "146,-18"], "--regions"),
        (["--regions", "x.geojson"], "--depot"),
        (["--synthetic", "5", "--depot", "146,-18"], "--depot"),
        (["--synthetic", "5", "--regions", "x.geojson"], "not allowed"),
        (["--depot", "146"], "--depot"),
        (["--default-option", "nope=1"], "--default-option"),
        (["--default-option", "prior=simplex"], "not JSON"),
        (["--synthetic", "5", "--nearest", "4"], "--nearest"),
        (["--beta", "0"], "--beta"),
        (["--marks", "-1"], "--marks"),
        (["--marks-wrong", "1.5"], "--marks-wrong"),
        (["--marks-at", "end"], "--marks-at"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(flags, message, tmp_path, capsys):
    args = ["experiment", "--out", str(tmp_path / "o"), *flags]
    if "--synthetic" not in flags and "--regions" not in flags:
        args += ["--synthetic", "5"]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.csv").exists()


@needs_green_zones
def test_people_outside_the_design_on_the_green_zones_nearest_a_depot(tmp_path):
    """User kinds, the users' beta and a map of the regions nearest the depot reach the trials and the summary."""
    args = ["experiment", "--regions", str(GREEN_ZONES), "--depot", "146.82,-19.26", "--nearest", "6"]
    args += ["--robots", "2", "--user-types", "focused,dense", "--beta", "5", "--trials", "2", "--answers", "2"]
    args += ["--methods", "default,random-uniform", "--solver", "greedy", "--tstar-solver", "local", "--quiet"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    run = json.loads((tmp_path / "summary.json").read_text())["run"]
    assert (run["regions"], run["beta"], run["nearest"]) == (6, 5.0, 6)
    rows = result_rows(tmp_path)
    assert {r["user_type"] for r in rows} == {"focused", "dense"}
    # Streams are keyed by the kind, so a focused person is not the dense person of the same trial.
    tstar = {(r["user_type"], r["trial"]): r["tstar_reward"] for r in rows}
    assert tstar["focused", "0"] != tstar["dense", "0"]
