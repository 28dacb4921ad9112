"""``tourpref experiment``: run the paper's Section V experiments, serially, on local processes or on Dask.

Outputs in ``--out``: ``results.csv`` (one row per method, user type, trial and answer count),
``table.md`` (the docs table), ``summary.json`` (mean and 95% interval per method per answer count, the
initial ratio, the share of the initial shortfall closed, how often a method's tours beat T*, the calibration
figure, query times and the run time) and ``reward_ratio.png`` (Figure 3 style).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from .. import learning, planning
from ..arguments import nonneg_float, nonneg_int, positive_float, positive_int, probability
from ..io.geojson import CARDWELL, GBR_17
from ..learning.baselines import BASELINES
from ..scenario import ScenarioError
from ..users import BETA, USER_KINDS, USER_TYPES
from .report import format_table, markdown_table, plot, summarise, write_csv
from .trace import format_trace, trace
from .trial import ALL_METHODS, TSTAR_SEEDS, ScenarioSpec, TrialSpec, learner_options, run_trial


def run(
    specs: Sequence[Any],
    *,
    workers: int = 1,
    dask: str | None = None,
    progress: bool = True,
    trial: Callable[[Any, int], Any] = run_trial,
) -> list[Any]:
    """Run trials serially, on local processes, or on a Dask cluster; results in spec order.

    ``trial`` is what one trial computes (a picklable top-level function of its spec and the number of threads
    its questions plan on): the experiment's :func:`run_trial` by default; the research scripts in
    ``benchmarks/`` pass their own measurement, built on :func:`.trial.answer_steps`, and get the same pool,
    seeding and progress bar. Trials that run side by side, a process per core, plan on one thread each;
    serial trials on every core. No result depends on it."""
    from tqdm import tqdm

    out: list[Any] = [None] * len(specs)
    bar = tqdm(total=len(specs), desc="trials", unit="trial", disable=not progress, file=sys.stderr)
    try:
        if dask:
            from distributed import Client
            from distributed import as_completed as dask_completed

            with Client(dask) as client:
                futs = client.map(trial, list(specs), [1] * len(specs), pure=False)
                index = {f.key: i for i, f in enumerate(futs)}
                for fut in dask_completed(futs):
                    out[index[fut.key]] = fut.result()
                    bar.update()
        elif workers > 1:
            with ProcessPoolExecutor(max_workers=workers, initializer=one_core_worker) as pool:
                futs = {pool.submit(trial, s, 1): i for i, s in enumerate(specs)}
                for fut in as_completed(futs):
                    out[futs[fut]] = fut.result()
                    bar.update()
        else:
            for i, s in enumerate(specs):
                out[i] = trial(s, planning.CORES)
                bar.update()
    finally:
        bar.close()
    return [o for o in out if o is not None]


def one_core_worker() -> None:
    """Start a pool worker on one BLAS thread (and its trials plan on one thread): a trial per core."""
    from .. import one_blas_thread

    one_blas_thread()


# -- CLI -------------------------------------------------------------------------------------------------------
def _csv_list(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _depot(text: str) -> tuple[float, float]:
    try:
        lon, lat = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--depot must be LON,LAT (two numbers), got {text!r}") from None
    if not (abs(lon) <= 180 and abs(lat) <= 90):
        raise argparse.ArgumentTypeError(f"--depot {text!r}: longitude must be in [-180,180], latitude in [-90,90]")
    return lon, lat


def parse_default_option(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    names = list(learning.options_of("default").to_dict())
    if not sep or key not in names:
        raise argparse.ArgumentTypeError(
            f"--default-option must be KEY=JSON with KEY one of {', '.join(names)}, got {text!r}"
        )
    try:
        json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(
            f"--default-option {key}: {value!r} is not JSON (strings need quotes)"
        ) from None
    return key, value


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="reproduce the paper's experiments (reward ratio vs answers)",
        description="Simulated users answer queries of each method; writes results.csv, summary.json and "
        "reward_ratio.png to --out. Without --regions or --synthetic it runs the real-world 17-zone GBR scenario.",
    )
    add_trial_arguments(p)
    p.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    p.add_argument("--dask", metavar="ADDRESS", help="submit trials to an existing Dask scheduler instead")
    p.add_argument("--out", metavar="DIR", help="output directory (created; required)")
    p.add_argument(
        "--trace",
        metavar="TRIAL",
        type=nonneg_int,
        help="instead of running every trial, replay trial TRIAL (0-based) of the one --user-types kind with "
        "the learner of --methods (default: the default learner) and print it question by question (no --out)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main, _parser=p)
    from .merge import add_parser as add_merge  # `tourpref experiment merge`, an optional subcommand

    add_merge(p)


def add_trial_arguments(p: argparse.ArgumentParser) -> None:
    """The flags that define an experiment's trials (map, fleet, people, learners, seeds); shared with the
    research scripts that replay them, which read them with :func:`trial_setup`."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("--regions", metavar="FILE", help="GeoJSON regions of interest (needs --depot)")
    src.add_argument("--synthetic", metavar="N", type=positive_int, help="N random regions, a new instance per trial")
    p.add_argument("--depot", metavar="LON,LAT", type=_depot, help="depot for --regions (default Cardwell for GBR)")
    p.add_argument(
        "--nearest",
        metavar="N",
        type=positive_int,
        help="only the N regions of --regions nearest the depot (by centroid; bigger real maps)",
    )
    p.add_argument("--robots", type=positive_int, help="fleet size (default 2, or 4 with --synthetic)")
    p.add_argument(
        "--travel",
        choices=("air", "water"),
        default="air",
        help="air: straight great-circle legs (the paper's setting, the default); water: routes that keep 100 m "
        "off the GSHHG shoreline, with the points placed in water (a real map only)",
    )
    p.add_argument(
        "--budget-factor",
        type=positive_float,
        default=2.0,
        help="budget = factor x distance to the furthest vertex (paper: 2)",
    )
    p.add_argument(
        "--user-types",
        default="all",
        help=f"comma list of {', '.join(USER_KINDS)}, or 'all' (the paper's 8 design types); "
        "the last kinds are people outside the paper's design (core.users)",
    )
    p.add_argument("--trials", type=positive_int, default=25, help="trials per user type (paper: 25)")
    p.add_argument("--answers", type=nonneg_int, default=20, help="answers per trial (paper: 20)")
    p.add_argument(
        "--methods",
        default="all",
        help=f"comma list of {', '.join(sorted(set(learning.GENERATORS) | set(BASELINES)))} or 'all'",
    )
    p.add_argument("--user", choices=("boltzmann", "deterministic"), default="boltzmann", help="simulated user model")
    p.add_argument(
        "--beta",
        type=positive_float,
        default=BETA,
        help=f"the Boltzmann users' consistency (default {BETA:g}, the paper's); the learners are not told it",
    )
    p.add_argument(
        "--tie-band",
        type=nonneg_float,
        default=0.0,
        metavar="BAND",
        help="users answer 'about the same' when the rewards differ by at most BAND (the noisy user by the "
        "Rao-Kupper model); 0, the default: forced choice, as in the paper",
    )
    p.add_argument(
        "--marks",
        type=nonneg_int,
        default=0,
        metavar="K",
        help="each person marks up to K regions 'matters' / 'not of interest' (core.users.choose_marks); "
        "the same people, answers and learner seeds as without marks",
    )
    p.add_argument(
        "--marks-wrong",
        type=probability,
        default=0.0,
        metavar="P",
        help="the chance that a mark is a slip (a favourite 'not of interest', a region of little weight "
        "'matters'); default 0",
    )
    p.add_argument(
        "--marks-at",
        choices=("start", "spread"),
        default="start",
        help="start: every mark before the first question (default); spread: evenly over the answers",
    )
    p.add_argument("--seed", type=int, default=0, help="master seed (runs are reproducible from it)")
    p.add_argument("--scenario-seed", type=int, default=0, help="vertex placement seed for --regions")
    p.add_argument("--solver", default=learning.QUERY_SOLVER, help="GTOP solver of the learners' queries (fast mode)")
    p.add_argument(
        "--tstar-solver",
        default="default",
        help="GTOP solver for T* and the richer-input baselines (the strongest available)",
    )
    p.add_argument(
        "--tstar-seeds",
        type=positive_int,
        default=TSTAR_SEEDS,
        help=f"runs of --tstar-solver per plan (seeds 0..N-1), the best kept (default {TSTAR_SEEDS}; 1: seed 0 only)",
    )
    p.add_argument(
        "--default-option",
        metavar="KEY=JSON",
        type=parse_default_option,
        action="append",
        default=[],
        help="override one knob of the default learner (core.learning.bayes.BayesOptions), e.g. "
        "'prior=\"simplex\"' or lookahead=0; repeatable, for ablations",
    )


