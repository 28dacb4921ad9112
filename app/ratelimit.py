"""Rate limits per client address on creating things: sessions and scenario uploads.

Joining a study starts a session, so the join link (API and page) counts against the sessions budget;
creating a study needs the admin token and is not limited.

Each kind has a setting ``rate_<kind>`` (``TOURPREF_RATE_<KIND>``, parsed by :func:`app.config.parse_rate`)
and a FastAPI dependency made by :func:`rate_limit`. The counting is the ``limits`` package's moving window in
this process's memory: ``3/minute`` means at most 3 in any 60 seconds, with no burst at a window boundary.
Every attempt counts, accepted or refused for its content (an upload costs its parsing either way); a request
over the limit is not counted, so waiting ``Retry-After`` seconds is always enough for one more.

* The API routes take the dependency: ``dependencies=[Depends(limit_sessions)]``; over the limit it raises
  :class:`RateLimited`, which the app answers ``429 {"detail": ...}`` with ``Retry-After`` (app/main.py).
* The page forms call the same function inside their ``try``, so the start page is shown again with the
  message and everything typed in it (``start_session(...)`` in app/routes/pages.py).
* A new kind (say ``reports``): add ``rate_reports: Rate`` to :class:`app.config.Settings` and
  ``limit_reports = rate_limit("reports")``; :func:`rate_limit` refuses a kind without its setting at import.

The client address is ``request.client.host``. Behind a reverse proxy that is the proxy's address unless
uvicorn trusts it: uvicorn takes ``X-Forwarded-For`` from the addresses in ``--forwarded-allow-ips`` (or
``FORWARDED_ALLOW_IPS``; default 127.0.0.1). The counts live in each worker process: with N workers a client
may get up to N times the limit through.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from fastapi import Request
from limits import RateLimitItem
from limits.storage import MemoryStorage
from limits.strategies import MovingWindowRateLimiter

from .config import Settings, describe_rate
from .errors import ServiceError

#: The key of clients without an address (an ASGI server that gives none): they share one budget.
UNKNOWN_CLIENT = "unknown"


class RateLimited(ServiceError):
    """Too many creations from one address; ``retry_after`` whole seconds (>= 1) until one more is accepted."""

    status = 429

    def __init__(self, message: str, retry_after: int) -> None:
        super().__init__(message)
        self.retry_after = retry_after

    @property
    def headers(self) -> dict[str, str]:
        return {"Retry-After": str(self.retry_after)}


class RateLimiter:
    """The counts of one process: ``hit(kind, rate, address)`` per creation attempt."""

    def __init__(self) -> None:
        self._window = MovingWindowRateLimiter(MemoryStorage())

    def hit(self, kind: str, rate: RateLimitItem | None, address: str) -> None:
        """Count one ``kind`` from ``address``; over ``rate`` raise RateLimited (and count nothing)."""
        if rate is None:
            return
        if self._window.hit(rate, kind, address):
            return
        reset_at, _ = self._window.get_window_stats(rate, kind, address)
        retry = max(1, math.ceil(reset_at - time.time()))  # when the oldest counted attempt leaves the window
        raise RateLimited(
            f"too many new {kind} from your address: at most {describe_rate(rate)} are accepted; "
            f"try again in {retry} s",
            retry,
        )


def client_address(request: Request) -> str:
    """The address the limits are counted by (see the module docstring for proxies)."""
    return request.client.host if request.client else UNKNOWN_CLIENT


def rate_limit(kind: str) -> Callable[[Request], None]:
    """A dependency counting one ``kind`` (``sessions``, ``scenarios``) against the setting ``rate_<kind>``."""
    setting = f"rate_{kind}"
    if setting not in Settings.model_fields:
        raise ValueError(f"no setting {setting!r} (TOURPREF_RATE_{kind.upper()}) for the rate limit of {kind!r}")

    def check(request: Request) -> None:
        """Count one attempt from the client's address; RateLimited over the limit."""
        state = request.app.state
        state.rate_limiter.hit(kind, getattr(state.settings, setting), client_address(request))

    check.__name__ = check.__qualname__ = f"limit_{kind}"  # readable in tracebacks
    return check


limit_sessions = rate_limit("sessions")
limit_scenarios = rate_limit("scenarios")
