"""What the ``tourpref bench`` subcommands share: the error that ends one with exit code 2, the solver check."""

from __future__ import annotations

from collections.abc import Sequence

from core import planning


class BenchError(Exception):
    """A benchmark cannot run; the message says why. The command exits with code 2."""


def check_solvers(names: Sequence[str], extra: Sequence[str] = ()) -> None:
    known = sorted({*planning.SOLVERS, *extra})
    for n in names:
        if n not in known:
            raise BenchError(f"unknown solver {n!r}; choose from {', '.join(known)}")
