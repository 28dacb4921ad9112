"""The ``tourpref`` console script: the core subcommands plus ``serve``, ``simulate`` and ``db``, and the app's
benchmarks ``bench app``, ``bench load`` and ``bench study``."""

from __future__ import annotations

from collections.abc import Sequence

from core.cli import main as core_main

#: App-side modules that contribute subcommands (each exposes ``add_parser``).
APP_COMMAND_MODULES: tuple[str, ...] = ("app.serve", "app.simulate", "app.backup")
#: App-side benchmarks under ``tourpref bench`` (each exposes ``add_bench_parser``).
APP_BENCH_MODULES: tuple[str, ...] = ("app.bench", "app.load", "app.bench_study")


def main(argv: Sequence[str] | None = None) -> int:
    import core

    core.one_blas_thread()
    return core_main(argv, extra_modules=APP_COMMAND_MODULES, bench_modules=APP_BENCH_MODULES)


if __name__ == "__main__":
    raise SystemExit(main())
