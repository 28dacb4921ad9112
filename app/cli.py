"""The ``tourpref`` console script: the core subcommands plus ``serve``, ``simulate``, ``bench-app``, ``bench-study``
and ``db``."""

from __future__ import annotations

from collections.abc import Sequence

from core.cli import main as core_main

#: App-side modules that contribute subcommands (each exposes ``add_parser``).
APP_COMMAND_MODULES: tuple[str, ...] = ("app.serve", "app.simulate", "app.bench", "app.bench_study", "app.backup")


def main(argv: Sequence[str] | None = None) -> int:
    import core

    core.one_blas_thread()
    return core_main(argv, extra_modules=APP_COMMAND_MODULES)


if __name__ == "__main__":
    raise SystemExit(main())
