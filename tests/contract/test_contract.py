"""The OpenAPI document is the contract: schemathesis (every check, the stateful phase included) against a real
uvicorn server finds no failure, no server error, and reaches every operation with a 2xx.

The run is the research script's own, ``python -m benchmarks.contract`` as a reader of docs/reliability.md
runs it (its server, its report, its verdict), so this is also that script's smoke test. The budget here is
short so the suite stays quick; the long run's figures are the ones docs/reliability.md reports.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from benchmarks.contract import ROOT, SCHEMATHESIS
from tests.conftest import require_tool

#: Seconds of generated cases; long enough for every phase to run and the stateful phase to walk the links.
#: schemathesis splits the budget: coverage leaves two thirds to fuzzing and stateful, fuzzing half of what is
#: left to stateful. Measured here: at 30 s every phase ran (stateful 69 scenarios, 23 links walked) and every
#: operation got a 2xx in 1579 cases; at 40 s with two busy processes beside it (load 6), 428 cases, every
#: operation reached, the answer and undo routes through the stateful phase's links; with the marks' operations
#: added, 40 s at load 7 left the admin's publishing unreached (no 2xx), so 60.
BUDGET_S = 60


@pytest.mark.slow
def test_schemathesis_finds_nothing() -> None:
    require_tool(SCHEMATHESIS.exists(), "schemathesis is not installed (the test extra)")
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks.contract", "--max-time", str(BUDGET_S), "--seed", "1", "--show"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=BUDGET_S + 600,
    )
    out = proc.stdout
    summary = out[-8000:] + proc.stderr[-2000:]
    head = re.search(r"^schemathesis: (\d+) cases in \d+ s, (\d+) failures, (\d+) errors, exit code (\d+)$", out, re.M)
    assert head is not None, summary
    cases, failures, errors, code = (int(x) for x in head.groups())
    assert cases >= 200, summary
    assert failures == 0 and errors == 0 and code == 0, summary
    rows = re.findall(r"^(?:GET|POST|PUT|PATCH|DELETE) /\S+\s+\d+\s+\d+\s+\d+\s+(\d+)$", out, re.M)
    assert len(rows) >= 9 and all(int(five) == 0 for five in rows), summary  # no server error on any operation
    reached = re.search(r"^operations reached \(a 2xx\): (\d+) of (\d+)$", out, re.M)
    assert reached is not None and reached.group(1) == reached.group(2), summary  # every operation
    assert out.rstrip().endswith("contract: OK") and proc.returncode == 0, summary
