"""What the research scripts on the experiment's design users share: their scenario flags and trial specs.

``benchmarks.acceptance`` and ``benchmarks.estimates`` run the users of ``tourpref experiment`` (the 8 user
types of the paper's Section V-A, the same ``SeedSequence`` streams per seed) through the default learner and
measure something per answer. The trials run on :func:`core.experiments.runner.run` (its process pool and
progress bar) and answer with :func:`core.experiments.trial.answer_steps` (its question loop); this module
holds the flags and the spec list, so both scripts build the same users from the same command line.
"""

from __future__ import annotations

import argparse

from core.arguments import positive_float, positive_int
from core.experiments.trial import ScenarioSpec, TrialSpec
from core.io.geojson import CARDWELL, GBR_17
from core.users import USER_TYPES


def add_design_arguments(ap: argparse.ArgumentParser, *, answers: int, seed: int) -> None:
    """``--synthetic``, ``--budget-factor``, ``--trials``, ``--answers``, ``--seed``, ``--workers``."""
    ap.add_argument("--synthetic", type=positive_int, metavar="N", help="N random regions (default: 17 GBR zones)")
    ap.add_argument("--budget-factor", type=positive_float, default=2.0)
    ap.add_argument("--trials", type=positive_int, default=4, help="users per user type (default 4)")
    ap.add_argument("--answers", type=positive_int, default=answers, help=f"answers per user (default {answers})")
    ap.add_argument("--seed", type=int, default=seed, help=f"the experiment's seed (default {seed})")
    ap.add_argument("--workers", type=positive_int, default=2, help="local processes (default 2)")


def design_specs(
    args: argparse.Namespace,
    *,
    solver: str,
    default_options: tuple[tuple[str, str], ...] = (),
) -> list[TrialSpec]:
    """One default-learner trial spec per user type and trial: the 17 GBR zones with 2 robots (depot
    Cardwell), or ``--synthetic N`` regions with 4 robots, as ``tourpref experiment`` builds them."""
    gbr = args.synthetic is None
    sspec = ScenarioSpec(
        str(GBR_17) if gbr else None,
        CARDWELL if gbr else None,
        args.synthetic,
        2 if gbr else 4,
        args.budget_factor,
        0,
    )
    return [
        TrialSpec(
            sspec, t, ti, i, args.seed, ("default",), args.answers, solver, "default", default_options=default_options
        )
        for ti, t in enumerate(USER_TYPES)
        for i in range(args.trials)
    ]
