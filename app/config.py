"""Settings from the environment (documented in the README and docs/app.md).

=========================  =============================================  ==========================================
variable                   default                                        meaning
=========================  =============================================  ==========================================
``TOURPREF_DATA_DIR``      ``./data`` under the working directory         where the SQLite file lives
``TOURPREF_DATABASE_URL``  ``sqlite:///<data dir>/tourpref.sqlite3``      any SQLAlchemy URL (SQLite or PostgreSQL)
``TOURPREF_ADMIN_TOKEN``   unset: admin disabled                          bearer token of ``/api/v1/admin/*``
``TOURPREF_MAP_TILES``     ``none`` (works offline)                       a folium tile name or URL for a basemap
``TOURPREF_MAX_UPLOAD``    ``8000000`` (bytes)                            largest accepted scenario upload
``TOURPREF_SOLVER``        ``local``                                      GTOP solver of new sessions
``TOURPREF_PREFETCH``      ``1``                                          ``0``: no next queries computed ahead
=========================  =============================================  ==========================================

Settings are read once into a frozen :class:`Settings`; the app never reads the environment after start.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

#: The project root: templates/, static/, migrations/ and alembic.ini sit here (next to app/).
ROOT = Path(__file__).resolve().parent.parent


#: Caps on uploaded scenarios, checked before any geometry work (bounded computation). 500 regions is three
#: times the whole GBR Green Zones file (161 zones, 46 000 coordinates); docs/app.md gives the question time.
MAX_REGIONS = 500
MAX_COORDINATES = 250_000
MAX_UPLOAD_BYTES = 8_000_000
#: Caps on what a session may ask for (the API's schema states them too).
MAX_ROBOTS = 8
MAX_QUESTIONS = 100
#: Longest budget a robot may have, in metres: twice round the Earth (larger is a typo, not a survey).
MAX_BUDGET_M = 80_000_000.0


class SettingsError(ValueError):
    """A setting in the environment has a value the app cannot use; the message names the variable."""


@dataclass(frozen=True)
class Settings:
    data_dir: Path
    database_url: str
    admin_token: str | None = None
    map_tiles: str | None = None
    max_upload_bytes: int = MAX_UPLOAD_BYTES
    #: The fast mode (the paper's greedy, then one local-search descent): the planner the experiments' learners
    #: use, a few ms per plan on the 17 zones; ``greedy`` (Algorithm 1 alone) and the others are a session option.
    solver: str = "local"
    #: Compute both possible next queries while a question is shown (app.services.Prefetch).
    prefetch: bool = True
    max_regions: int = MAX_REGIONS
    max_coordinates: int = MAX_COORDINATES
    #: Caps on what a session may ask for.
    max_robots: int = MAX_ROBOTS
    max_questions: int = MAX_QUESTIONS

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> "Settings":
        env = os.environ if environ is None else environ
        data_dir = Path(env.get("TOURPREF_DATA_DIR") or "data")
        if not data_dir.is_absolute():
            data_dir = Path.cwd() / data_dir
        url = env.get("TOURPREF_DATABASE_URL") or f"sqlite:///{data_dir / 'tourpref.sqlite3'}"
        token = env.get("TOURPREF_ADMIN_TOKEN") or None
        tiles = env.get("TOURPREF_MAP_TILES") or None
        if tiles is not None and tiles.lower() == "none":
            tiles = None
        raw = env.get("TOURPREF_MAX_UPLOAD") or str(MAX_UPLOAD_BYTES)
        try:
            max_upload = int(raw)
        except ValueError:
            raise SettingsError(f"TOURPREF_MAX_UPLOAD must be a number of bytes, got {raw!r}") from None
        if max_upload < 1000:
            raise SettingsError(f"TOURPREF_MAX_UPLOAD must be at least 1000 bytes, got {max_upload}")
        solver = env.get("TOURPREF_SOLVER") or "local"
        from core.planning import INTERACTIVE

        if solver not in INTERACTIVE:
            raise SettingsError(f"TOURPREF_SOLVER={solver!r} is not a session solver; choose one of {sorted(INTERACTIVE)}")
        raw = (env.get("TOURPREF_PREFETCH") or "1").strip().lower()
        if raw not in ("0", "1", "true", "false", "yes", "no", "on", "off"):
            raise SettingsError(f"TOURPREF_PREFETCH must be 0 or 1, got {raw!r}")
        return cls(data_dir=data_dir, database_url=url, admin_token=token, map_tiles=tiles,
                   max_upload_bytes=max_upload, solver=solver, prefetch=raw in ("1", "true", "yes", "on"))

    @property
    def is_sqlite(self) -> bool:
        return self.database_url.startswith("sqlite")

    def __repr__(self) -> str:  # never print the admin token
        hidden = "set" if self.admin_token else "unset"
        return f"Settings(data_dir={str(self.data_dir)!r}, database_url={_redact(self.database_url)!r}, admin_token={hidden})"


def _redact(url: str) -> str:
    """A database URL without its password, for logs."""
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        cred, host = rest.rsplit("@", 1)
        user = cred.split(":", 1)[0]
        return f"{scheme}://{user}:***@{host}"
    return url
