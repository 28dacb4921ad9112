"""Settings from the environment (documented in the README and docs/app.md).

===========================  =========================================  ===============================================
variable                     default                                    meaning
===========================  =========================================  ===============================================
``TOURPREF_DATA_DIR``        ``./data`` under the working directory     where the SQLite file lives
``TOURPREF_DATABASE_URL``    ``sqlite:///<data dir>/tourpref.sqlite3``  any SQLAlchemy URL (SQLite or PostgreSQL)
``TOURPREF_ADMIN_TOKEN``     unset: admin disabled                      bearer token of ``/api/v1/admin/*``
``TOURPREF_MAP_TILES``       ``none`` (land drawn offline)              an ``xyzservices`` tile provider name (online)
``TOURPREF_MAX_UPLOAD``      ``8000000`` (bytes)                        largest accepted scenario upload
``TOURPREF_SOLVER``          ``local``                                  GTOP solver of new sessions
``TOURPREF_PREFETCH``        ``1``                                      ``0``: no next queries computed ahead
``TOURPREF_HOST``            ``127.0.0.1``                              address ``tourpref serve`` binds
``TOURPREF_PORT``            ``8000``                                   port ``tourpref serve`` binds (1..65535)
``TOURPREF_RATE_SESSIONS``   ``120/minute``                             new sessions per client address and process
``TOURPREF_RATE_SCENARIOS``  ``60/minute``                              scenario uploads per client address and process
``TOURPREF_READY_DELAY``     ``0`` (seconds)                            a server's extra wait before it is ready (tests)
``TOURPREF_PUBLIC_URL``      unset: the address the request came to     base of study join links and their QR codes
===========================  =========================================  ===============================================

Settings are read once into a frozen :class:`Settings`; the app never reads the environment after start.
``Settings.from_env`` is the one place the environment is read; ``Settings(...)`` with keyword arguments takes
exactly those values and the defaults, so a test's settings are the same whatever the shell around it exports.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any
from urllib.parse import urlsplit

import limits
from limits import RateLimitItem
from pydantic import Field, PlainValidator, ValidationError, field_validator, model_validator
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails
from pydantic_settings import BaseSettings, EnvSettingsSource, PydanticBaseSettingsSource, SettingsConfigDict
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError

#: The project root: templates/, static/, migrations/ and alembic.ini sit here (next to app/).
ROOT = Path(__file__).resolve().parent.parent


#: Caps on uploaded scenarios, checked before any geometry work (bounded computation). 500 regions is three
#: times the whole GBR Green Zones file (161 zones, 46 000 coordinates); docs/app.md gives the question time.
MAX_REGIONS = 500
MAX_COORDINATES = 250_000
#: Observation vertices per upload: every Point / MultiPoint position is one, a polygon gets up to five. The
#: distance matrix grows with their square (2 500 vertices: 50 MB), so this bounds a scenario's memory.
MAX_VERTICES = 2_500
MAX_UPLOAD_BYTES = 8_000_000
#: Caps on what a session may ask for (the API's schema states them too).
MAX_ROBOTS = 8
#: Robots of a session that names none (the API's default and the forms' first value).
DEFAULT_ROBOTS = 2
MAX_QUESTIONS = 100
#: Longest budget a robot may have, in metres: twice round the Earth (larger is a typo, not a survey).
MAX_BUDGET_M = 80_000_000.0

ENV_PREFIX = "TOURPREF_"

#: Rate limits per client address (app/ratelimit.py). 120 new sessions a minute lets a workshop of 50 behind
#: one NAT address all start within the same minute, twice over (a second tab, a retry), and the load
#: benchmark's 50 users start theirs at once; 60 uploads a minute lets each of them upload a map of their own.
#: A script in a loop is stopped within a second or two either way.
DEFAULT_RATE_SESSIONS = "120/minute"
DEFAULT_RATE_SCENARIOS = "60/minute"
#: Spellings of "no limit" in a TOURPREF_RATE_* variable.
RATE_OFF = ("0", "off", "none")
RATE_EXPECTED = "a rate such as 120/minute or 10 per second (0 or off: no limit)"

#: Fields that are not settings of the environment: fixed caps, only ever set by keyword (in tests).
NOT_FROM_ENV = frozenset({"max_regions", "max_coordinates", "max_vertices", "max_robots", "max_questions"})

#: What a good value of each variable looks like, for the one-line errors of :meth:`Settings.from_env`.
EXPECTED = {
    "data_dir": "a folder path",
    "max_upload_bytes": "a number of bytes, at least 1000",
    "prefetch": "0 or 1 (or true/false, yes/no, on/off)",
    "port": "an integer in 1..65535",
    "host": "an address to bind, such as 127.0.0.1 or 0.0.0.0",
    "ready_delay": "a number of seconds in 0..600",
    "public_url": "an absolute http(s) URL such as https://tourpref.example.org",
}


class SettingsError(ValueError):
    """A setting in the environment has a value the app cannot use; the message names the variable."""


class _MappingEnvSource(EnvSettingsSource):
    """pydantic-settings' environment source, reading a given mapping instead of ``os.environ``.

    ``_load_env_vars`` is the hook pydantic-settings itself overrides for ``.env`` files; the prefix, the
    aliases and the conversion of each value stay the library's own.
    """

    def __init__(self, settings_cls: type[BaseSettings], environ: Mapping[str, str]) -> None:
        self._environ = environ
        super().__init__(settings_cls)

    def _load_env_vars(self) -> Mapping[str, str | None]:
        # As the library prepares os.environ: names folded to lower case, empty values dropped (env_ignore_empty).
        return {
            (k if self.case_sensitive else k.lower()): v
            for k, v in self._environ.items()
            if not (self.env_ignore_empty and v == "")
        }

    def get_field_value(self, field: FieldInfo, field_name: str) -> tuple[Any, str, bool]:
        if field_name in NOT_FROM_ENV:
            return None, field_name, False
        return super().get_field_value(field, field_name)


def parse_rate(value: object) -> RateLimitItem | None:
    """A rate-limit setting: one rate in the notation of ``limits.parse`` (``120/minute``, ``10 per 5 seconds``),
    or ``0``/``off``/``none`` for no limit (None)."""
    if value is None or isinstance(value, RateLimitItem):
        return value
    text = value.strip() if isinstance(value, str) else ""
    if text.lower() in RATE_OFF and text:
        return None
    # limits.parse reads only the first of "1/second;100/minute": refuse the rest rather than ignore it.
    if not text or any(sep in text for sep in ",;|"):
        raise ValueError(RATE_EXPECTED)
    try:
        rate = limits.parse(text)
    except ValueError:
        raise ValueError(RATE_EXPECTED) from None
    if rate.amount < 1:  # "0/minute" would refuse everything; "0" or "off" is how to say "no limit"
        raise ValueError(RATE_EXPECTED)
    return rate


def describe_rate(rate: RateLimitItem | None) -> str:
    """``3 per minute``, ``10 per 5 seconds``, or ``off``: for messages, docs and the settings repr."""
    if rate is None:
        return "off"
    unit = rate.GRANULARITY.name
    return f"{rate.amount} per {unit}" if rate.multiples == 1 else f"{rate.amount} per {rate.multiples} {unit}s"


#: A rate-limit field: parsed when the settings are built, so a bad value stops the start, not a request.
Rate = Annotated[RateLimitItem | None, PlainValidator(parse_rate)]


def _absolute(path: Path) -> Path:
    """A relative data folder is taken relative to the working directory at start, as the README says."""
    return path if path.is_absolute() else Path.cwd() / path


class Settings(BaseSettings):
    """The app's settings; built by :meth:`from_env` (the environment) or with keyword arguments (tests)."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX,
        env_ignore_empty=True,  # an exported but empty variable means "unset" (TOURPREF_ADMIN_TOKEN=: admin off)
        frozen=True,
        extra="forbid",  # a misspelt keyword in a test is an error, not a silently ignored setting
        populate_by_name=True,  # max_upload_bytes= works as a keyword beside its variable TOURPREF_MAX_UPLOAD
    )

    data_dir: Path = Field(Path("data"), validate_default=True)
    #: Derived from ``data_dir`` when not given (see ``_default_database_url``).
    database_url: str = ""
    admin_token: str | None = None
    map_tiles: str | None = None
    max_upload_bytes: int = Field(MAX_UPLOAD_BYTES, ge=1000, validation_alias="TOURPREF_MAX_UPLOAD")
    #: The fast mode (the paper's greedy, then one local-search descent): the planner the experiments' learners
    #: use, fast enough to plan every candidate of a question (solve times: docs/benchmarks.md); ``greedy``
    #: (Algorithm 1 alone) and the others are a session option.
    solver: str = "local"
    #: Compute both possible next queries while a question is shown (app.services.prefetch.Prefetch).
    prefetch: bool = True
    #: Where ``tourpref serve`` listens (its ``--host``/``--port`` flags override these).
    host: str = Field("127.0.0.1", min_length=1)
    port: int = Field(8000, ge=1, le=65535)
    #: New sessions (API and start form) and scenario uploads (API and upload form) per client address, per
    #: process (app/ratelimit.py); None: no limit.
    rate_sessions: Rate = Field(DEFAULT_RATE_SESSIONS, validate_default=True)
    rate_scenarios: Rate = Field(DEFAULT_RATE_SCENARIOS, validate_default=True)
    #: Seconds a server (``create_app(background=True)``) stays "starting" (503 + Retry-After) after its kernels
    #: are loaded: a test's way to hold that window open without a fresh cache. 0 in production.
    ready_delay: float = Field(0.0, ge=0.0, le=600.0)
    #: The address participants reach the app at (``https://tourpref.example.org``, a path prefix allowed; no
    #: trailing slash): the base of study join links and QR codes. None: the address the admin's request used.
    public_url: str | None = None
    max_regions: int = MAX_REGIONS
    max_coordinates: int = MAX_COORDINATES
    max_vertices: int = MAX_VERTICES
    #: Caps on what a session may ask for.
    max_robots: int = MAX_ROBOTS
    max_questions: int = MAX_QUESTIONS

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        # Keyword arguments only: the environment is read by from_env alone (see the module docstring).
        return (init_settings,)

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Settings:
        """The settings of ``environ`` (default: ``os.environ``).

        A bad value raises :class:`SettingsError` with one line per bad variable, naming it and its value.
        """
        source = _MappingEnvSource(cls, os.environ if environ is None else environ)
        try:
            return cls(**source())
        except ValidationError as exc:
            raise SettingsError("\n".join(_explain(e) for e in exc.errors())) from None

    # -- validation ------------------------------------------------------------------------------------------
    @model_validator(mode="before")
    @classmethod
    def _default_database_url(cls, data: Any) -> Any:
        """Without a database URL, the SQLite file in the data folder."""
        if isinstance(data, dict) and not data.get("database_url"):
            raw = data.get("data_dir") or "data"
            if isinstance(raw, (str, Path)):  # anything else is refused by the data_dir field itself
                data = {**data, "database_url": f"sqlite:///{_absolute(Path(raw)) / 'tourpref.sqlite3'}"}
        return data

    @field_validator("data_dir")
    @classmethod
    def _data_dir_absolute(cls, value: Path) -> Path:
        return _absolute(value)

    @field_validator("database_url")
    @classmethod
    def _database_url_parses(cls, value: str) -> str:
        try:
            make_url(value)
        except ArgumentError:
            raise ValueError("not a database URL") from None
        return value

    @field_validator("admin_token")
    @classmethod
    def _empty_token_disables(cls, value: str | None) -> str | None:
        return value or None

    @field_validator("public_url")
    @classmethod
    def _absolute_http_url(cls, value: str | None) -> str | None:
        if value is None or not value.strip():
            return None
        parts = urlsplit(value.strip())
        if parts.scheme not in ("http", "https") or not parts.hostname or parts.query or parts.fragment:
            raise ValueError(EXPECTED["public_url"])
        return value.strip().rstrip("/")

    @field_validator("map_tiles")
    @classmethod
    def _known_tiles(cls, value: str | None) -> str | None:
        if not value or value.lower() == "none":
            return None
        from .maps import tile_provider  # here, not at import: migrations/env.py imports this module

        tile_provider(value)  # an unknown name, or one that needs an API key, stops the start naming it
        return value

    @field_validator("solver")
    @classmethod
    def _known_solver(cls, value: str) -> str:
        from core.planning import INTERACTIVE  # here, not at import: migrations/env.py imports this module

        if value not in INTERACTIVE:  # the solvers a session may plan with (exact is a small-instance reference)
            raise ValueError(f"one of {sorted(INTERACTIVE)}")
        return value

    @field_validator("prefetch", mode="before")
    @classmethod
    def _strip_flag(cls, value: Any) -> Any:
        return value.strip() if isinstance(value, str) else value

    # -- use -------------------------------------------------------------------------------------------------
    @property
    def is_sqlite(self) -> bool:
        return self.database_url.startswith("sqlite")

    def __repr__(self) -> str:  # never print the admin token or the database password
        parts = []
        for name in type(self).model_fields:
            if name == "admin_token":
                parts.append(f"admin_token={'set' if self.admin_token else 'unset'}")
            elif name == "database_url":
                parts.append(f"database_url={make_url(self.database_url).render_as_string(hide_password=True)!r}")
            elif name.startswith("rate_"):
                parts.append(f"{name}={describe_rate(getattr(self, name))!r}")
            elif name not in NOT_FROM_ENV:
                value = getattr(self, name)
                parts.append(f"{name}={str(value) if isinstance(value, Path) else value!r}")
        return f"Settings({', '.join(parts)})"

    __str__ = __repr__  # pydantic's own str() would list every field, the token too


