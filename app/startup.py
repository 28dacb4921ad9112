"""A server's start: the port answers at once, the compiled kernels load in the background.

A first start on a fresh install compiles the planning and posterior kernels (``core.warm_up``: tens of
seconds, on every core). Meanwhile every page and API request except the static files answers
``503 Service Unavailable`` with ``Retry-After`` and says so ("TourPref is starting: compiling the planning
kernels (N s so far)"); a page reloads itself. No request reaches a route before the kernels of this process
are loaded and its prefetch process has loaded them from the cache just written, so nothing ever runs on a
half-compiled state. Several workers starting together compile once (core.warm_up's file lock): one compiles,
the others wait for it and load the machine code. With the cache already complete the kernels load in about
a second before the port opens (app.main), so several workers never answer unevenly.
"""

from __future__ import annotations

import html
import logging
import threading
import time
from collections.abc import Awaitable, Callable

from fastapi import Request
from fastapi.responses import HTMLResponse, Response

import core

from .db import START_WAIT_S, until_reachable
from .errors import AsciiJSONResponse, error_body
from .services import Services

log = logging.getLogger("tourpref")

#: Seconds a client is asked to wait before it asks again while the server starts.
RETRY_AFTER_S = 5

#: Paths served while the server starts: files only, no kernel behind them.
ALWAYS_SERVED = ("/static/", "/vendor/")


class Startup:
    """The background start of one server process; ``ready`` once its kernels and prefetch process are."""

    def __init__(self, services: Services, delay: float = 0.0) -> None:
        self._services = services
        self._delay = delay
        self._t0 = time.monotonic()
        self._ready = threading.Event()
        self.failed: str | None = None

    @property
    def ready(self) -> bool:
        return self._ready.is_set()

    def seconds(self) -> int:
        return int(time.monotonic() - self._t0)

    def load(self, background: bool) -> None:
        """Load the kernels, insert the built-in scenarios (routed by water: kernels again), then start the
        prefetch process (which loads the kernels from the cache just written); in a daemon thread if
        ``background``, else here before returning."""
        if background:
            threading.Thread(target=self._run, args=(True,), name="tourpref-startup", daemon=True).start()
        else:
            self._run(False)

    def _run(self, background: bool) -> None:
        try:
            # Compiles on every core when this process is the first (the others wait and load the cache).
            core.warm_up(core.warm_processes() if background else 1, _progress if background else None)
            # The database may go away after the migration: wait for it (in the background for as long as it
            # takes, the port answering "starting"), rather than stay failed once it is back.
            until_reachable(
                self._services.scenarios.ensure_builtins,
                None if background else START_WAIT_S,
                "inserting the built-in scenarios",
            )
            self._services.prefetch.warm()
            if self._delay:
                time.sleep(self._delay)  # TOURPREF_READY_DELAY: tests hold the "starting" window open
        except Exception as exc:  # noqa: BLE001 - reported on every request and in the log, never half-ready
            if not background:
                raise
            log.exception("TourPref could not load its planning kernels")
            self.failed = f"{type(exc).__name__}: {exc}"
            print(f"TourPref: the planning kernels failed to load ({self.failed}); see the log above", flush=True)
            return
        self._ready.set()
        if background:
            print(f"TourPref: ready, planning kernels loaded in {self.seconds()} s", flush=True)

    async def gate(self, request: Request, call_next: Callable[[Request], Awaitable[Response]]) -> Response:
        """HTTP middleware: until ready, 503 + Retry-After for everything but the static files."""
        if self._ready.is_set() or request.url.path.startswith(ALWAYS_SERVED):
            return await call_next(request)
        if self.failed is not None:
            message = f"TourPref could not start: the planning kernels failed to load ({self.failed})."
        else:
            message = f"TourPref is starting: compiling the planning kernels ({self.seconds()} s so far)."
        headers = {"Retry-After": str(RETRY_AFTER_S), "Cache-Control": "no-store"}
        if request.url.path.startswith("/api/"):
            return AsciiJSONResponse(error_body(message), status_code=503, headers=headers)
        page = (
            '<!doctype html><html lang="en"><head><meta charset="utf-8">'
            f'<meta http-equiv="refresh" content="{RETRY_AFTER_S}"><title>TourPref is starting</title></head>'
            f"<body><main><h1>TourPref is starting</h1><p>{html.escape(message)}</p>"
            f"<p>This page reloads itself every {RETRY_AFTER_S} s.</p></main></body></html>"
        )
        return HTMLResponse(page, status_code=503, headers=headers)


def _progress(seconds: float) -> None:
    print(f"TourPref: compiling the planning kernels... {seconds:.0f} s", flush=True)
