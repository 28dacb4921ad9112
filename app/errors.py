"""Errors: the service's error types, one response shape for every 4xx, and responses that cannot fail themselves.

:class:`ServiceError` and its subclasses carry an HTTP status and a message for the person or script at fault;
the services, the database guard (:mod:`app.db`) and the rate limits raise them, and the app answers them.
Every error the API answers is :class:`app.schemas.Error`: ``{"detail": "<one readable line>", "errors": [...]}``,
where ``errors`` lists the fields at fault (``loc``, ``msg``, ``type``) when the request failed validation and is
empty otherwise. The same shape comes from request validation, from :class:`ServiceError` and from
Starlette's own errors (unknown path, wrong method), so a client parses one thing.

FastAPI's default 422 handler echoes the offending input, and Starlette encodes JSON as UTF-8 without
escaping: an input holding a lone surrogate (``"\\ud800"`` is valid JSON) makes the *error response* raise
``UnicodeEncodeError``, a 500; one holding ``Infinity`` cannot be written as strict JSON. These responses
escape everything outside ASCII, write non-finite numbers as strings and do not echo the input.

A database that cannot be reached (restarting, failing over, out of connections) is a 503 with ``Retry-After``
in the same shape, on pages as an HTML page (:func:`database_error`): the request did not complete, and the
client may send it again. Any other database error stays a 500.
"""

from __future__ import annotations

import html
import json
import logging
import math
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from sqlalchemy import exc as sa_exc
from starlette.exceptions import HTTPException as StarletteHTTPException

try:
    import psycopg
except ImportError:  # pragma: no cover - SQLite-only installs
    psycopg = None  # type: ignore[assignment]

log = logging.getLogger("tourpref")

#: Seconds a client is asked to wait before it tries again while the database cannot be reached.
DB_RETRY_AFTER_S = 2


class ServiceError(Exception):
    """An error with an HTTP status and a message for the person or script that caused it."""

    status = 400

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class BadInput(ServiceError):
    status = 422


class TooLarge(ServiceError):
    status = 413


class NotFound(ServiceError):
    status = 404


class Unauthorized(ServiceError):
    status = 401


class Conflict(ServiceError):
    status = 409


class AdminDisabled(ServiceError):
    status = 403


class AsciiJSONResponse(JSONResponse):
    """JSON with every non-ASCII character escaped (``\\uXXXX``), so any string encodes."""

    def render(self, content: Any) -> bytes:
        return json.dumps(
            _finite(content), ensure_ascii=True, allow_nan=False, separators=(",", ":"), default=str
        ).encode("ascii")


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities (echoed inputs) written as strings: strict JSON has no such numbers."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


#: How many field errors the one-line ``detail`` of a 422 names (all are in ``errors``).
DETAIL_ERRORS = 3