def env_name(field: str) -> str:
    """The environment variable of a Settings field (``max_upload_bytes`` -> ``TOURPREF_MAX_UPLOAD``)."""
    info = Settings.model_fields.get(field)
    alias = info.validation_alias if info is not None else None
    return alias if isinstance(alias, str) else ENV_PREFIX + field.upper()


def _explain(error: ErrorDetails) -> str:
    """One line for one pydantic error: the variable, what it must be, and the value it had."""
    key = str(error["loc"][0]) if error["loc"] else ""
    # pydantic reports a field by its alias when the value came in under it (TOURPREF_MAX_UPLOAD).
    field = next((f for f in Settings.model_fields if env_name(f) == key), key)
    name = env_name(field)
    if name == env_name("database_url"):
        # The value is not repeated: a URL that does not parse may still hold a password.
        return (
            f"{name} must be a SQLAlchemy database URL such as sqlite:////path/to/file.sqlite3 or "
            f"postgresql+psycopg://user:password@host/db (the value given is not shown: it may hold a password)"
        )
    if name == env_name("admin_token"):
        return f"{name} must be text"
    if error["type"] == "extra_forbidden":
        return f"{key!r} is not a setting"
    if error["type"] == "value_error":
        expected = str(error.get("ctx", {}).get("error", error["msg"]))
    else:
        expected = EXPECTED.get(field, error["msg"].lower())
    return f"{name} must be {expected}, got {error['input']!r}"
