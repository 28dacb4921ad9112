"""``tourpref serve``: the web app on uvicorn, settings from the environment (app/config.py)."""

from __future__ import annotations

import argparse
import os


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the web app (settings: TOURPREF_DATABASE_URL, TOURPREF_DATA_DIR, TOURPREF_ADMIN_TOKEN)")
    p.add_argument("--host", default=os.environ.get("TOURPREF_HOST", "127.0.0.1"), help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=int(os.environ.get("TOURPREF_PORT", "8000")), help="port (default 8000)")
    p.add_argument("--workers", type=int, default=1, help="uvicorn worker processes (sessions live in the database)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from .config import Settings, SettingsError

    try:
        settings = Settings.from_env()
    except SettingsError as exc:
        print(f"tourpref serve: {exc}")
        return 2
    if not (0 < args.port < 65536):
        print(f"tourpref serve: --port must be in 1..65535, got {args.port}")
        return 2
    if args.workers < 1:
        print(f"tourpref serve: --workers must be at least 1, got {args.workers}")
        return 2
    import time

    import core

    t0 = time.perf_counter()
    core.warm_up()  # once here, so every worker loads the compiled kernels from the cache
    print(f"TourPref: planning kernels ready in {time.perf_counter() - t0:.1f} s", flush=True)
    print(f"TourPref on http://{args.host}:{args.port}  database: {settings!r}", flush=True)
    uvicorn.run("app.main:create_app_from_env", factory=True, host=args.host, port=args.port,
                workers=args.workers, log_level="info")
    return 0