def error_body(detail: str, errors: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The body of every 4xx answer (:class:`app.schemas.Error`)."""
    return {"detail": detail, "errors": errors or []}


def _field_errors(exc: RequestValidationError) -> list[dict[str, Any]]:
    out = []
    for e in exc.errors():
        loc = [p if isinstance(p, int) else str(p) for p in e.get("loc", ())]
        out.append({"loc": loc, "msg": str(e.get("msg", "invalid")), "type": str(e.get("type", "value_error"))})
    return out


async def validation_error(_request: Request, exc: RequestValidationError) -> AsciiJSONResponse:
    """422 for a request that does not match its schema: every field at fault, and one line naming the first."""
    errors = _field_errors(exc)
    parts = [f"{'.'.join(map(str, e['loc'])) or 'request'}: {e['msg']}" for e in errors[:DETAIL_ERRORS]]
    more = f" (and {len(errors) - DETAIL_ERRORS} more)" if len(errors) > DETAIL_ERRORS else ""
    return AsciiJSONResponse(error_body("; ".join(parts) + more or "the request is not valid", errors), status_code=422)


def allowed_methods(request: Request) -> list[str]:
    """Every method some route serves at this request's path (Starlette's 405 names only the first route's)."""
    from starlette.routing import Match

    methods: set[str] = set()
    scope = {**request.scope, "method": "GET"}
    for route in request.app.router.routes:
        if getattr(route, "methods", None) and route.matches(scope)[0] != Match.NONE:
            methods |= route.methods
    return sorted(methods)


async def http_error(request: Request, exc: StarletteHTTPException) -> Response:
    """Starlette's errors (no such path 404, wrong method 405, an unreadable body) in the one error shape.

    A 405's ``Allow`` lists every method served at the path: a path with a GET and a POST route is two routes.

    FastAPI answers 400 "There was an error parsing the body" when a JSON body is not even text (bytes that
    are not UTF-8); that is malformed JSON like any other, so it is a 422 here, as the schema documents.
    """
    status = exc.status_code
    detail = str(exc.detail)
    if status == 400 and detail == "There was an error parsing the body":
        status, detail = 422, "the body is not valid JSON (it is not UTF-8 text)"
    headers = dict(exc.headers or {})
    if status == 405:
        headers["Allow"] = ", ".join(allowed_methods(request))
    if status < 400:
        return Response(status_code=status, headers=headers)
    return AsciiJSONResponse(error_body(detail), status_code=status, headers=headers)


#: The exception classes :func:`database_error` is registered for (it answers 503 only for those that
#: :func:`database_unavailable` says are the database being out of reach, and lets the rest be a 500).
DATABASE_ERRORS: tuple[type[Exception], ...] = (sa_exc.DBAPIError, sa_exc.TimeoutError) + (
    (psycopg.OperationalError, psycopg.InterfaceError) if psycopg is not None else ()
)


def database_unavailable(exc: BaseException) -> bool:
    """Whether ``exc`` says the database is out of reach rather than that the request is at fault.

    The pool's timeout (no connection free in time), a connection SQLAlchemy found dead and invalidated,
    and psycopg's ``OperationalError`` (connection refused or lost, the server shutting down or starting up,
    too many connections, a statement cancelled by the statement timeout) and ``InterfaceError`` (a closed
    connection) are; an integrity or programming error, or any SQLite error, is not.
    """
    if isinstance(exc, sa_exc.TimeoutError):
        return True
    cause: BaseException | None = exc
    if isinstance(exc, sa_exc.DBAPIError):
        if exc.connection_invalidated:
            return True
        cause = exc.orig
    return psycopg is not None and isinstance(cause, (psycopg.OperationalError, psycopg.InterfaceError))


UNAVAILABLE_MESSAGE = (
    f"TourPref cannot reach its database right now (it may be restarting); try again in {DB_RETRY_AFTER_S} s."
)


async def database_error(request: Request, exc: Exception) -> Response:
    """503 with ``Retry-After`` when the database is out of reach (:func:`database_unavailable`): JSON in the
    one error shape under ``/api/``, a page that reloads itself (a GET) elsewhere. Other errors are re-raised,
    a 500 as before. A write that failed this way was rolled back (``app.db.transaction``), so nothing of it
    is stored and nothing was acknowledged."""
    if not database_unavailable(exc):
        raise exc
    log.warning("database unavailable (%s %s): %s", request.method, request.url.path, type(exc).__name__)
    headers = {"Retry-After": str(DB_RETRY_AFTER_S), "Cache-Control": "no-store"}
    if request.url.path.startswith("/api/"):
        return AsciiJSONResponse(error_body(UNAVAILABLE_MESSAGE), status_code=503, headers=headers)
    refresh = f'<meta http-equiv="refresh" content="{DB_RETRY_AFTER_S}">' if request.method == "GET" else ""
    again = f"This page reloads itself in {DB_RETRY_AFTER_S} s." if refresh else "Go back and send it again."
    page = (
        f'<!doctype html><html lang="en"><head><meta charset="utf-8">{refresh}'
        "<title>TourPref is briefly unavailable</title></head>"
        f"<body><main><h1>TourPref is briefly unavailable</h1><p>{html.escape(UNAVAILABLE_MESSAGE)}</p>"
        f"<p>{again}</p></main></body></html>"
    )
    return HTMLResponse(page, status_code=503, headers=headers)
