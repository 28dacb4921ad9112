"""The OpenAPI document is the contract: schemathesis (every check, the stateful phase included) against a real
uvicorn server finds no failure, no server error, and reaches every operation with a 2xx.

The budget here is short so the suite stays quick; ``python -m benchmarks.contract`` is the long run whose
figures docs/reliability.md reports.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.contract import CONTRACT_SERVER_ENV, SCHEMATHESIS, run_contract
from tests.conftest import require_tool
from tools.local_server import Server

#: Seconds of generated cases; long enough for every phase to run and the stateful phase to walk the links.
BUDGET_S = 60


@pytest.mark.slow
def test_schemathesis_finds_nothing(tmp_path: Path) -> None:
    require_tool(SCHEMATHESIS.exists(), "schemathesis is not installed (the test extra)")
    srv = Server(tmp_path, CONTRACT_SERVER_ENV).start(timeout=300)
    try:
        report = run_contract(srv.url, CONTRACT_SERVER_ENV["TOURPREF_ADMIN_TOKEN"], max_time=BUDGET_S, workers=1)
    finally:
        srv.stop()
    summary = "\n".join(report.lines()) + "\n" + report.output[-6000:]
    assert report.cases >= 200, summary
    assert report.failures == 0 and report.errors == 0 and report.returncode == 0, summary
    assert report.server_errors == 0, summary
    assert len(report.operations) >= 9 and not report.unreached, summary
