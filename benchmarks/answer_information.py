"""How much can the answers tell? The information each answer of an experiment's sessions carried.

Every question asks "T_curr or T_new?", and a Boltzmann person's answer carries at most one bit about their
weights, less when the learner can predict it or the two plans are near equal for most people it believes
possible. For every trial of the experiment the flags name (the same people, seeds and answers as
``tourpref experiment``), this replays the session with ``--trace``'s machinery and sums, per person, the
mutual information between each answer and the person's weights under the default learner's belief just
before it (:func:`core.learning.paper.mutual_information` over its posterior samples and their betas: by the
chain rule, what the answers tell a learner with that belief). Beside it, the most bits any of ``--library``
plans of the scenario's plan library (:mod:`core.learning.library`, plans for people of the learner's prior)
would have carried as ``T_new`` at each question: is the learner asking the informative questions there are?

People are grouped by how many regions they value. Naming which ``n`` of ``R`` regions carry a person's value
takes ``log2 C(R, n)`` bits (their shares and decays more), and the table sets the bits gathered beside that
count: a scale, not a requirement, since where the plans that serve most people visit the same regions a
learner needs to tell only how often.

    .venv/bin/python -m benchmarks.answer_information --user-types focused --trials 80 --answers 20 --seed 1 \\
        --regions ../shared/data/gbr/green_zones.geojson --depot 146.82,-19.26 --nearest 40 --robots 4 --workers 2
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict

import numpy as np

from core.arguments import nonneg_int, positive_int
from core.experiments.runner import add_trial_arguments, run, trial_setup, trial_spec
from core.experiments.trace import Trace, trace

#: The answer count reported besides the last (the last itself in a shorter run).
EARLY = 5


def _early(answers: int) -> int:
    return min(EARLY, answers)


def _trace(job: tuple, threads: int | None = None) -> Trace:
    spec, library_size = job
    return trace(spec, library_size, threads=threads)


def bits_gathered(t: Trace, k: int) -> tuple[float, float | None]:
    """The bits a traced session's first ``k`` answers carried, and the most that the plan library's best
    question at each of them would have (``None`` without a library)."""
    qs = [q for q in t.questions if q.k <= k and q.bits is not None]
    asked = float(sum(q.bits for q in qs))
    best = [q.best_bits for q in qs]
    return asked, (float(sum(best)) if qs and all(b is not None for b in best) else None)


def bits_by_answer(traces: list[Trace]) -> list[float]:
    """The mean bits of the k-th answer over the sessions that asked a k-th question, k = 1, 2, ..."""
    by_k: dict[int, list[float]] = defaultdict(list)
    for t in traces:
        for q in t.questions:
            if q.bits is not None:
                by_k[q.k].append(q.bits)
    return [float(np.mean(by_k[k])) for k in sorted(by_k)]


def ratio_after(t: Trace, k: int) -> float:
    """``T_curr``'s ratio after ``k`` answers (a converged session keeps its last)."""
    after = [q.after for q in t.questions if q.k <= k]
    return after[-1] if after else t.start


def summary_rows(traces: list[tuple[str, Trace]], answers: int) -> list[dict]:
    """One row per user kind and number of valued regions, and one per kind over all its people."""
    groups: dict[tuple[str, str], list[Trace]] = defaultdict(list)
    for kind, t in traces:
        n = int((t.value > 0).sum())
        groups[(kind, str(n))].append(t)
        groups[(kind, "all")].append(t)
    early, late = _early(answers), answers
    rows = []
    for (kind, n), ts in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] == "all", kv[0][1].zfill(4))):
        e = [bits_gathered(t, early) for t in ts]
        a = [bits_gathered(t, late) for t in ts]
        lib = [b for _, b in a]
        R = ts[0].n_regions
        rows.append(
            dict(
                kind=kind,
                valued=n,
                people=len(ts),
                ratio_early=float(np.mean([ratio_after(t, early) for t in ts])),
                ratio_late=float(np.mean([ratio_after(t, late) for t in ts])),
                bits_early=float(np.mean([x for x, _ in e])),
                bits_late=float(np.mean([x for x, _ in a])),
                library_late=float(np.mean(lib)) if all(b is not None for b in lib) else None,
                to_name=math.log2(math.comb(R, int(n))) if n != "all" and int(n) < R else None,
            )
        )
    return rows


def format_rows(rows: list[dict], answers: int) -> str:
    early = _early(answers)
    head = (
        f"{'kind':<14} {'valued':>6} {'people':>6} {'ratio@' + str(early):>8} {'ratio@' + str(answers):>9} "
        f"{'bits@' + str(early):>7} {'bits@' + str(answers):>8} {'library@' + str(answers):>11} {'to name':>8}"
    )
    lines = [head]
    for r in rows:
        lib = "-" if r["library_late"] is None else f"{r['library_late']:.2f}"
        name = "-" if r["to_name"] is None else f"{r['to_name']:.1f}"
        lines.append(
            f"{r['kind']:<14} {r['valued']:>6} {r['people']:>6} {r['ratio_early']:8.3f} {r['ratio_late']:9.3f} "
            f"{r['bits_early']:7.2f} {r['bits_late']:8.2f} {lib:>11} {name:>8}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_trial_arguments(ap)
    ap.add_argument("--library", type=nonneg_int, default=200, help="plan-library plans to compare with (0: none)")
    ap.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    args = ap.parse_args(argv)
    sspec, types, methods = trial_setup(ap, args, one_learner=True)
    specs = [trial_spec(args, sspec, kind, i, methods) for kind in types for i in range(args.trials)]
    traces = run([(s, args.library) for s in specs], workers=args.workers, trial=_trace, progress=False)
    rows = summary_rows([(s.user_type, t) for s, t in zip(specs, traces, strict=True)], args.answers)
    print(
        f"{methods[0]}, {args.answers} answers; bits: the answers' mutual information under the default learner's "
        f"belief, summed per person; library: the best of {args.library} library plans at each question"
    )
    print(format_rows(rows, args.answers))
    for kind in types:
        per_k = bits_by_answer([t for s, t in zip(specs, traces, strict=True) if s.user_type == kind])
        print(f"{kind}: mean bits of answer k = 1..{len(per_k)}: " + " ".join(f"{b:.2f}" for b in per_k))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
