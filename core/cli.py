"""The science half of the ``tourpref`` command line: ``bench`` and ``experiment``.

Each subcommand lives next to the code it drives and exposes ``add_parser(subparsers)``; the parser's
``func`` default runs it and returns the process exit code. ``app.cli`` adds ``serve``, ``simulate``, ``db`` and
the app's benchmarks ``bench app``, ``bench load`` and ``bench study``.
Bad flags end with argparse's usage message and exit code 2, naming the flag.
"""

from __future__ import annotations

import argparse
import importlib
import math
from collections.abc import Sequence

#: Modules that contribute subcommands, in the order they appear in ``--help``.
COMMAND_MODULES = ("core.experiments.runner",)


# -- argument types shared by every subcommand (argparse turns ArgumentTypeError into "usage ... exit 2") ----
def _int_at_least(text: str, low: int, what: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = low - 1
    if v < low:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _int_at_least(text, 1, "a positive integer")


def nonneg_int(text: str) -> int:
    """An integer >= 0."""
    return _int_at_least(text, 0, "an integer >= 0")


def nonneg_float(text: str) -> float:
    """A finite number >= 0 (a band that 0 switches off)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0 (budgets factors, time limits in seconds)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def build_parser(extra_modules: Sequence[str] = (), bench_modules: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The parser of every subcommand. ``extra_modules`` add top-level commands (``add_parser(subparsers)``),
    ``bench_modules`` add benchmarks under ``tourpref bench`` (``add_bench_parser(bench_subparsers)``): the app's
    benchmarks are such, so every benchmark is a ``tourpref bench`` command although core knows no app."""
    from .bench import add_parser as add_bench

    parser = argparse.ArgumentParser(
        prog="tourpref",
        description="Learn what a scientist values from choices between robot-fleet tours.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    bench = add_bench(sub)
    for name in (*COMMAND_MODULES, *extra_modules):
        importlib.import_module(name).add_parser(sub)
    for name in bench_modules:
        importlib.import_module(name).add_bench_parser(bench)
    return parser


def main(
    argv: Sequence[str] | None = None, extra_modules: Sequence[str] = (), bench_modules: Sequence[str] = ()
) -> int:
    parser = build_parser(extra_modules, bench_modules)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
