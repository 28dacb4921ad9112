"""``tourpref bench scale``: a row per map, every timing written, bad flags and missing data named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import main
from core import planning


def test_bench_scale_prints_a_row_per_map_and_writes_every_timing(tmp_path, capsys):
    """On the built-in demo file (so without the shared data): nearest regions to Townsville, two sizes, two
    fleets; one table row each, and the JSON holds every solve, question and library time."""
    from importlib import resources

    demo = Path(str(resources.files("core").joinpath("data", "demo_cairns.geojson")))
    out = tmp_path / "scale.json"
    rc = main(
        [
            "bench",
            "scale",
            "--data",
            str(demo),
            "--sizes",
            "3,5",
            "--robots",
            "1,2",
            "--budgets-km",
            "900",
            "--solves",
            "2",
            "--users",
            "1",
            "--questions",
            "2",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert len(rows) == 4
    data = json.loads(out.read_text())
    assert [(r["regions"], r["robots"]) for r in data["rows"]] == [(3, 1), (3, 2), (5, 1), (5, 2)]
    for r in data["rows"]:
        assert all(len(v) == 2 for v in r["solve_s"].values()) and set(r["solve_s"]) == {"greedy", "local", "ILS-30"}
        assert set(r["question_s"]) == {"default", "max-regret"} and all(
            1 <= len(v) <= 2 for v in r["question_s"].values()
        )
        assert set(r["library_s"]) == {"1", str(planning.CORES)} and all(t > 0 for t in r["library_s"].values())


@pytest.mark.parametrize(
    "flags",
    [["--sizes", "0"], ["--sizes", "a,b"], ["--budgets-km", "-5"], ["--solves", "0"], ["--plan-threads", "0"]],
)
def test_bench_scale_bad_flags_are_usage_errors(capsys, flags):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "scale", *flags])
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


def test_bench_scale_missing_data_or_method_exits_2(tmp_path, capsys):
    assert main(["bench", "scale", "--data", str(tmp_path / "nope.geojson")]) == 2
    assert "Green Zones file is not there" in capsys.readouterr().err
    assert main(["bench", "scale", "--methods", "nope"]) == 2
    assert "unknown query method" in capsys.readouterr().err
