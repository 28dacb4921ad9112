"""``tourpref bench water``: a line per map, no leg over land by water, and question times by air and water."""

from __future__ import annotations

import re

from app.cli import main


def test_bench_water_prints_the_build_and_no_leg_over_land_by_water(capsys):
    assert main(["bench", "water", "--sizes", "17", "--repeat", "1", "--sessions", "2", "--answers", "2"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.split()[:1] == ["17"])
    # 16 of 66 legs of this plan cross land by air (the straight lines); by water none does.
    air, water = re.search(r"(\d+) of (\d+), \d+ km\s+(\d+) of (\d+)", row).group(1, 3)
    assert int(air) > 0 and int(water) == 0
    assert re.search(r"median question [\d.]+ ms by air, [\d.]+ ms by water", out)


def test_bench_water_refuses_a_bad_size(capsys):
    assert main(["bench", "water", "--sizes", "seventeen"]) == 2
    assert "--sizes" in capsys.readouterr().err
