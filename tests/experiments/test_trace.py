"""``tourpref experiment --trace``: one person's session replayed question by question."""

import numpy as np
import pytest

from core.cli import main
from core.experiments.report import read_csv
from core.experiments.trace import trace
from core.experiments.trial import ScenarioSpec, TrialSpec
from core.users import USER_KINDS

#: Synthetic maps of 8 regions, 2 robots, fast solvers: a few seconds per person.
SCEN = ScenarioSpec(None, None, 8, 2, 2.0, 0)
FLAGS = ["--synthetic", "8", "--robots", "2", "--solver", "greedy", "--tstar-solver", "local", "--seed", "3"]


def spec(kind: str, trial: int, method: str = "default", answers: int = 5) -> TrialSpec:
    return TrialSpec(SCEN, kind, USER_KINDS.index(kind), trial, 3, (method,), answers, "greedy", "local")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["default", "max-regret"])
def test_a_trace_is_the_experiment_s_own_session(method, tmp_path):
    """The ratios a trace shows are the rows the experiment writes for the same trials: the same person, seeds
    and answers (a trace that replayed another session would be no help explaining a table)."""
    out = tmp_path / "run"
    args = ["experiment", *FLAGS, "--user-types", "focused", "--trials", "3", "--answers", "5"]
    assert main([*args, "--methods", method, "--quiet", "--out", str(out)]) == 0
    rows = read_csv(out / "results.csv")
    for trial in range(3):
        t = trace(spec("focused", trial, method))
        want = {r["answers"]: r["ratio"] for r in rows if r["trial"] == trial}
        assert t.questions and t.start == pytest.approx(want[0], rel=1e-12)
        for q in t.questions:
            assert q.after == pytest.approx(want[q.k], rel=1e-12)


def test_a_trace_says_what_each_question_changes():
    """Per question: the plans' ratios, the answer moving T_curr (kept, or replaced by T_new), the regions
    T_new visits more and less often, and fewer untested regions as cuts accumulate; at the end the person's
    values, the estimate and the visits, each over every region."""
    t = trace(spec("focused", 1, answers=8))
    assert len(t.questions) >= 1
    assert np.isclose(t.value.sum(), 1) and np.isclose(t.estimate.sum(), 1) and (t.value > 0).sum() >= 2
    untested = [q.untouched for q in t.questions]
    assert untested == sorted(untested, reverse=True) and untested[0] < t.n_regions
    for q in t.questions:
        if q.new is None:
            continue
        assert q.added or q.dropped  # the plans differ, so some region's visits do
        assert not set(q.added) & set(q.dropped)
        assert q.after == pytest.approx(q.new if q.choice == 1 else q.current)
    assert t.final_visits.shape == t.tstar_visits.shape == (t.n_regions,)
    assert t.tstar_visits.sum() > 0 and t.final_visits.sum() > 0


def test_the_trace_command_prints_every_question_and_the_valued_regions(capsys):
    assert main(["experiment", *FLAGS, "--user-types", "focused", "--trace", "1", "--answers", "4"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("default: T_curr")
    head = next(i for i, line in enumerate(out) if line.startswith("region  value"))
    questions = [line.split() for line in out[2:head]]
    assert [int(q[0]) for q in questions] == list(range(1, len(questions) + 1)) and 1 <= len(questions) <= 4
    assert all(0.0 <= float(q[6]) <= 1.0 for q in questions)  # bits: what a forced-choice answer can tell
    valued = [line.split() for line in out[head + 1 : -1]]
    assert len(valued) >= 2 and all(0 < float(v[1]) <= 1 for v in valued)  # focused: 2 to 5 regions


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--user-types", "focused,dense"], "one --user-types kind"),
        (["--user-types", "focused", "--methods", "decay"], "one learner"),
        (["--user-types", "focused", "--methods", "default,max-regret"], "one learner"),
        (["--user-types", "focused", "--out", "x"], "drop --out"),
        (["--user-types", "focused", "--trace", "-1"], "--trace"),
    ],
)
def test_bad_trace_flags_exit_2_naming_what_is_wrong(flags, message, capsys):
    args = ["experiment", *FLAGS, *flags]
    if "--trace" not in flags:
        args += ["--trace", "0"]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
