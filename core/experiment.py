"""``tourpref experiment``: the paper's Section V experiments (SPEC section 6).

One *trial* is one simulated user (a user type and an index): it draws ``w*`` (SPEC section 5), computes
``T* = GTOP(w*)`` once with the strongest solver (``--tstar-solver``, the best of ``--tstar-seeds`` runs),
then runs every learning method for ``--answers`` answers of a Boltzmann user (beta = 20) and evaluates every
richer-input baseline. The reward ratio after ``k`` answers is ``R(T_curr, w*) / R(T*, w*)``.

Reproducibility: every random stream of a trial comes from ``SeedSequence(seed, spawn_key=(user type index,
trial index))``: the user's weights, the scenario (synthetic runs draw one instance per trial), the learner
seed and the user's answers, which use the same stream for every method so methods see comparable users.
Results do not depend on ``--workers`` or ``--dask``.

Outputs in ``--out``: ``results.csv`` (one row per method, user type, trial and answer count),
``table.md`` (the docs table), ``summary.json`` (mean and 95% interval per method per answer count, the initial ratio, the share of the
initial shortfall closed, how often a method's tours beat T*, the calibration figure, query times and the
run time) and ``reward_ratio.png`` (Figure 3 style).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from . import planning, queries
from .cli import nonneg_int, positive_float, positive_int
from .features import features
from .scenario import GBR_17, CARDWELL, Scenario, ScenarioError, from_geojson, synthetic
from .users import BETA, USER_TYPES, BoltzmannUser, DeterministicUser, design_weights

LEARNERS: tuple[str, ...] = ("default", "max-regret", "information-gain", "random-posterior", "random-uniform")
ALL_METHODS: tuple[str, ...] = LEARNERS + queries.BASELINES
#: Random queries per trial for the calibration figure (SPEC section 5).
CALIBRATION_QUERIES = 20
#: Runs of the T* solver per trial (seeds 0, 1, ...), the best kept: one iterated local search sometimes stalls
#: well below another seed (docs/experiments.md, "How good is T*?"). The richer-input baselines get the same.
TSTAR_SEEDS = 4


@dataclass(frozen=True)
class ScenarioSpec:
    """How a worker rebuilds the scenario (plain data, so it travels to processes and Dask workers)."""

    regions: str | None
    depot: tuple[float, float] | None
    synthetic: int | None
    robots: int
    budget_factor: float
    scenario_seed: int

    def build(self, trial_seed: int | None = None) -> Scenario:
        if self.synthetic is not None:
            seed = self.scenario_seed if trial_seed is None else trial_seed
            return _synthetic(self.synthetic, self.robots, seed, self.budget_factor)
        return _regions(self.regions, self.depot, self.robots, self.scenario_seed, self.budget_factor)


@lru_cache(maxsize=4)
def _regions(path: str, depot: tuple[float, float], robots: int, seed: int, factor: float) -> Scenario:
    return from_geojson(path, depot, robots=robots, seed=seed, budget_factor=factor)


@lru_cache(maxsize=64)
def _synthetic(n: int, robots: int, seed: int, factor: float) -> Scenario:
    return synthetic(n, robots=robots, seed=seed, budget_factor=factor)


@dataclass(frozen=True)
class TrialSpec:
    scenario: ScenarioSpec
    user_type: str
    type_index: int
    trial: int
    seed: int
    methods: tuple[str, ...]
    answers: int
    solver: str
    tstar_solver: str
    user: str = "boltzmann"
    beta: float = BETA
    #: Overrides of ``queries.DEFAULT_OPTIONS`` as (key, JSON text) pairs, for ablations of the default learner.
    default_options: tuple[tuple[str, str], ...] = ()
    tstar_seeds: int = TSTAR_SEEDS


def run_trial(spec: TrialSpec) -> dict[str, Any]:
    """Run one simulated user through every method. Returns rows, timings and calibration counts."""
    return _run_trial(spec, learner_options(spec.default_options))


def learner_options(overrides: Sequence[tuple[str, str]]) -> queries.DefaultOptions:
    """The default learner's options with ``(key, JSON text)`` overrides applied."""
    return queries.DEFAULT_OPTIONS.replace(**{k: option_value(v) for k, v in overrides})


def option_value(text: str) -> Any:
    value = json.loads(text)
    return tuple(value) if isinstance(value, list) else value


