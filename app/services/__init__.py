"""Sessions and scenarios on one database: the app's only caller of the learning loop in :mod:`core.learning`.

Routes stay thin and call :class:`Service`; it turns database rows into core objects and back, and builds
what the pages and exports show. One instance per app; it holds no session state, so any worker, before or
after a restart, serves any session. Its methods are written by concept, one module each:

* :mod:`.scenarios`: built-in rows, uploads, what the scenario list shows;
* :mod:`.sessions`: starting a session, its token, loading it;
* :mod:`.loop`: the current question, answers and undo (compare-and-set on the session's revision);
* :mod:`.results`: the learned estimate, the result and a session's files;
* :mod:`.views`: what the question and result pages show;
* :mod:`.export`: the admin token and the export of every session;
* :mod:`.studies`: studies (one join link for many sessions), the group's plans and their files;

with :mod:`.pairs` (a proposal's two options) and :mod:`.prefetch` (next queries computed ahead). The errors
a service raises are :mod:`app.errors`'.
"""

from __future__ import annotations

import threading

from cachetools import LRUCache
from sqlalchemy.orm import Session, sessionmaker

from ..catalog import Catalog
from ..config import Settings
from .export import Admin
from .loop import RENDERED_CACHE_BYTES, Loop
from .pairs import maps_nbytes
from .prefetch import Prefetch
from .results import ESTIMATE_CACHE_SIZE, Results
from .scenarios import Scenarios
from .sessions import Sessions
from .studies import Studies
from .views import Views


class Service(Scenarios, Sessions, Loop, Results, Views, Admin, Studies):
    """Sessions and scenarios on one database. One instance per app; holds no session state."""

    def __init__(self, settings: Settings, factory: sessionmaker[Session], catalog: Catalog | None = None) -> None:
        self.settings = settings
        self.factory = factory
        self.catalog = catalog or Catalog(
            load_geojson=self._scenario_geojson,
            load_land=self._scenario_land,
            load_water=self._scenario_water,
            keep_water=self._keep_water,
        )
        self.prefetch = Prefetch(settings.prefetch)
        self._rendered = LRUCache(RENDERED_CACHE_BYTES, getsizeof=maps_nbytes)
        self._cache_lock = threading.Lock()
        self._estimates = LRUCache(ESTIMATE_CACHE_SIZE)
        self._studies = {}
        self._study_lock = threading.Lock()
