"""What every part of :class:`app.services.Service` shares: its settings, database, catalog and caches.

The service is one object whose methods are written by concept, one module each (scenarios, sessions, the
question-and-answer loop, results, admin); each part derives from :class:`ServiceBase`, which names the
state they share. :class:`app.services.Service` combines them and creates that state.
"""

from __future__ import annotations

import threading

import numpy as np
from cachetools import LRUCache
from sqlalchemy.orm import Session, sessionmaker

from .. import maps
from ..catalog import Catalog
from ..config import Settings
from .prefetch import Prefetch


class ServiceBase:
    """The state of a service (created by :class:`app.services.Service`); holds no session state."""

    settings: Settings
    factory: sessionmaker[Session]
    catalog: Catalog
    prefetch: Prefetch
    #: Rendered maps by query id (:mod:`app.services.loop`).
    _rendered: LRUCache[str, dict[str, maps.MapParts]]
    #: Learned estimates by (session id, revision) (:mod:`app.services.results`).
    _estimates: LRUCache[tuple[str, int], np.ndarray]
    #: cachetools LRUs are not thread-safe (a lookup reorders them): every access to either holds this lock.
    _cache_lock: threading.Lock
