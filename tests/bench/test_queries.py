"""``tourpref bench queries``: a line per method, unknown methods named."""

from __future__ import annotations

from app.cli import main


def test_bench_queries_prints_a_line_per_method(capsys):
    assert (
        main(["bench", "queries", "--methods", "random-uniform,max-regret", "--sessions", "1", "--answers", "2"]) == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert "median ms" in lines[1]
    assert lines[2].split()[:2] == ["random-uniform", "2"] and lines[3].split()[:2] == ["max-regret", "2"]


def test_bench_queries_unknown_method_exits_2(capsys):
    assert main(["bench", "queries", "--methods", "nope"]) == 2
    assert "unknown query method 'nope'" in capsys.readouterr().err
