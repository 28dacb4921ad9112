"""The ``tourpref`` console script: the core subcommands plus ``serve``, ``simulate`` and ``db``, and
``bench`` when the benchmarks are importable.

The benchmarks (``benchmarks/`` in the source tree, :mod:`benchmarks.cli`) are not part of the installed
package: a development install (``scripts/install``, which puts the checkout on the venv's path) finds them;
an installed wheel answers ``tourpref bench`` with how to get them.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from core.cli import main as core_main

#: App-side modules that contribute subcommands (each exposes ``add_parser``).
APP_COMMAND_MODULES: tuple[str, ...] = ("app.serve", "app.simulate", "app.backup")
#: The module of ``tourpref bench`` (``add_parser(subparsers)``), outside the package.
BENCH_MODULE = "benchmarks.cli"
#: What ``tourpref bench`` says when the benchmarks cannot be imported.
NO_BENCHMARKS = (
    "tourpref bench: the benchmarks are not part of the installed package; they live in the source tree's "
    "benchmarks/ folder. From a checkout of the repository, `scripts/install test,bench` makes a development "
    "install whose .venv/bin/tourpref has them."
)


def add_bench(sub: argparse._SubParsersAction) -> None:
    """``tourpref bench``: the benchmarks' parser when they are importable, otherwise a command that says how
    to get them (exit code 2)."""
    try:
        module = importlib.import_module(BENCH_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name not in ("benchmarks", BENCH_MODULE):
            raise  # a benchmark needs something missing: say what, not that the benchmarks are absent
        p = sub.add_parser("bench", help="benchmarks (in a development install only)", add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(func=_no_benchmarks)
        return
    module.add_parser(sub)


def _no_benchmarks(args: argparse.Namespace) -> int:
    print(NO_BENCHMARKS, file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    import core

    core.one_blas_thread()
    return core_main(argv, extra_modules=APP_COMMAND_MODULES, extra=(add_bench,))


if __name__ == "__main__":
    raise SystemExit(main())
