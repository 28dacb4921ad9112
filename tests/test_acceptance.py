"""benchmarks.acceptance: the per-answer bookkeeping of one user, on a small synthetic instance."""

import numpy as np
import pytest

from benchmarks.acceptance import COLUMNS, one_user
from core.experiments.trial import ScenarioSpec, TrialSpec
from core.users import USER_TYPES


@pytest.mark.parametrize("trial", [0, 1])
def test_one_user_records_what_each_answer_changed(trial):
    """T_curr moves only when the user takes the proposal, by exactly the proposal's true gain, and each answer
    starts from the T_curr the previous one left."""
    ss = ScenarioSpec(None, None, 5, 1, 2.0, 0)
    user_type = list(USER_TYPES)[trial]
    small = (("samples", "60"), ("moves", "5"))  # a small posterior: the bookkeeping, not the learning
    spec = TrialSpec(ss, user_type, trial, trial, 0, ("default",), 4, "local", "default", default_options=small)
    out = one_user(spec)
    assert set(out) == set(COLUMNS) and len({len(v) for v in out.values()}) == 1
    curr, dt = np.array(out["curr"]), np.array(out["dt"])
    before = curr - dt
    np.testing.assert_allclose(before[1:], curr[:-1], atol=1e-12)  # each answer starts where the last ended
    taken = np.array(out["taken"], dtype=bool)
    assert np.all(dt[~taken] == 0.0)
    np.testing.assert_allclose(dt[taken], np.array(out["g"])[taken], atol=1e-12)
    assert np.all(np.array(out["pacc"]) > 0) and np.all(np.array(out["pacc"]) < 1)
    assert np.all(np.isfinite(out["edt"]))
