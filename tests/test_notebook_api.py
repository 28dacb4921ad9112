"""The notebook API (``core``'s flat names, :mod:`core.api`) and the example of docs/notebook.md, run as it
stands there."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import core
from core import learning

ROOT = Path(__file__).resolve().parents[1]


def _doc_example() -> str:
    (code,) = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "notebook.md").read_text(), re.S)
    return code


def test_the_doc_s_example_is_ten_lines_and_runs_as_printed():
    code = _doc_example()
    assert len([line for line in code.splitlines() if line.strip()]) == 10
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    printed = re.search(r"^reward ratio (.*)$", out.stdout, re.M)
    assert printed is not None, out.stdout
    ratios = [float(x) for x in printed.group(1).split(" -> ")]
    assert len(ratios) == 6  # before the first answer and after each of 5
    # the doc quotes what it prints
    assert f"reward ratio {printed.group(1)}" in (ROOT / "docs" / "notebook.md").read_text()


def test_every_name_of_the_api_is_there_and_is_core_s_own_object():
    for name in core.__all__:
        assert getattr(core, name) is not None
    assert core.solve is core.planning.solve and core.propose is learning.propose
    assert core.Scenario is core.scenario.Scenario


def test_importing_core_loads_no_numerics():
    code = "import sys, core; print(sorted(m for m in ('numpy', 'numba', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stderr


def test_simulate_is_the_session_loop_of_start_propose_record():
    sc = core.synthetic(8, robots=2, seed=1)
    w_star = core.person(sc, "s10-uniform", seed=3)
    run = core.simulate(sc, w_star, answers=3, seed=5)
    # the same session by hand, with the same person
    user = core.BoltzmannUser(w_star, seed=5)
    state = core.start(sc, method="default", seed=5)
    for step in run.steps:
        q = core.propose(sc, state)
        assert q.to_dict() == step.query.to_dict()
        if q.converged:
            break
        state = core.record(sc, state, q, user.choose(q.phi_current, q.phi_new))
        assert state.to_dict() == step.state.to_dict()
    assert run.state.to_dict() == state.to_dict()
    r_star = run.tstar.reward
    assert np.isclose(run.ratios[-1], float(core.features.features(sc, state.tours()) @ w_star) / r_star)
    assert run.ratio == run.ratios[-1] and len(run.ratios) == 1 + sum(not s.converged for s in run.steps)
    assert run.tstar.reward == core.solve(sc, w_star).reward


def test_simulate_takes_any_person_and_needs_one():
    sc = core.synthetic(6, robots=1, seed=2)
    w_star = core.person(sc, "focused", seed=1)
    run = core.simulate(sc, user=core.DeterministicUser(w_star), answers=2, method="max-regret")
    assert run.state.method == "max-regret" and len(run.steps) <= 2
    with pytest.raises(ValueError, match="w_star"):
        core.simulate(sc)


def test_a_simulated_person_who_marks_regions_hands_the_marks_to_the_learner():
    scenario = core.gbr17()
    w_star = core.person(scenario, "focused", seed=2)
    run = core.simulate(scenario, w_star, answers=2, seed=0, marks=[(3, "matters"), (11, "not-of-interest")])
    assert list(run.state.marks.items()) == [(3, "matters"), (11, "not-of-interest")]
    assert all(list(s.state.marks) == [3, 11] for s in run.steps)
