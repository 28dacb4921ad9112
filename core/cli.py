"""The science half of the ``tourpref`` command line: ``experiment``.

Each subcommand lives next to the code it drives and exposes ``add_parser(subparsers)``; the parser's
``func`` default runs it and returns the process exit code. ``app.cli`` (the ``tourpref`` console script) adds
``serve``, ``simulate``, ``db`` and ``bench``, whose benchmarks live outside the package (``benchmarks/``).
Bad flags end with argparse's usage message and exit code 2, naming the flag; the argument types are in
:mod:`core.arguments`.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable, Sequence

#: Modules that contribute subcommands, in the order they appear in ``--help``.
COMMAND_MODULES = ("core.experiments.runner",)

#: Something that adds subcommands to ``tourpref``'s subparsers.
AddParser = Callable[[argparse._SubParsersAction], object]


def build_parser(extra_modules: Sequence[str] = (), extra: Sequence[AddParser] = ()) -> argparse.ArgumentParser:
    """The parser of every subcommand. ``extra_modules`` add top-level commands (``add_parser(subparsers)``),
    as does every callable of ``extra``: the app's commands are such, so core knows no app."""
    parser = argparse.ArgumentParser(
        prog="tourpref",
        description="Learn what a scientist values from choices between robot-fleet tours.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in (*COMMAND_MODULES, *extra_modules):
        importlib.import_module(name).add_parser(sub)
    for add in extra:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None, extra_modules: Sequence[str] = (), extra: Sequence[AddParser] = ()) -> int:
    parser = build_parser(extra_modules, extra)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
