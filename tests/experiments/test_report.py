"""Summaries of experiment runs: ``results.csv`` read back typed, bad files named."""

import json

import pytest

from core.experiments.report import format_table, read_csv

from .conftest import result_rows


@pytest.mark.slow
def test_results_csv_reads_back_typed_and_bad_files_name_the_problem(serial, tmp_path):
    rows = read_csv(serial / "results.csv")
    raw = result_rows(serial)
    assert len(rows) == len(raw) > 0
    for typed, text in zip(rows, raw, strict=True):
        assert typed["trial"] == int(text["trial"]) and typed["answers"] == int(text["answers"])
        assert typed["ratio"] == float(text["ratio"]) and typed["converged"] == (text["converged"] == "True")
    (tmp_path / "a.csv").write_text("method,ratio\ndefault,0.9\n")
    with pytest.raises(ValueError, match="missing columns"):
        read_csv(tmp_path / "a.csv")
    lines = (serial / "results.csv").read_text().splitlines()
    (tmp_path / "b.csv").write_text("\n".join([lines[0], lines[1].replace(lines[1].split(",")[4], "nan?")]) + "\n")
    with pytest.raises(ValueError, match="line 2"):
        read_csv(tmp_path / "b.csv")


def test_the_tables_report_the_shortfall_closed_after_the_last_answer(serial):
    """The share closed after the last answer is a number in both tables whatever the answer count (3 here),
    and it is the mean ratio's share of the initial shortfall."""
    summary = json.loads((serial / "summary.json").read_text())
    r0 = summary["initial_ratio"]
    for m, per_k in summary["methods"].items():
        mean = next(p["mean"] for p in per_k if p["answers"] == 3)
        assert summary["shortfall_closed"][m]["3"] == pytest.approx((mean - r0) / (1 - r0))
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in (serial / "table.md").read_text().splitlines()]
    col = rows[0].index("closed@3")
    assert [float(r[col]) for r in rows[2:]] == pytest.approx(
        [summary["shortfall_closed"][m]["3"] for m in summary["methods"]], abs=0.005
    )
    printed = [line.split() for line in format_table(summary, 3).splitlines()]
    assert printed[0][-1] == "closed@3"
    methods = printed[1 : 1 + len(summary["methods"])]  # the lines after them: repeats, coverage, marks
    assert [r[0] for r in methods] == list(summary["methods"])
    assert [float(r[-1]) for r in methods] == pytest.approx(
        [summary["shortfall_closed"][m]["3"] for m in summary["methods"]], abs=0.005
    )
