"""``tourpref experiment merge`` (core/experiments/merge.py): a re-run method replaces its rows, other trials
are refused."""

import pytest

from core.cli import main
from core.experiments.report import read_csv

from .conftest import SMALL

FAST = [*SMALL, "--answers", "2"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    # NEW re-runs `default` with another prior, so its rows differ from BASE's (the same users and T*).
    for name, methods, extra in (
        ("base", "default,random-uniform", ["--seed", "7"]),
        ("new", "default,max-regret", ["--seed", "7", "--default-option", 'prior="simplex"']),
        ("other", "max-regret", ["--seed", "8"]),
    ):
        assert main(["experiment", *FAST, "--methods", methods, *extra, "--out", str(root / name)]) == 0
    return root


def test_merge_replaces_the_new_runs_methods_and_keeps_the_rest(runs, capsys):
    out = runs / "merged"
    assert main(["experiment", "merge", str(runs / "base"), str(runs / "new"), "--out", str(out)]) == 0
    base, new, merged = (read_csv(runs / n / "results.csv") for n in ("base", "new", "merged"))
    key = lambda r: (r["method"], r["user_type"], r["trial"], r["answers"])  # noqa: E731
    want = {key(r): r["reward"] for r in base if r["method"] == "random-uniform"} | {key(r): r["reward"] for r in new}
    assert {key(r): r["reward"] for r in merged} == want
    assert len(merged) == len(want)
    last = lambda rows: [r["reward"] for r in rows if r["method"] == "default" and r["answers"] == 2]  # noqa: E731
    assert last(base) != last(new)  # else the replacement above would not show
    table = (out / "table.md").read_text().splitlines()
    assert [line.split(" | ")[0] for line in table[2:]] == ["| default", "| random-uniform", "| max-regret"]
    assert (out / "reward_ratio.png").stat().st_size > 1000
    assert "4 trials" in capsys.readouterr().out


def test_merge_refuses_runs_of_other_trials(runs, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["experiment", "merge", str(runs / "base"), str(runs / "other"), "--out", str(runs / "bad")])
    assert exc.value.code == 2
    assert "not hold the same trials" in capsys.readouterr().err
    assert not (runs / "bad").exists()


def test_merge_names_a_folder_without_results(runs, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["experiment", "merge", str(runs / "base"), str(tmp_path), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert f"{tmp_path}: not an experiment output folder" in capsys.readouterr().err


def test_a_run_without_out_still_exits_2_naming_it(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["experiment", *FAST])
    assert exc.value.code == 2
    assert "--out" in capsys.readouterr().err


def test_merge_with_a_label_keeps_both_variants_and_prints_their_paired_difference(runs, capsys):
    out = runs / "labelled"
    args = ["experiment", "merge", str(runs / "base"), str(runs / "new"), "--label", "(simplex)", "--out", str(out)]
    assert main(args) == 0
    merged = read_csv(out / "results.csv")
    assert {r["method"] for r in merged} == {"default", "random-uniform", "default (simplex)", "max-regret (simplex)"}
    at = lambda m: {(r["user_type"], r["trial"]): r["ratio"] for r in merged if r["method"] == m and r["answers"] == 2}  # noqa: E731
    new, old = at("default (simplex)"), at("default")
    want = sum(new[t] - old[t] for t in new) / len(new)
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if x.startswith("paired default (simplex) - default (4 trials)"))
    assert f"k=2 {want:+.4f}" in line
    assert "paired max-regret" not in printed  # BASE has no max-regret to compare with
