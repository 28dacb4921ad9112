"""``tourpref bench``: solver benchmarks that print measured figures (speed is measured here, never in tests).

Subcommands:

``bench top DIR --reference FILE [--solver NAMES] [--time-limit S] [--cpu-time-limit S] [--iterations N]``
``[--every K] [--sets 4,5,6,7] --json OUT``
    The Chao, Golden & Wasil (1996) team orienteering instances under ``DIR`` (searched recursively for
    ``p<set>.<m>.<letter>.txt``), read with :mod:`core.io.top`. Per set the files are sorted by (vehicles, letter)
    and every ``K``-th is kept, starting with the first. ``NAMES`` is a comma-separated list of planner
    solvers and/or ``vroom`` (the pyvroom peer, optional extra ``bench``). Per instance: the routes (vertex
    indices in file order, start and end included; a robot that is not used has an empty route), score,
    reference value, gap = (reference - score) / reference (instances with reference > 0; negative = better
    than the table), wall-clock seconds and CPU seconds of this process (on a shared machine the wall time
    includes waiting for a core). The summary gives mean/median/max gap and seconds per solver.

``bench gtop [--runs N] [--robots M] [--solver NAMES] [--iterations N]``
    One GTOP solve of the 17-zone GBR scenario (depot Cardwell) with random weights, repeated: median and
    95th-percentile milliseconds and the mean reward relative to the greedy, per solver.

``bench queries [--methods NAMES] [--sessions N] [--answers K] [--data GEOJSON]``
    The time of one query (``core.learning.propose``) on the 17-zone GBR scenario, per learning method: ``N``
    simulated Boltzmann users (one per user type in turn) answer ``K`` queries each; median, 90th percentile
    and max milliseconds, wall-clock and CPU, and the reward ratio after the last answer (against ``T*`` of
    the ``default`` solver), so a faster method is not mistaken for an equally good one.

``bench exact [--instances N] [--points P] [--robots M]``
    The heuristics against the exact MILP on random small instances: how close they get, how often optimal.

``bench scale [--sizes 17,40,80,161] [--robots 2,4] [--budgets-km 400,1500] ...``
    Solve and question times on the GBR Green Zones nearest Townsville, by map size (:mod:`.scale`).

``bench water [--sizes 17,40,161] [--repeat 3] [--sessions N]``
    Water routes: their build time, the straight legs land blocks, a plan's legs over land by air and by water,
    and question times by air and by water (:mod:`.water`).

``bench app``, ``bench load``, ``bench study``
    The web app through real HTTP, a server in a subprocess (:mod:`.app_latency`, :mod:`.load`,
    :mod:`.study`; each module's ``--help`` lists its flags).

One module per subcommand: :mod:`.top`, :mod:`.gtop` (``gtop`` and ``exact``), :mod:`.queries`,
:mod:`.scale`, :mod:`.water`, :mod:`.app_latency`, :mod:`.load`, :mod:`.study`; this one builds the parser
(the ``tourpref`` console script, :mod:`app.cli`, finds it when the package is importable: a development
install).

Exit code 2 with a message naming the problem for bad flags, missing directories or files.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from core.arguments import nonneg_int, positive_float, positive_int
from core.experiments.runner import _depot
from core.scenario import ScenarioError

from . import app_latency, gtop, load, queries, scale, study, top, water
from .common import BenchError

# -- argument types ------------------------------------------------------------------------------------------


def _int_list(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated set numbers such as 4,5,6,7, got {text!r}"
        ) from None
    if not out:
        raise argparse.ArgumentTypeError("expected at least one set number")
    return out


def _names(text: str) -> list[str]:
    out = [x.strip() for x in text.split(",") if x.strip()]
    if not out:
        raise argparse.ArgumentTypeError("expected at least one solver name")
    return out


def add_parser(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """``tourpref bench`` and every subcommand; returns its subparsers."""
    p = sub.add_parser("bench", help="solver benchmarks (print measured figures)")
    bsub = p.add_subparsers(dest="bench", required=True, metavar="BENCH")

    t = bsub.add_parser("top", help="Chao TOP instances: score, gap to the reference, seconds")
    t.add_argument("dir", type=Path, metavar="DIR", help="folder with the Chao instance files (searched recursively)")
    t.add_argument(
        "--reference", type=Path, required=True, metavar="FILE", help="best-known values, '<file> <value>' per line"
    )
    t.add_argument(
        "--solver",
        type=_names,
        default=["default"],
        metavar="NAMES",
        help="comma-separated solvers: planner solvers and/or 'vroom' (default: default)",
    )
    t.add_argument(
        "--time-limit",
        type=positive_float,
        default=None,
        metavar="S",
        help="per-instance cap in seconds for solvers that take one",
    )
    t.add_argument(
        "--cpu-time-limit",
        type=positive_float,
        default=None,
        metavar="S",
        help="per-instance cap in CPU seconds of this process (robust on a shared machine)",
    )
    t.add_argument(
        "--iterations",
        type=positive_int,
        default=None,
        metavar="N",
        help="iteration budget for the iterated local search",
    )
    t.add_argument(
        "--every", type=positive_int, default=1, metavar="K", help="keep every K-th instance of each set (default 1)"
    )
    t.add_argument(
        "--sets", type=_int_list, default=None, metavar="LIST", help="comma-separated set numbers, e.g. 4,5,6,7"
    )
    t.add_argument("--seed", type=int, default=0)
    t.add_argument(
        "--vroom-exploration",
        type=int,
        choices=range(1, 6),
        default=5,
        metavar="1-5",
        help="vroom exploration level (default 5)",
    )
    t.add_argument(
        "--json", type=Path, required=True, metavar="OUT", help="write per-instance results and the summary here"
    )
    t.set_defaults(func=_run(top.bench_top))

    g = bsub.add_parser("gtop", help="median time of one GTOP solve on the 17-zone GBR scenario")
    g.add_argument(
        "--runs", type=positive_int, default=50, help="solves per solver, each with new random weights (default 50)"
    )
    g.add_argument("--robots", type=positive_int, default=2)
    g.add_argument("--solver", type=_names, default=["greedy", "local", "default"], metavar="NAMES")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument(
        "--iterations",
        type=positive_int,
        default=None,
        metavar="N",
        help="iteration budget passed to the solvers (the iterated local search uses it)",
    )
    g.add_argument(
        "--data", type=Path, default=None, metavar="GEOJSON", help="the 17-zone file (default: the copy in the package)"
    )
    g.set_defaults(func=_run(gtop.bench_gtop))

    q = bsub.add_parser("queries", help="median time of one query per learning method on the 17-zone GBR scenario")
    q.add_argument(
        "--methods",
        type=_names,
        default=["default", "max-regret"],
        metavar="NAMES",
        help="comma-separated query methods (default: default,max-regret)",
    )
    q.add_argument("--sessions", type=positive_int, default=8, help="simulated users per method (default 8)")
    q.add_argument("--answers", type=positive_int, default=20, help="answers per session (default 20)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument(
        "--data", type=Path, default=None, metavar="GEOJSON", help="the 17-zone file (default: the copy in the package)"
    )
    q.add_argument(
        "--marks",
        type=nonneg_int,
        default=0,
        metavar="K",
        help="also time sessions whose person marks K regions before the first question (core.users."
        "choose_marks), interleaved session by session with the same sessions unmarked",
    )
    q.add_argument(
        "--nearest",
        type=positive_int,
        metavar="N",
        help="with --data and --depot: the N regions of the file nearest the depot, 4 robots (a bigger real map)",
    )
    q.add_argument("--depot", type=_depot, metavar="LON,LAT", help="the depot for --nearest")
    q.set_defaults(func=_run(queries.bench_queries))

    e = bsub.add_parser("exact", help="heuristics against the exact MILP on random small instances")
    e.add_argument("--instances", type=positive_int, default=20)
    e.add_argument("--points", type=positive_int, default=10, help="locations per instance (default 10)")
    e.add_argument("--robots", type=positive_int, default=2)
    e.add_argument("--solver", type=_names, default=["greedy", "local", "default"], metavar="NAMES")
    e.add_argument("--seed", type=int, default=0)
    e.set_defaults(func=_run(gtop.bench_exact))

    scale.add_parser(bsub).set_defaults(func=_run(scale.run))
    water.add_parser(bsub).set_defaults(func=_run(water.run))
    for module in (app_latency, load, study):  # the app through real HTTP: a server in a subprocess
        module.add_bench_parser(bsub)
    return bsub


def _run(fn: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    def go(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except (BenchError, ScenarioError) as exc:
            print(f"tourpref bench {args.bench}: error: {exc}", file=sys.stderr)
            return 2

    return go