def trial_user(spec: TrialSpec) -> tuple[Scenario, np.ndarray, tuple[np.random.SeedSequence, ...]]:
    """The scenario and hidden weights ``w*`` of one trial, and the seed streams of its learner, user answers
    and calibration queries (all from ``SeedSequence(seed, spawn_key=(type index, trial))``)."""
    ss = np.random.SeedSequence(spec.seed, spawn_key=(spec.type_index, spec.trial))
    s_weights, s_scen, s_learn, s_user, s_calib = ss.spawn(5)
    scen_seed = int(s_scen.generate_state(1)[0]) if spec.scenario.synthetic is not None else None
    sc = spec.scenario.build(scen_seed)
    ut = USER_TYPES[spec.user_type]
    w_star = design_weights(sc, ut.sigma, ut.p, np.random.default_rng(s_weights))
    return sc, w_star, (s_learn, s_user, s_calib)


def strongest_plan(spec: TrialSpec, sc: Scenario, w: np.ndarray) -> planning.Plan:
    """GTOP(w) as a trial plans ``T*`` and the richer-input baselines: the best of ``spec.tstar_seeds`` runs of
    ``spec.tstar_solver``."""
    return planning.best_of(sc, w, spec.tstar_solver, seeds=spec.tstar_seeds)


def start_session(
    spec: TrialSpec, sc: Scenario, w_star: np.ndarray, s_learn: np.random.SeedSequence,
    s_user: np.random.SeedSequence, method: str,
) -> tuple[queries.LearnerState, Any]:
    """A trial's learner state for ``method`` and its simulated user, seeded from the trial's streams (every
    method of a trial gets the same learner seed and the same answers stream)."""
    state = queries.start(sc, method, seed=int(s_learn.generate_state(1)[0]), solver=spec.solver)
    if spec.user == "deterministic":
        return state, DeterministicUser(w_star)
    return state, BoltzmannUser(w_star, beta=spec.beta, seed=int(s_user.generate_state(1)[0]))


def _run_trial(spec: TrialSpec, options: queries.DefaultOptions) -> dict[str, Any]:
    sc, w_star, (s_learn, s_user, s_calib) = trial_user(spec)
    tstar = strongest_plan(spec, sc, w_star)
    r_star = float(tstar.reward)
    rows: list[dict[str, Any]] = []
    qtimes: dict[str, list[float]] = {}
    base = dict(user_type=spec.user_type, trial=spec.trial, tstar_reward=r_star)
    for method in spec.methods:
        if method in queries.BASELINES:
            # Richer-input baselines are planned with the T* solver: Reward+Decay is then T* itself (ratio 1).
            w = queries.baseline_weights(method, sc, w_star)
            plan = tstar if method == "reward-decay" else strongest_plan(spec, sc, w)
            r = float(features(sc, plan.tours) @ w_star)
            rows += [dict(base, method=method, answers=k, reward=r, ratio=r / r_star, converged=False)
                     for k in range(spec.answers + 1)]
            continue
        state, user = start_session(spec, sc, w_star, s_learn, s_user, method)
        cache: dict = {}
        r = float(features(sc, state.tours()) @ w_star)
        rows.append(dict(base, method=method, answers=0, reward=r, ratio=r / r_star, converged=False))
        converged = False
        times = qtimes.setdefault(method, [])
        for k in range(1, spec.answers + 1):
            if not converged:
                t0 = time.perf_counter()
                q = queries.propose(sc, state, cache=cache, options=options)
                times.append(time.perf_counter() - t0)
                if q.converged:
                    converged = True
                else:
                    state = queries.record(sc, state, q, user.choose(q.phi_current, q.phi_new))
                    r = float(features(sc, state.tours()) @ w_star)
            rows.append(dict(base, method=method, answers=k, reward=r, ratio=r / r_star, converged=converged))
    # Calibration (SPEC section 5): GTOP for two uniform random weights, does the noisy user pick the better one?
    rng = np.random.default_rng(s_calib)
    agree = total = 0
    for _ in range(CALIBRATION_QUERIES):
        a, b = (planning.solve(sc, rng.dirichlet(np.ones(sc.n_features)), solver=spec.solver, seed=0) for _ in range(2))
        fa, fb = features(sc, a.tours), features(sc, b.tours)
        ra, rb = float(fa @ w_star), float(fb @ w_star)
        if math.isclose(ra, rb, rel_tol=0, abs_tol=1e-12):
            continue
        pick_a = rng.random() < BoltzmannUser.probability(fa, fb, w_star, spec.beta)
        agree += int(pick_a == (ra > rb))
        total += 1
    return {"rows": rows, "query_times": qtimes, "calibration": (agree, total)}


