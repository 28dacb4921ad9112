"""Summaries of experiment runs: the reward ratio per method and answer count with 95% intervals, the share
of the initial shortfall closed, how often a method's tours beat T*, the calibration figure and query times;
the docs table, the terminal table, the Figure 3 style plot and ``results.csv``."""

from __future__ import annotations

import csv
import math
import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import learning
from ..learning.baselines import BASELINES


def summarise(results: Sequence[dict[str, Any]], methods: Sequence[str], answers: int) -> dict[str, Any]:
    from scipy import stats

    rows = [r for res in results for r in res["rows"]]
    table: dict[str, Any] = {}
    for m in methods:
        per_k = []
        for k in range(answers + 1):
            vals = np.array([r["ratio"] for r in rows if r["method"] == m and r["answers"] == k])
            n = len(vals)
            mean = float(vals.mean()) if n else float("nan")
            half = float(stats.t.ppf(0.975, n - 1) * vals.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
            per_k.append(
                {
                    "answers": k,
                    "n": n,
                    "mean": mean,
                    "ci95": [mean - half, mean + half],
                    "beat_tstar": float((vals > 1 + 1e-9).mean()) if n else float("nan"),
                    # marks made by then (a mark is one interaction, like an answer)
                    "marks": float(np.mean([r.get("marks", 0) for r in rows if r["method"] == m and r["answers"] == k]))
                    if n
                    else 0.0,
                }
            )
        table[m] = per_k
    r0 = (
        np.mean([r["ratio"] for r in rows if r["answers"] == 0 and r["method"] in learning.GENERATORS])
        if any(r["method"] in learning.GENERATORS for r in rows)
        else float("nan")
    )
    closed = {}
    for m in methods:
        closed[m] = {
            str(k): (table[m][k]["mean"] - r0) / (1 - r0) if r0 < 1 else float("nan")
            for k in sorted({k for k in (2, 5, 10, 20) if k <= answers} | {answers})
            if k > 0
        }
    qt = {}
    for m in methods:
        t = [x for res in results for x in res["query_times"].get(m, [])]
        if t:
            qt[m] = {"median_s": float(np.median(t)), "mean_s": float(np.mean(t)), "n": len(t)}
    agree = sum(res["calibration"][0] for res in results)
    total = sum(res["calibration"][1] for res in results)
    conv = {
        m: float(np.mean([r["converged"] for r in rows if r["method"] == m and r["answers"] == answers]))
        for m in methods
        if m in learning.GENERATORS
    }
    repeats: dict[str, list[int]] = {}
    coverage: dict[str, list[int]] = {}
    for res in results:
        for m, (n_rep, n_q) in res.get("repeats", {}).items():
            acc = repeats.setdefault(m, [0, 0])
            acc[0] += n_rep
            acc[1] += n_q
        for k, counts in res.get("coverage", {}).items():
            acc = coverage.setdefault(k, [0, 0, 0, 0])
            for i, x in enumerate(counts):
                acc[i] += x
    return {
        "methods": table,
        "repeated_trades": {m: {"repeats": a, "questions": b} for m, (a, b) in repeats.items()},
        "coverage90": {
            k: {
                "held": a,
                "regions": b,
                "share": a / b if b else float("nan"),
                "valued_held": c,
                "valued": d,
                "valued_share": c / d if d else float("nan"),
            }
            for k, (a, b, c, d) in coverage.items()
        },
        "initial_ratio": float(r0),
        "shortfall_closed": closed,
        "beat_tstar_any_answer": {
            m: float(np.mean([r["ratio"] > 1 + 1e-9 for r in rows if r["method"] == m])) for m in methods
        },
        "converged_by_end": conv,
        "calibration": {"agree": agree, "queries": total, "share": agree / total if total else float("nan")},
        "query_time": qt,
    }


LABELS = {
    "default": "Default (this project)",
    "max-regret": "Max Regret (paper)",
    "max-regret-deterministic": "Max Regret, deterministic",
    "information-gain": "Information Gain",
    "random-posterior": "Random Posterior",
    "random-uniform": "Random Uniform",
    "decay": "Decay",
    "ranking-decay": "Ranking+Decay",
    "reward": "Reward",
    "reward-decay": "Reward+Decay",
}


def plot(summary: dict[str, Any], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for m, per_k in summary["methods"].items():
        ks = np.array([p["answers"] for p in per_k])
        mean = np.array([p["mean"] for p in per_k])
        lo = np.array([p["ci95"][0] for p in per_k])
        hi = np.array([p["ci95"][1] for p in per_k])
        if m in BASELINES:
            ax.axhline(mean[0], ls="--", lw=1.1, label=LABELS.get(m, m), color=_colour(m))
        else:
            ax.plot(ks, mean, lw=1.8, label=LABELS.get(m, m), color=_colour(m))
            ax.fill_between(ks, lo, hi, alpha=0.15, color=_colour(m))
    ax.set_xlabel("answers")
    ax.set_ylabel("reward ratio R(T_curr, w*) / R(T*, w*)")
    ax.set_title(textwrap.fill(title, 80), fontsize=9)  # the synthetic runs' title is wider than the axes
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _colour(m: str) -> str:
    palette = {
        "default": "C3",
        "max-regret": "C0",
        "information-gain": "C2",
        "random-posterior": "C4",
        "random-uniform": "C1",
        "decay": "C5",
        "ranking-decay": "C6",
        "reward": "C7",
        "reward-decay": "k",
        "max-regret-deterministic": "C8",
    }
    return palette.get(m, "C9")


CSV_COLUMNS = ("method", "user_type", "trial", "answers", "ratio", "reward", "tstar_reward", "converged", "marks")
#: Columns a results.csv of an older version may lack, and their value then.
OPTIONAL_COLUMNS = {"marks": "0"}


def write_csv(results: Iterable[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        wr.writeheader()
        for res in results:
            for r in res["rows"]:
                wr.writerow(r)


def read_csv(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``results.csv`` written by :func:`write_csv`, typed as they were written."""
    with Path(path).open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = set(CSV_COLUMNS) - set(reader.fieldnames or ()) - set(OPTIONAL_COLUMNS)
        if missing:
            raise ValueError(f"{path}: not a results.csv, missing columns {sorted(missing)}")
        rows = []
        for line, r in enumerate(reader, start=2):
            try:
                r = {**OPTIONAL_COLUMNS, **r}
                rows.append(
                    dict(
                        r,
                        marks=int(r["marks"]),
                        trial=int(r["trial"]),
                        answers=int(r["answers"]),
                        ratio=float(r["ratio"]),
                        reward=float(r["reward"]),
                        tstar_reward=float(r["tstar_reward"]),
                        converged=r["converged"] == "True",
                    )
                )
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}, line {line}: not a results.csv row ({exc})") from None
    return rows


def markdown_table(summary: dict[str, Any]) -> str:
    """The docs table: mean +- 95% half-interval per method at k = 0, 2, 5, 10, 20 answers, the share of the
    initial shortfall closed after 5 and 20 and how often a method's tours beat T* after the last answer."""
    answers = max(p["answers"] for per_k in summary["methods"].values() for p in per_k)
    ks = [k for k in (0, 2, 5, 10, 20) if k < answers] + [answers]
    lines = [
        "| method | " + " | ".join(f"k={k}" for k in ks) + f" | closed@5 | closed@{ks[-1]} | beat T* (k={ks[-1]}) |",
        "|---" * (len(ks) + 4) + "|",
    ]
    for m, per_k in summary["methods"].items():
        fixed = m in BASELINES
        cells = [f"{p['mean']:.3f} ± {(p['ci95'][1] - p['ci95'][0]) / 2:.3f}" for p in (per_k[k] for k in ks)]
        if fixed:
            cells = cells[:1] + ["″"] * (len(cells) - 1)
        closed = summary["shortfall_closed"][m]
        c5, cl = closed.get("5", float("nan")), closed.get(str(ks[-1]), float("nan"))
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {c5:.2f} | {cl:.2f} | {per_k[ks[-1]]['beat_tstar']:.2f} |")
    return "\n".join(lines)


def format_table(summary: dict[str, Any], answers: int) -> str:
    """The table the command prints: the columns of :func:`markdown_table`, as plain text."""
    ks = [k for k in (0, 2, 5, 10, 20) if k < answers] + [answers]
    last = f"closed@{answers}"
    head = f"{'method':22s}" + "".join(f"  k={k:<12d}" for k in ks) + f"  closed@5  {last:>8s}"
    lines = [head]
    for m, per_k in summary["methods"].items():
        cells = "".join(f"  {per_k[k]['mean']:.3f}±{(per_k[k]['ci95'][1] - per_k[k]['ci95'][0]) / 2:.3f}  " for k in ks)
        c = summary["shortfall_closed"][m]
        lines.append(f"{m:22s}{cells}  {c.get('5', float('nan')):8.2f}  {c.get(str(answers), float('nan')):8.2f}")
    rep = summary.get("repeated_trades", {})
    if rep:
        lines.append(
            "questions repeating an earlier trade: "
            + ", ".join(f"{m} {r['repeats']}/{r['questions']}" for m, r in rep.items() if r["questions"])
        )
    cov = summary.get("coverage90", {})
    if cov:
        lines.append(
            "90% intervals of the region shares holding the true share (default): "
            + ", ".join(
                f"k={k} {c['share']:.3f} ({c['held']}/{c['regions']}; valued regions {c['valued_share']:.3f})"
                for k, c in sorted(cov.items(), key=lambda x: int(x[0]))
            )
        )
    marks = [p["marks"] for per_k in summary["methods"].values() for p in per_k[-1:] if p["marks"]]
    if marks:
        lines.append(f"marks per person by the last answer: {max(marks):.2f} (each one interaction, like an answer)")
    return "\n".join(lines)
