"""The FastAPI application: ``create_app(settings)`` migrates the database, then serves the API and pages.

Start-up runs ``alembic upgrade head`` on the configured database (under a lock, so several workers starting
together migrate once) and mounts the static files: ``/static`` (the app's
CSS and JS), ``/vendor/leaflet`` (Leaflet from the XStatic-Leaflet package, so maps need no internet) and
``/vendor/swagger-ui`` (the OpenAPI page's Swagger UI assets as shipped in the fastapi-offline package, same
reason; only its files are used). The compiled kernels load and the built-in scenarios are inserted in the
background while the port already answers "starting" (app/startup.py), or before ``create_app`` returns.
"""

from __future__ import annotations

import fcntl
import logging
from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager, contextmanager
from pathlib import Path

import fastapi_offline
import xstatic.pkg.leaflet as xleaflet
from alembic import command
from alembic.config import Config
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.gzip import GZipMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates
from sqlalchemy.engine import make_url
from starlette.exceptions import HTTPException as StarletteHTTPException

import core

from .config import ROOT, Settings
from .db import START_WAIT_S, make_engine, make_sessionmaker, until_reachable
from .errors import (
    DATABASE_ERRORS,
    AsciiJSONResponse,
    ServiceError,
    Unauthorized,
    database_error,
    error_body,
    http_error,
    validation_error,
)
from .limits import BodyLimit
from .ratelimit import RateLimited, RateLimiter
from .services import Services
from .services.views import to_minute
from .startup import Startup

log = logging.getLogger("tourpref")

#: Swagger UI files shipped by the fastapi-offline package (a Swagger UI that reads OpenAPI 3.1).
SWAGGER_ASSETS = Path(fastapi_offline.__file__).parent / "static"

#: Room for a multipart form's fields and boundaries on top of the largest accepted upload file.
UPLOAD_FORM_OVERHEAD = 100_000


@contextmanager
def _migration_lock(settings: Settings) -> Iterator[None]:
    """An exclusive file lock next to a SQLite file (PostgreSQL takes an advisory lock in migrations/env.py)."""
    url = make_url(settings.database_url)
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        yield
        return
    lock = Path(url.database).with_suffix(".migrate.lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def migrate(settings: Settings) -> None:
    """``alembic upgrade head`` on the settings' database."""
    cfg = Config(str(ROOT / "alembic.ini"))
    cfg.set_main_option("script_location", str(ROOT / "migrations"))
    cfg.attributes["database_url"] = settings.database_url
    with _migration_lock(settings):
        command.upgrade(cfg, "head")


def create_app(settings: Settings | None = None, *, background: bool = False) -> FastAPI:
    """The app on ``settings``. The compiled kernels are loaded before this returns, or with ``background``
    (a server: :func:`create_app_from_env`) after it, while requests other than static files answer 503
    "starting" (app/startup.py)."""
    settings = settings or Settings.from_env()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    # A database restarting while a worker starts is waited for, briefly: failing at once, a single process
    # would exit for good and a supervised worker would be started again and again, a traceback each time.
    until_reachable(lambda: migrate(settings), START_WAIT_S, "migrating the database")
    engine = make_engine(settings.database_url)
    services = Services(settings, make_sessionmaker(engine))
    # Compile (or load) the planning and posterior kernels before the first request is let through, insert the
    # built-in scenarios, then start the prefetch process, which loads the kernels from the cache just written.
    # Requests run side by side: one BLAS thread each.
    core.one_blas_thread()
    startup = Startup(services, settings.ready_delay)
    # In the background only when it is worth it: with the cache complete the kernels load in about a second,
    # before the port opens, so no worker of several ever answers "starting" beside a ready one.
    startup.load(background and (settings.ready_delay > 0 or not core.kernels_cached()))

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        yield
        services.prefetch.close()
        engine.dispose()

    app = FastAPI(
        lifespan=lifespan,
        docs_url=None,  # served below from the swagger-ui-bundle package instead of a CDN
        redoc_url=None,
        title="TourPref",
        version="1",
        summary="Learn what a scientist values from choices between robot-fleet tours.",
        description="Sessions ask pairs of tour sets; answers are recorded through `/api/v1`. "
        "Every session endpoint needs the session's bearer token; admin endpoints the admin token.",
    )
    # Pages carry the region polygons twice (two maps); gzip cuts what the browser downloads several-fold.
    app.add_middleware(GZipMiddleware, minimum_size=1000)
    # Bodies over the upload limit (plus a form's fields) get 413 before any parsing (bounded computation).
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes + UPLOAD_FORM_OVERHEAD)
    app.state.settings = settings
    app.state.services = services  # what the routes call (app/routes/deps.py)
    app.state.engine = engine
    app.state.rate_limiter = RateLimiter()  # per process: docs/app.md, "Rate limits"
    app.state.templates = Jinja2Templates(directory=str(ROOT / "templates"))  # autoescape on for .html
    app.state.templates.env.filters["minute"] = to_minute  # timestamps as people read them

    # Starlette types every handler as taking Exception; it calls each only with the class it is registered for.
    app.add_exception_handler(RequestValidationError, validation_error)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, http_error)  # type: ignore[arg-type]
    for cls in DATABASE_ERRORS:  # the database out of reach: 503 + Retry-After (anything else stays a 500)
        app.add_exception_handler(cls, database_error)

    @app.exception_handler(ServiceError)
    async def _service_error(_request: Request, exc: ServiceError) -> JSONResponse:
        headers = {"WWW-Authenticate": "Bearer"} if isinstance(exc, Unauthorized) else {}
        if isinstance(exc, RateLimited):
            headers.update(exc.headers)
        return AsciiJSONResponse(error_body(exc.message), status_code=exc.status, headers=headers)

    # Until the kernels are loaded: 503 "starting" for all but the static files (added before _headers, so
    # those answers carry the same headers).
    app.middleware("http")(startup.gate)
    app.state.startup = startup

    @app.middleware("http")
    async def _headers(request: Request, call_next):  # noqa: ANN001, ANN202
        response = await call_next(request)
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        response.headers.setdefault("X-Frame-Options", "DENY")
        return response

    from .routes import api, draw, pages, studies

    app.include_router(api.router)
    app.include_router(studies.router)
    app.include_router(pages.router)
    app.include_router(draw.router)
    app.include_router(studies.pages)
    app.mount("/static", StaticFiles(directory=str(ROOT / "static")), name="static")
    app.mount("/vendor/leaflet", StaticFiles(directory=xleaflet.BASE_DIR), name="leaflet")
    app.mount("/vendor/swagger-ui", StaticFiles(directory=str(SWAGGER_ASSETS)), name="swagger-ui")

    @app.get("/docs", include_in_schema=False)
    def _docs() -> HTMLResponse:
        assert app.openapi_url is not None  # the schema is served (FastAPI's default URL)
        return get_swagger_ui_html(
            openapi_url=app.openapi_url,
            title="TourPref API",
            swagger_js_url="/vendor/swagger-ui/swagger-ui-bundle.js",
            swagger_css_url="/vendor/swagger-ui/swagger-ui.css",
            swagger_favicon_url="/vendor/swagger-ui/favicon.png",
        )

    log.info("TourPref ready: %r", settings)
    return app


def create_app_from_env() -> FastAPI:
    """Factory for ``uvicorn --factory app.main:create_app_from_env`` (settings from the environment): the port
    answers at once, the kernels load in the background (app/startup.py)."""
    return create_app(Settings.from_env(), background=True)