def trial_setup(
    parser: argparse.ArgumentParser, args: argparse.Namespace, one_learner: bool = False
) -> tuple[ScenarioSpec, list[str], list[str]]:
    """The scenario, user kinds and methods the flags of :func:`add_trial_arguments` name, checked: a bad flag
    exits through ``parser.error`` naming it. With ``one_learner`` (a replay of sessions) ``--methods`` must name
    one learner, ``all`` meaning the default learner; else ``all`` means every method."""
    if args.regions is None and args.depot is not None and args.synthetic is not None:
        parser.error("--depot only applies to --regions")
    if args.regions is not None and args.depot is None:
        parser.error("--regions needs --depot LON,LAT")
    if args.synthetic is not None and args.depot is not None:
        parser.error("--depot only applies to --regions")
    if args.nearest is not None and args.synthetic is not None:
        parser.error("--nearest only applies to --regions or the GBR scenario")
    if getattr(args, "travel", "air") == "water" and args.synthetic is not None:
        parser.error("--travel water needs a real map (--regions or the GBR scenario), not --synthetic")
    for flag, name in (("--solver", args.solver), ("--tstar-solver", args.tstar_solver)):
        if name not in planning.SOLVERS:
            parser.error(f"{flag}: unknown solver {name!r}; choose one of {', '.join(sorted(planning.SOLVERS))}")
    if args.methods == "all":  # a trace follows one learner: the project's, unless --methods names another
        methods = ["default"] if one_learner else list(ALL_METHODS)
    else:
        methods = _csv_list(args.methods)
    known = set(learning.GENERATORS) | set(BASELINES)
    bad = [m for m in methods if m not in known]
    if bad or not methods:
        parser.error(f"--methods: unknown {', '.join(bad) or '(empty)'}; choose from {', '.join(sorted(known))}")
    if one_learner and (len(methods) != 1 or methods[0] not in learning.GENERATORS):
        learners = ", ".join(sorted(learning.GENERATORS))
        parser.error(f"--methods: name one learner (one of {learners}): its sessions are replayed")
    types = list(USER_TYPES) if args.user_types == "all" else _csv_list(args.user_types)
    bad = [t for t in types if t not in USER_KINDS]
    if bad or not types:
        parser.error(f"--user-types: unknown {', '.join(bad) or '(empty)'}; choose from {', '.join(USER_KINDS)}")
    regions = args.regions
    depot = args.depot
    if args.synthetic is None and regions is None:
        regions, depot = str(GBR_17), CARDWELL
    if regions is not None and not Path(regions).is_file():
        parser.error(f"--regions: no such file {regions}")
    robots = args.robots or (4 if args.synthetic is not None else 2)
    sspec = ScenarioSpec(
        regions=None if regions is None else str(Path(regions).resolve()),
        depot=None if depot is None else tuple(depot),
        synthetic=args.synthetic,
        robots=robots,
        budget_factor=args.budget_factor,
        scenario_seed=args.scenario_seed,
        nearest=args.nearest,
        travel=getattr(args, "travel", "air"),
    )
    try:
        sspec.build()
    except (ScenarioError, OSError, ValueError) as exc:
        parser.error(f"--regions: {exc}")
    return sspec, types, methods


