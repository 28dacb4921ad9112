"""Summaries of experiment runs: ``results.csv`` read back typed, bad files named."""

import pytest

from core.experiments.report import read_csv

from .conftest import result_rows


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
