"""``tourpref experiment merge``: two experiment runs of the same trials as one, NEW's methods replacing BASE's.

Part of the paper's Section V experiments tooling. When one learner changes, its rows can be re-run alone
(``--methods default``, the same ``--seed`` and scenario) instead of re-running every method; merging puts
them next to the other methods of the earlier run. Two runs hold the same trials when every (user type,
trial) pair has the identical ``T*`` reward: the same users and the same ``T*``, so ratios are comparable
row for row. The merged ``results.csv``, ``table.md`` and ``reward_ratio.png`` are written to ``--out``.

With ``--label TEXT`` nothing is replaced: NEW's methods are added as ``METHOD TEXT`` beside BASE's, and each
one's paired difference from BASE's method of the same name (trial by trial, the same users) is printed with
its 95% Student-t interval: the comparison of two variants of a learner that the users' spread does not blur.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from . import report


def merge_rows(
    base: list[dict[str, Any]], new: list[dict[str, Any]], label: str | None = None
) -> tuple[list[dict[str, Any]], list[str]]:
    """The rows of ``base`` whose method ``new`` does not hold, then ``new``'s rows (their methods renamed
    ``METHOD label`` with a ``label``); and the methods in order (``base``'s first). Raises ``ValueError`` when
    the runs do not hold the same trials."""
    if label:
        new = [dict(r, method=f"{r['method']} {label}") for r in new]

    def tstar(rows: list[dict[str, Any]]) -> dict[tuple[str, int], float]:
        return {(r["user_type"], r["trial"]): r["tstar_reward"] for r in rows}

    if tstar(base) != tstar(new):
        raise ValueError("the two runs do not hold the same trials (user types, trials or T* differ)")
    replaced = list(dict.fromkeys(r["method"] for r in new))
    rows = [r for r in base if r["method"] not in replaced] + new
    base_methods = list(dict.fromkeys(r["method"] for r in base))
    return rows, base_methods + [m for m in replaced if m not in base_methods]


def add_parser(experiment_parser: argparse.ArgumentParser) -> None:
    """Add the ``merge`` subcommand under the ``experiment`` parser."""
    sub = experiment_parser.add_subparsers(dest="experiment_command", metavar="{merge}")
    p = sub.add_parser(
        "merge",
        help="merge two runs of the same trials (NEW's methods replace BASE's)",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("base", type=Path, metavar="BASE", help="an experiment --out folder")
    p.add_argument("new", type=Path, metavar="NEW", help="an experiment --out folder with the same trials")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory (created)")
    p.add_argument("--title", default="merged run", help="title of the plot")
    p.add_argument(
        "--label",
        metavar="TEXT",
        help="replace nothing: add NEW's methods as 'METHOD TEXT' and print their paired differences from BASE's",
    )
    p.set_defaults(func=main, _parser=p)


def main(args: argparse.Namespace) -> int:
    parser: argparse.ArgumentParser = args._parser
    runs = []
    for run in (args.base, args.new):
        try:
            runs.append(report.read_csv(run / "results.csv"))
        except (OSError, ValueError) as exc:
            parser.error(f"{run}: not an experiment output folder ({exc})")
    try:
        rows, methods = merge_rows(runs[0], runs[1], label=args.label)
    except ValueError as exc:
        parser.error(str(exc))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"--out: cannot create {out}: {exc}")
    answers = max(r["answers"] for r in rows)
    summary = report.summarise([{"rows": rows, "query_times": {}, "calibration": (0, 0)}], methods, answers)
    report.write_csv([{"rows": rows}], out / "results.csv")
    (out / "table.md").write_text(report.markdown_table(summary) + "\n")
    report.plot(summary, out / "reward_ratio.png", args.title)
    print(report.markdown_table(summary))
    replaced = list(dict.fromkeys(r["method"] for r in runs[1]))
    if args.label:
        for m in replaced:
            if m in methods:
                print(paired_line(rows, f"{m} {args.label}", m, answers))
    print(
        f"{len({(r['user_type'], r['trial']) for r in rows})} trials; methods {', '.join(replaced)} from "
        f"{args.new}, the rest from {args.base}; wrote {out}"
    )
    return 0


def paired_differences(rows: list[dict[str, Any]], a: str, b: str, k: int) -> tuple[float, float, int]:
    """Mean of method ``a``'s ratio minus method ``b``'s over the trials both hold after ``k`` answers, the 95%
    Student-t half-interval of that mean and the number of trials."""
    import math

    import numpy as np
    from scipy import stats

    def at(m: str) -> dict[tuple[str, int], float]:
        return {(r["user_type"], r["trial"]): r["ratio"] for r in rows if r["method"] == m and r["answers"] == k}

    ra, rb = at(a), at(b)
    d = np.array([ra[t] - rb[t] for t in ra if t in rb])
    n = len(d)
    half = float(stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
    return (float(d.mean()) if n else float("nan")), half, n


def paired_line(rows: list[dict[str, Any]], a: str, b: str, answers: int) -> str:
    cells = []
    for k in (2, 5, 10, 20):
        if k <= answers:
            mean, half, n = paired_differences(rows, a, b, k)
            cells.append(f"k={k} {mean:+.4f} ± {half:.4f}")
    return f"paired {a} - {b} ({n} trials): " + ", ".join(cells)