def main(args: argparse.Namespace) -> int:
    parser: argparse.ArgumentParser = args._parser
    if args.out is None and args.trace is None:  # not required=True: `merge` and --trace have no --out
        parser.error("the following arguments are required: --out")
    sspec, types, methods = trial_setup(parser, args, one_learner=args.trace is not None)
    if args.trace is not None:
        return _trace(parser, args, sspec, types, methods)
    sc, robots = sspec.build(), sspec.robots
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"--out: cannot create {out}: {exc}")
    specs = [trial_spec(args, sspec, t, i, methods) for t in types for i in range(args.trials)]
    t0 = time.perf_counter()
    results = run(specs, workers=args.workers, dask=args.dask, progress=not args.quiet)
    wall = time.perf_counter() - t0
    summary = summarise(results, methods, args.answers)
    summary["run"] = {
        "command": "tourpref experiment " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "",
        "scenario": sc.name if args.synthetic is None else f"synthetic-{args.synthetic} (one instance per trial)",
        "regions": len(sc.regions),
        "vertices": sc.n_points if args.synthetic is None else None,
        "robots": robots,
        "travel": sc.travel,
        "budget_factor": args.budget_factor,
        "user_types": types,
        "trials": args.trials,
        "answers": args.answers,
        "user": args.user,
        "beta": args.beta,
        "nearest": args.nearest,
        "tie_band": args.tie_band,
        "same_answers": {m: sum(r.get("same_answers", {}).get(m, 0) for r in results) for m in methods},
        "seed": args.seed,
        "solver": args.solver,
        "tstar_solver": args.tstar_solver,
        "tstar_seeds": args.tstar_seeds,
        "workers": args.workers,
        "dask": args.dask,
        "wall_time_s": wall,
        "cpu_count": os.cpu_count(),
        "default_config": _jsonable(learner_options(args.default_option).to_dict()),
    }
    write_csv(results, out / "results.csv")
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    title = (
        f"{summary['run']['scenario']}, {robots} robots, budget {args.budget_factor:g}x furthest vertex, "
        f"{len(types)} user types x {args.trials} trials"
    )
    plot(summary, out / "reward_ratio.png", title)
    (out / "table.md").write_text(markdown_table(summary) + "\n")
    print(format_table(summary, args.answers))
    if args.tie_band > 0:
        n_asked = len(specs) * args.answers
        shares = ", ".join(
            f"{m} {n / n_asked:.1%}" for m, n in summary["run"]["same_answers"].items() if m in learning.GENERATORS
        )
        print(f'"about the same" answers (band {args.tie_band:g}): {shares} of {n_asked} per method')
    print(
        f"wall time {wall:.1f} s; calibration {summary['calibration']['share']:.3f} "
        f"({summary['calibration']['agree']}/{summary['calibration']['queries']}); wrote {out}"
    )
    return 0


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=list))