# -- running and summarising -----------------------------------------------------------------------------------
def run(
    specs: Sequence[TrialSpec], *, workers: int = 1, dask: str | None = None, progress: bool = True
) -> list[dict[str, Any]]:
    """Run trials serially, on local processes, or on a Dask cluster; results in spec order."""
    from tqdm import tqdm

    out: list[dict[str, Any] | None] = [None] * len(specs)
    bar = tqdm(total=len(specs), desc="trials", unit="trial", disable=not progress, file=sys.stderr)
    try:
        if dask:
            from distributed import Client, as_completed as dask_completed

            with Client(dask) as client:
                futs = client.map(run_trial, list(specs), pure=False)
                index = {f.key: i for i, f in enumerate(futs)}
                for fut in dask_completed(futs):
                    out[index[fut.key]] = fut.result()
                    bar.update()
        elif workers > 1:
            from . import one_blas_thread

            with ProcessPoolExecutor(max_workers=workers, initializer=one_blas_thread) as pool:
                futs = {pool.submit(run_trial, s): i for i, s in enumerate(specs)}
                for fut in as_completed(futs):
                    out[futs[fut]] = fut.result()
                    bar.update()
        else:
            for i, s in enumerate(specs):
                out[i] = run_trial(s)
                bar.update()
    finally:
        bar.close()
    return [o for o in out if o is not None]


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
            per_k.append({"answers": k, "n": n, "mean": mean, "ci95": [mean - half, mean + half],
                          "beat_tstar": float((vals > 1 + 1e-9).mean()) if n else float("nan")})
        table[m] = per_k
    r0 = np.mean([r["ratio"] for r in rows if r["answers"] == 0 and r["method"] in queries.GENERATORS]) if any(
        r["method"] in queries.GENERATORS for r in rows) else float("nan")
    closed = {}
    for m in methods:
        closed[m] = {str(k): (table[m][k]["mean"] - r0) / (1 - r0) if r0 < 1 else float("nan")
                     for k in (2, 5, 10, 20) if k <= answers}
    qt = {}
    for m in methods:
        t = [x for res in results for x in res["query_times"].get(m, [])]
        if t:
            qt[m] = {"median_s": float(np.median(t)), "mean_s": float(np.mean(t)), "n": len(t)}
    agree = sum(res["calibration"][0] for res in results)
    total = sum(res["calibration"][1] for res in results)
    conv = {m: float(np.mean([r["converged"] for r in rows if r["method"] == m and r["answers"] == answers]))
            for m in methods if m in queries.GENERATORS}
    return {
        "methods": table,
        "initial_ratio": float(r0),
        "shortfall_closed": closed,
        "beat_tstar_any_answer": {m: float(np.mean([r["ratio"] > 1 + 1e-9 for r in rows if r["method"] == m]))
                                  for m in methods},
        "converged_by_end": conv,
        "calibration": {"agree": agree, "queries": total, "share": agree / total if total else float("nan")},
        "query_time": qt,
    }


