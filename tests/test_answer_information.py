"""The answer-information benchmark: the bits a session's answers carried, grouped by how many regions people value."""

import math

import pytest

from benchmarks.answer_information import bits_by_answer, bits_gathered, main, ratio_after, summary_rows
from core.cli import main as tourpref
from core.experiments.report import read_csv
from core.experiments.trace import trace
from core.experiments.trial import ScenarioSpec, TrialSpec
from core.users import USER_KINDS

#: Synthetic maps of 8 regions, 2 robots, fast solvers, as the trace tests.
FLAGS = ["--synthetic", "8", "--robots", "2", "--solver", "greedy", "--tstar-solver", "local", "--seed", "3"]
SCEN = ScenarioSpec(None, None, 8, 2, 2.0, 0)


def spec(trial: int, answers: int = 5) -> TrialSpec:
    return TrialSpec(SCEN, "focused", USER_KINDS.index("focused"), trial, 3, ("default",), answers, "greedy", "local")


def test_each_answer_and_the_library_s_best_carry_at_most_one_bit_and_sessions_sum_them():
    """A forced-choice answer tells at most one bit, and so does the plan library's best question; a session's
    total is the sum of its questions' bits, and the library changes nothing but that column."""
    t = trace(spec(0), library_size=6)
    asked = [q for q in t.questions if q.bits is not None]
    assert asked and all(0.0 <= q.bits <= 1.0 and 0.0 <= q.best_bits <= 1.0 for q in asked)
    total, best = bits_gathered(t, 5)
    assert total == pytest.approx(sum(q.bits for q in asked)) and best == pytest.approx(sum(q.best_bits for q in asked))
    assert bits_gathered(t, 2)[0] == pytest.approx(sum(q.bits for q in asked if q.k <= 2))
    assert bits_gathered(trace(spec(0)), 5) == (pytest.approx(total), None)  # no library: the same answers
    other = trace(spec(1), library_size=6)
    per_k = bits_by_answer([t, other])
    assert len(per_k) == max(len(t.questions), len(other.questions))
    first = [x.questions[0].bits for x in (t, other)]
    assert per_k[0] == pytest.approx(sum(first) / 2)


def test_people_are_grouped_by_their_valued_regions_with_the_bits_to_name_them():
    traces = [("focused", trace(spec(i, answers=3))) for i in range(4)]
    rows = summary_rows(traces, 3)
    groups, overall = rows[:-1], rows[-1]
    assert overall["valued"] == "all" and overall["people"] == 4 == sum(r["people"] for r in groups)
    for r in groups:
        n = int(r["valued"])
        assert r["to_name"] == pytest.approx(math.log2(math.comb(8, n)))
        mine = [t for _, t in traces if int((t.value > 0).sum()) == n]
        assert r["ratio_late"] == pytest.approx(sum(ratio_after(t, 3) for t in mine) / len(mine))
    assert overall["to_name"] is None and overall["library_late"] is None


def test_the_benchmark_replays_the_experiment_s_own_sessions(tmp_path, capsys):
    """Its ratios are the experiment's rows for the same flags: the same people, seeds and answers."""
    args = [*FLAGS, "--user-types", "focused", "--trials", "3", "--answers", "3"]
    assert tourpref(["experiment", *args, "--methods", "default", "--quiet", "--out", str(tmp_path)]) == 0
    want = [r["ratio"] for r in read_csv(tmp_path / "results.csv") if r["answers"] == 3]
    assert main([*args, "--library", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    overall = next(line.split() for line in out if line.startswith("focused") and line.split()[1] == "all")
    assert overall[2] == "3" and float(overall[4]) == pytest.approx(sum(want) / 3, abs=5e-4)


@pytest.mark.parametrize(
    "flags, message", [(["--methods", "decay"], "name one learner"), (["--library", "-1"], "--library")]
)
def test_bad_flags_exit_2_naming_what_is_wrong(flags, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*FLAGS, "--trials", "1", *flags])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
