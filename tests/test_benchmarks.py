"""Every research script in ``benchmarks/`` runs end to end on a tiny instance, as ``python -m benchmarks.NAME``.

These are smoke tests: they fail when a script no longer starts, parses its flags or finishes, not when its
figures change (the figures are in docs/). Each runs in a fresh interpreter, as a reader of the docs would.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import COMMANDS
from core.cli import main as tourpref

ROOT = Path(__file__).resolve().parents[1]
#: The research scripts (``python -m benchmarks.NAME``); modules starting with ``_`` are what they share, and
#: the modules of ``tourpref bench`` (``benchmarks.COMMANDS``) are tested in tests/bench/ and tests/reliability/.
SCRIPTS = {p.stem for p in (ROOT / "benchmarks").glob("*.py") if not p.stem.startswith("_")} - COMMANDS


def run(module: str, *args: str, timeout: float = 240) -> str:
    """Run ``python -m benchmarks.<module> args`` from the project root; its stdout, after asserting that it
    exited with code 0 and without a traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", f"benchmarks.{module}", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, (
        f"benchmarks.{module} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    )
    return proc.stdout


def test_benchmark_scripts_all_have_a_smoke_test():
    """A new script in benchmarks/ needs a test here (each test below names its module)."""
    tested = {
        "acceptance",
        "answer_information",
        "drops",
        "estimates",
        "sampler",
        "query_tree_bound",
        "population_learner",
        "contract",  # its smoke test is the contract test itself: tests/contract/test_contract.py runs the script
        "top_exact_small",
        "top_budgets",
    }
    assert tested == SCRIPTS


def test_every_script_is_behind_a_doc_figure_and_every_cited_script_exists():
    """benchmarks/ keeps only what a figure of the docs comes from; a doc cites only scripts that exist."""
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    cited = {m for d in docs for m in re.findall(r"-m benchmarks\.(\w+)", d.read_text())}
    assert cited == SCRIPTS


@pytest.mark.slow
def test_acceptance():
    out = run("acceptance", "--synthetic", "5", "--trials", "1", "--answers", "1", "--workers", "1")
    assert "P(acc)" in out


@pytest.mark.slow
def test_answer_information():
    out = run("answer_information", "--synthetic", "5", "--trials", "1", "--answers", "2", "--library", "5")
    assert "bits@2" in out and "to name" in out


@pytest.mark.slow
def test_query_tree_bound():
    out = run("query_tree_bound", "--synthetic", "5", "--users", "1", "--workers", "1")
    assert "best set" in out


@pytest.mark.slow
def test_population_learner():
    out = run("population_learner", "--trials", "1", "--answers", "2", "--population", "3", "--tstar-seeds", "1")
    assert "population learner" in out and "| 2 |" in out


@pytest.mark.slow
def test_estimates():
    out = run("estimates", "--synthetic", "5", "--trials", "1", "--answers", "2", "--workers", "1")
    assert out.startswith("8 users") and "posterior mean" in out


def test_sampler():
    out = run("sampler", "--dim", "6", "--draws", "50", "--calls", "2")
    assert "lag-1 autocorrelation" in out and "us per draw" in out


@pytest.mark.slow
def test_drops(tmp_path):
    assert (
        tourpref(
            [
                "experiment",
                "--synthetic",
                "5",
                "--robots",
                "2",
                "--user-types",
                "s0.5-uniform",
                "--trials",
                "2",
                "--answers",
                "2",
                "--methods",
                "default,random-uniform",
                "--solver",
                "greedy",
                "--tstar-solver",
                "local",
                "--quiet",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = run("drops", str(tmp_path), "--methods", "default,random-uniform", "--at", "1,2")
    assert "random-uniform" in out


@pytest.fixture
def chao(tmp_path):
    """A Chao-format set of one budget letter: T = 10, so three vehicles get 10/3, printed as 3.3. The vertex at
    distance 1.66 from the depot needs 3.32 there and back: out of reach with 3.3, within reach with 10/3."""
    vertices = "0 0 0\n1.66 0 10\n0.5 0 5\n0 0.5 5\n0 0 0\n"
    (tmp_path / "p9.2.a.txt").write_text(f"n 5\nm 2\ntmax 5.0\n{vertices}")
    (tmp_path / "p9.3.a.txt").write_text(f"n 5\nm 3\ntmax 3.3\n{vertices}")
    (tmp_path / "bks.txt").write_text("p9.2.a.txt 20\np9.3.a.txt 20\n")
    return tmp_path


def test_top_exact_small(chao):
    out = run("top_exact_small", str(chao / "p9.3.a.txt"), "--reference", str(chao / "bks.txt"))
    assert "2 of 3 vertices reachable" in out and "exact optimum 10 (reference 20.0)" in out


def test_top_budgets(chao):
    out = run("top_budgets", str(chao), "--reference", str(chao / "bks.txt"), "--cpu-time-limit", "0.05")
    row = next(line for line in out.splitlines() if line.startswith("p9.3.a.txt")).split()
    assert row[1:] == ["3.3", "3.3333", "20", "10", "20", "closes"]
    assert "1 files with a truncated budget" in out
