"""``tourpref bench top``: the TOP benchmark on a generated instance set, its JSON, and errors for bad input."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from core.io import top

HAS_VROOM = importlib.util.find_spec("vroom") is not None


def make_set(root: Path) -> tuple[Path, Path]:
    """Two sets of tiny Chao-style instances (distinct start and end) and a reference file."""
    rng = np.random.default_rng(0)
    refs = []
    for s, letters in ((8, "abcd"), (9, "ab")):
        d = root / f"Set{s}"
        d.mkdir(parents=True)
        for m in (2, 3):
            for i, letter in enumerate(letters):
                n = 8
                xy = np.round(rng.uniform(0, 10, (n, 2)), 2)
                sc = np.r_[0, rng.integers(1, 20, n - 2), 0]
                tmax = 8.0 + 3 * i
                lines = [f"n {n}", f"m {m}", f"tmax {tmax}"] + [
                    f"{x} {y} {v}" for (x, y), v in zip(xy, sc, strict=True)
                ]
                (d / f"p{s}.{m}.{letter}.txt").write_text("\n".join(lines) + "\n")
                refs.append(f"p{s}.{m}.{letter}.txt {int(sc.sum()) if i else 0}")
    (root / "TOP_format.txt").write_text("not an instance\n")
    ref = root / "ref.txt"
    ref.write_text("\n".join(refs[:-1]) + "\n")  # the last instance has no reference
    return root, ref


@pytest.mark.slow
def test_bench_top_on_a_generated_set(tmp_path, capsys):
    root, ref = make_set(tmp_path / "chao")
    out = tmp_path / "out.json"
    solvers = "greedy,local,exact" + (",vroom" if HAS_VROOM else "")
    rc = main(
        [
            "bench",
            "top",
            str(root),
            "--reference",
            str(ref),
            "--solver",
            solvers,
            "--json",
            str(out),
            "--time-limit",
            "5",
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    names = [r["instance"] for r in data["instances"]]
    assert len(names) == 12 and "TOP_format.txt" not in names
    reference = top.read_reference(ref)
    for row in data["instances"]:
        scen, w = top.load(root / f"Set{row['set']}" / row["instance"])
        assert row["reference"] == reference.get(row["instance"])
        for solver, res in row["results"].items():
            assert res["feasible"], (solver, res.get("error"))
            visited = set()
            for route, length in zip(res["routes"], res["lengths"], strict=True):
                if not route:
                    continue
                assert route[0] == 0 and route[-1] == scen.n_points + 1  # file order, start and end included
                pts = np.vstack([scen.starts[0], scen.points, scen.ends[0]])[route]
                assert np.hypot(*np.diff(pts, axis=0).T).sum() == pytest.approx(length)
                assert length <= scen.budgets[0] * (1 + 1e-9)
                visited |= set(route[1:-1])
            assert res["score"] == sum(w[v - 1] for v in visited)
            if row["reference"]:
                assert res["gap"] == pytest.approx((row["reference"] - res["score"]) / row["reference"])
            else:
                assert res["gap"] is None
        # the exact MILP is optimal: no heuristic scores more
        best = row["results"]["exact"]["score"]
        assert all(r["score"] <= best + 1e-9 for r in row["results"].values())
    summ = data["summary"]["greedy"]
    gaps = [r["results"]["greedy"]["gap"] for r in data["instances"] if r["results"]["greedy"]["gap"] is not None]
    assert summ["with_reference"] == len(gaps) and summ["mean_gap"] == pytest.approx(np.mean(gaps))
    printed = capsys.readouterr().out
    assert "| greedy |" in printed and "p8.2.a.txt" in printed


def test_bench_top_every_and_sets(tmp_path):
    root, ref = make_set(tmp_path / "chao")
    out = tmp_path / "o.json"
    assert (
        main(
            [
                "bench",
                "top",
                str(root),
                "--reference",
                str(ref),
                "--solver",
                "greedy",
                "--every",
                "3",
                "--sets",
                "8",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    names = [r["instance"] for r in json.loads(out.read_text())["instances"]]
    # set 8 sorted by (vehicles, letter): p8.2.a .. p8.2.d, p8.3.a .. p8.3.d; every third from the first
    assert names == ["p8.2.a.txt", "p8.2.d.txt", "p8.3.c.txt"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--solver", "nope"], "unknown solver 'nope'"),
        (["--reference", "MISSING"], "no such reference file"),
        (["--sets", "99"], "no Chao instance files"),
        (["--json", "NODIR/out.json"], "the folder for --json does not exist"),
    ],
)
def test_bench_top_bad_input_exits_2_with_a_message(tmp_path, capsys, extra, message):
    root, ref = make_set(tmp_path / "chao")
    flag, value = extra
    args = {
        "--reference": str(ref),
        "--json": str(tmp_path / "o.json"),
        flag: str(tmp_path / value) if value in ("MISSING", "NODIR/out.json") else value,
    }
    argv = ["bench", "top", str(root)] + [x for kv in args.items() for x in kv]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


def test_bench_top_missing_dir(tmp_path, capsys):
    ref = tmp_path / "r.txt"
    ref.write_text("p1.2.a.txt 1\n")
    assert (
        main(["bench", "top", str(tmp_path / "none"), "--reference", str(ref), "--json", str(tmp_path / "o.json")]) == 2
    )
    assert "no such directory" in capsys.readouterr().err


@pytest.mark.parametrize(
    "flags", [["--every", "0"], ["--sets", "4,x"], ["--time-limit", "-1"], ["--time-limit", "soon"]]
)
def test_bench_top_bad_flags_are_usage_errors(tmp_path, capsys, flags):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "top", str(tmp_path), "--reference", "r", "--json", "o", *flags])
    assert exc.value.code == 2
    assert flags[0] in capsys.readouterr().err