def _trace(
    parser: argparse.ArgumentParser, args: argparse.Namespace, sspec: ScenarioSpec, types: list[str], methods: list[str]
) -> int:
    """``--trace TRIAL``: one trial of one user kind and one learner, question by question (:mod:`.trace`)."""
    if len(types) != 1:
        parser.error(f"--trace replays one person: give one --user-types kind, not {len(types)}")
    if args.out is not None:
        parser.error("--trace writes nothing: drop --out")
    spec = trial_spec(args, sspec, types[0], args.trace, methods)
    print(format_trace(trace(spec)))
    return 0


def trial_spec(args: argparse.Namespace, sspec: ScenarioSpec, kind: str, trial: int, methods: list[str]) -> TrialSpec:
    """Trial ``trial`` of user kind ``kind`` as the flags of :func:`add_trial_arguments` define it (its seeds
    come from these)."""
    return TrialSpec(
        sspec,
        kind,
        USER_KINDS.index(kind),
        trial,
        args.seed,
        tuple(methods),
        args.answers,
        args.solver,
        args.tstar_solver,
        args.user,
        beta=args.beta,
        default_options=tuple(args.default_option),
        tstar_seeds=args.tstar_seeds,
        tie_band=args.tie_band,
        marks=args.marks,
        marks_wrong=args.marks_wrong,
        marks_at=args.marks_at,
    )
