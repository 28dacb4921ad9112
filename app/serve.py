"""``tourpref serve``: the web app on uvicorn, settings from the environment (app/config.py).

The environment is read in :func:`run` only, never while the parser is built: every subcommand's parser is
built on each ``tourpref`` call, so a bad ``TOURPREF_PORT`` must not stop ``tourpref experiment`` (or
``--help``), and ``serve`` reports it as one line, like any other bad setting.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve", help="the web app (settings: TOURPREF_DATABASE_URL, TOURPREF_DATA_DIR, TOURPREF_ADMIN_TOKEN)"
    )
    p.add_argument("--host", default=None, help="address to bind (default: TOURPREF_HOST, else 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default: TOURPREF_PORT, else 8000)")
    p.add_argument("--workers", type=int, default=1, help="uvicorn worker processes (sessions live in the database)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from .config import Settings, SettingsError

    try:
        settings = Settings.from_env()
    except SettingsError as exc:
        for line in str(exc).splitlines():
            print(f"tourpref serve: {line}", file=sys.stderr)
        return 2
    host = settings.host if args.host is None else args.host
    port = settings.port if args.port is None else args.port
    if not (0 < port < 65536):
        print(f"tourpref serve: --port must be in 1..65535, got {port}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"tourpref serve: --workers must be at least 1, got {args.workers}", file=sys.stderr)
        return 2
    print(f"TourPref on http://{host}:{port}  settings: {settings!r}", flush=True)
    # The port answers at once; pages say "starting" (503) until the kernels are loaded (app/startup.py). A
    # first start compiles them, on every core; each worker (and its prefetch process) then loads the cache.
    print("TourPref: loading the planning kernels (a first start compiles them: about a minute)", flush=True)
    uvicorn.run(
        "app.main:create_app_from_env", factory=True, host=host, port=port, workers=args.workers, log_level="info"
    )
    return 0
