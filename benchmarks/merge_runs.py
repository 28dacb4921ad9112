"""Merge two `tourpref experiment` runs of the same trials: the methods of NEW replace those of BASE.

When one learner changes, its rows can be re-run alone (`--methods default`, same `--seed` and scenario) instead
of re-running every method. This checks that both runs hold the same trials (every (user type, trial) pair with
the identical T* reward, so the same users and the same T*), then writes `results.csv`, `table.md` and
`reward_ratio.png` of the merged rows to `--out`.

    .venv/bin/python -m benchmarks.merge_runs /tmp/runs/syn_f2 /tmp/runs3/syn_f2 --out /tmp/runs3/syn_f2_merged
"""

from __future__ import annotations

import argparse
from pathlib import Path
from core.experiments.report import markdown_table, plot, read_csv, summarise, write_csv


def read_rows(run: Path) -> list[dict]:
    try:
        return read_csv(run / "results.csv")
    except (OSError, ValueError) as exc:
        raise SystemExit(f"merge_runs: {exc}") from None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--title", default="merged run")
    args = ap.parse_args()
    base, new = read_rows(args.base), read_rows(args.new)
    tstar = lambda rows: {(r["user_type"], r["trial"]): r["tstar_reward"] for r in rows}  # noqa: E731
    if tstar(base) != tstar(new):
        raise SystemExit("merge_runs: the two runs do not hold the same trials (user types, trials or T* differ)")
    replaced = sorted({r["method"] for r in new})
    rows = [r for r in base if r["method"] not in replaced] + new
    base_methods = list(dict.fromkeys(r["method"] for r in base))
    methods = base_methods + [m for m in replaced if m not in base_methods]
    answers = max(r["answers"] for r in rows)
    summary = summarise([{"rows": rows, "query_times": {}, "calibration": (0, 0)}], methods, answers)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv([{"rows": rows}], args.out / "results.csv")
    (args.out / "table.md").write_text(markdown_table(summary))
    plot(summary, args.out / "reward_ratio.png", args.title)
    print(markdown_table(summary))
    print(f"{len(tstar(base))} trials; methods {replaced} from {args.new}, the rest from {args.base}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
