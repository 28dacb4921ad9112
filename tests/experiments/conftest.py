"""A small experiment run shared by the experiment tests."""

import csv

import pytest

from core.cli import main

#: A tiny experiment: 5 synthetic regions, two user types of two trials, fast solvers.
SMALL = [
    *("--synthetic", "5", "--robots", "2", "--user-types", "s0.5-uniform,s10-linear", "--trials", "2"),
    *("--solver", "greedy", "--tstar-solver", "local", "--quiet"),
]
#: The run most experiment tests read: every kind of method, three answers.
FAST = [
    *SMALL,
    *("--answers", "3", "--methods", "default,random-uniform,max-regret,decay,reward-decay", "--seed", "7"),
]


def result_rows(path):
    with open(path / "results.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="package")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    assert main(["experiment", *FAST, "--out", str(out)]) == 0
    return out
