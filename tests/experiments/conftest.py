"""A small experiment run shared by the experiment tests."""

import csv

import pytest

from core.cli import main

FAST = [
    "--synthetic",
    "5",
    "--robots",
    "2",
    "--user-types",
    "s0.5-uniform,s10-linear",
    "--trials",
    "2",
    "--answers",
    "3",
    "--methods",
    "default,random-uniform,max-regret,decay,reward-decay",
    "--solver",
    "greedy",
    "--tstar-solver",
    "local",
    "--seed",
    "7",
    "--quiet",
]


def result_rows(path):
    with open(path / "results.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="package")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    assert main(["experiment", *FAST, "--out", str(out)]) == 0
    return out
