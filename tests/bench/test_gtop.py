"""``tourpref bench gtop`` and ``bench exact``: a line per solver, missing data named."""

from __future__ import annotations

from app.cli import main


def test_bench_gtop_missing_data_exits_2(tmp_path, capsys):
    assert main(["bench", "gtop", "--data", str(tmp_path / "none.geojson"), "--runs", "1"]) == 2
    assert "17-zone GBR file is not there" in capsys.readouterr().err


def test_bench_gtop_prints_a_line_per_solver(capsys):
    assert main(["bench", "gtop", "--runs", "2", "--solver", "greedy,local"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].startswith("greedy") and lines[3].startswith("local")


def test_bench_exact_reports_closeness(capsys):
    assert main(["bench", "exact", "--instances", "2", "--points", "5", "--solver", "greedy,local"]) == 0
    out = capsys.readouterr().out
    assert "exact MILP median" in out and out.splitlines()[-1].startswith("local")