LABELS = {
    "default": "Default (this project)", "max-regret": "Max Regret (paper)",
    "max-regret-deterministic": "Max Regret, deterministic", "information-gain": "Information Gain",
    "random-posterior": "Random Posterior", "random-uniform": "Random Uniform", "decay": "Decay",
    "ranking-decay": "Ranking+Decay", "reward": "Reward", "reward-decay": "Reward+Decay",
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
        if m in queries.BASELINES:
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
    palette = {"default": "C3", "max-regret": "C0", "information-gain": "C2", "random-posterior": "C4",
               "random-uniform": "C1", "decay": "C5", "ranking-decay": "C6", "reward": "C7",
               "reward-decay": "k", "max-regret-deterministic": "C8"}
    return palette.get(m, "C9")


CSV_COLUMNS = ("method", "user_type", "trial", "answers", "ratio", "reward", "tstar_reward", "converged")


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
        missing = set(CSV_COLUMNS) - set(reader.fieldnames or ())
        if missing:
            raise ValueError(f"{path}: not a results.csv, missing columns {sorted(missing)}")
        rows = []
        for line, r in enumerate(reader, start=2):
            try:
                rows.append(dict(r, trial=int(r["trial"]), answers=int(r["answers"]), ratio=float(r["ratio"]),
                                 reward=float(r["reward"]), tstar_reward=float(r["tstar_reward"]),
                                 converged=r["converged"] == "True"))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}, line {line}: not a results.csv row ({exc})") from None
    return rows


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
    names = list(queries.DEFAULT_OPTIONS.to_dict())
    if not sep or key not in names:
        raise argparse.ArgumentTypeError(
            f"--default-option must be KEY=JSON with KEY one of {', '.join(names)}, got {text!r}")
    try:
        json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f"--default-option {key}: {value!r} is not JSON (strings need quotes)") from None
    return key, value


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment", help="reproduce the paper's experiments (reward ratio vs answers)",
        description="Simulated users answer queries of each method; writes results.csv, summary.json and "
        "reward_ratio.png to --out. Without --regions or --synthetic it runs the real-world 17-zone GBR scenario.",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--regions", metavar="FILE", help="GeoJSON regions of interest (needs --depot)")
    src.add_argument("--synthetic", metavar="N", type=positive_int, help="N random regions, a new instance per trial")
    p.add_argument("--depot", metavar="LON,LAT", type=_depot, help="depot for --regions (default Cardwell for GBR)")
    p.add_argument("--robots", type=positive_int, help="fleet size (default 2, or 4 with --synthetic)")
    p.add_argument("--budget-factor", type=positive_float, default=2.0,
                   help="budget = factor x distance to the furthest vertex (paper: 2)")
    p.add_argument("--user-types", default="all", help=f"comma list of {', '.join(USER_TYPES)} or 'all'")
    p.add_argument("--trials", type=positive_int, default=25, help="trials per user type (paper: 25)")
    p.add_argument("--answers", type=nonneg_int, default=20, help="answers per trial (paper: 20)")
    p.add_argument("--methods", default="all",
                   help=f"comma list of {', '.join(sorted(set(queries.GENERATORS) | set(queries.BASELINES)))} or 'all'")
    p.add_argument("--user", choices=("boltzmann", "deterministic"), default="boltzmann", help="simulated user model")
    p.add_argument("--seed", type=int, default=0, help="master seed (runs are reproducible from it)")
    p.add_argument("--scenario-seed", type=int, default=0, help="vertex placement seed for --regions")
    p.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    p.add_argument("--dask", metavar="ADDRESS", help="submit trials to an existing Dask scheduler instead")
    p.add_argument("--solver", default=queries.QUERY_SOLVER, help="GTOP solver of the learners' queries (fast mode)")
    p.add_argument("--tstar-solver", default="default", help="GTOP solver for T* and the richer-input baselines (the strongest available)")
    p.add_argument("--tstar-seeds", type=positive_int, default=TSTAR_SEEDS,
                   help=f"runs of --tstar-solver per plan (seeds 0..N-1), the best kept "
                   f"(default {TSTAR_SEEDS}; 1: seed 0 only)")
    p.add_argument("--default-option", metavar="KEY=JSON", type=parse_default_option, action="append", default=[],
                   help="override one knob of the default learner (queries.DefaultOptions), e.g. "
                   "'prior=\"simplex\"' or lookahead=0; repeatable, for ablations")
    p.add_argument("--out", metavar="DIR", help="output directory (created; required)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main, _parser=p)
    from .merge import add_parser as add_merge  # `tourpref experiment merge`, an optional subcommand
    add_merge(p)


def main(args: argparse.Namespace) -> int:
    parser: argparse.ArgumentParser = args._parser
    if args.out is None:  # not required=True in argparse: a run's --out would then be demanded of `merge` too
        parser.error("the following arguments are required: --out")
    if args.regions is None and args.depot is not None and args.synthetic is not None:
        parser.error("--depot only applies to --regions")
    if args.regions is not None and args.depot is None:
        parser.error("--regions needs --depot LON,LAT")
    if args.synthetic is not None and args.depot is not None:
        parser.error("--depot only applies to --regions")
    for flag, name in (("--solver", args.solver), ("--tstar-solver", args.tstar_solver)):
        if name not in planning.SOLVERS:
            parser.error(f"{flag}: unknown solver {name!r}; choose one of {', '.join(sorted(planning.SOLVERS))}")
    methods = list(ALL_METHODS) if args.methods == "all" else _csv_list(args.methods)
    known = set(queries.GENERATORS) | set(queries.BASELINES)
    bad = [m for m in methods if m not in known]
    if bad or not methods:
        parser.error(f"--methods: unknown {', '.join(bad) or '(empty)'}; choose from {', '.join(sorted(known))}")
    types = list(USER_TYPES) if args.user_types == "all" else _csv_list(args.user_types)
    bad = [t for t in types if t not in USER_TYPES]
    if bad or not types:
        parser.error(f"--user-types: unknown {', '.join(bad) or '(empty)'}; choose from {', '.join(USER_TYPES)}")
    regions = args.regions
    depot = args.depot
    if args.synthetic is None and regions is None:
        regions, depot = str(GBR_17), CARDWELL
        if not GBR_17.is_file():
            parser.error(f"no --regions or --synthetic given and the GBR data is absent ({GBR_17})")
    if regions is not None and not Path(regions).is_file():
        parser.error(f"--regions: no such file {regions}")
    robots = args.robots or (4 if args.synthetic is not None else 2)
    sspec = ScenarioSpec(regions=None if regions is None else str(Path(regions).resolve()),
                         depot=None if depot is None else tuple(depot), synthetic=args.synthetic, robots=robots,
                         budget_factor=args.budget_factor, scenario_seed=args.scenario_seed)
    try:
        sc = sspec.build()
    except (ScenarioError, OSError, ValueError) as exc:
        parser.error(f"--regions: {exc}")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"--out: cannot create {out}: {exc}")
    specs = [
        TrialSpec(sspec, t, list(USER_TYPES).index(t), i, args.seed, tuple(methods), args.answers,
                  args.solver, args.tstar_solver, args.user, default_options=tuple(args.default_option),
                  tstar_seeds=args.tstar_seeds)
        for t in types for i in range(args.trials)
    ]
    t0 = time.perf_counter()
    results = run(specs, workers=args.workers, dask=args.dask, progress=not args.quiet)
    wall = time.perf_counter() - t0
    summary = summarise(results, methods, args.answers)
    summary["run"] = {
        "command": "tourpref experiment " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "",
        "scenario": sc.name if args.synthetic is None else f"synthetic-{args.synthetic} (one instance per trial)",
        "regions": len(sc.regions), "vertices": sc.n_points if args.synthetic is None else None,
        "robots": robots, "budget_factor": args.budget_factor, "user_types": types, "trials": args.trials,
        "answers": args.answers, "user": args.user, "seed": args.seed, "solver": args.solver,
        "tstar_solver": args.tstar_solver, "tstar_seeds": args.tstar_seeds, "workers": args.workers, "dask": args.dask,
        "wall_time_s": wall, "cpu_count": os.cpu_count(), "default_config": _jsonable(
            learner_options(args.default_option).to_dict()),
    }
    write_csv(results, out / "results.csv")
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    title = (f"{summary['run']['scenario']}, {robots} robots, budget {args.budget_factor:g}x furthest vertex, "
             f"{len(types)} user types x {args.trials} trials")
    plot(summary, out / "reward_ratio.png", title)
    (out / "table.md").write_text(markdown_table(summary) + "\n")
    print(format_table(summary, args.answers))
    print(f"wall time {wall:.1f} s; calibration {summary['calibration']['share']:.3f} "
          f"({summary['calibration']['agree']}/{summary['calibration']['queries']}); wrote {out}")
    return 0


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=list))


def markdown_table(summary: dict[str, Any]) -> str:
    """The docs table: mean +- 95% half-interval per method at k = 0, 2, 5, 10, 20 answers, the share of the
    initial shortfall closed after 5 and 20 and how often a method's tours beat T* after the last answer."""
    answers = max(p["answers"] for per_k in summary["methods"].values() for p in per_k)
    ks = [k for k in (0, 2, 5, 10, 20) if k < answers] + [answers]
    lines = ["| method | " + " | ".join(f"k={k}" for k in ks) + f" | closed@5 | closed@{ks[-1]} | beat T* (k={ks[-1]}) |",
             "|---" * (len(ks) + 4) + "|"]
    for m, per_k in summary["methods"].items():
        fixed = m in queries.BASELINES
        cells = [f"{p['mean']:.3f} ± {(p['ci95'][1] - p['ci95'][0]) / 2:.3f}" for p in (per_k[k] for k in ks)]
        if fixed:
            cells = cells[:1] + ["″"] * (len(cells) - 1)
        closed = summary["shortfall_closed"][m]
        c5, cl = closed.get("5", float("nan")), closed.get(str(ks[-1]), float("nan"))
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {c5:.2f} | {cl:.2f} | {per_k[ks[-1]]['beat_tstar']:.2f} |")
    return "\n".join(lines)


def format_table(summary: dict[str, Any], answers: int) -> str:
    ks = [k for k in (0, 2, 5, 10, 20) if k <= answers]
    head = f"{'method':22s}" + "".join(f"  k={k:<12d}" for k in ks) + "  closed@5  closed@20"
    lines = [head]
    for m, per_k in summary["methods"].items():
        cells = "".join(f"  {per_k[k]['mean']:.3f}±{(per_k[k]['ci95'][1] - per_k[k]['ci95'][0]) / 2:.3f}  " for k in ks)
        c = summary["shortfall_closed"][m]
        lines.append(f"{m:22s}{cells}  {c.get('5', float('nan')):8.2f}  {c.get('20', float('nan')):8.2f}")
    return "\n".join(lines)
