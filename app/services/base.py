"""What every part of :class:`app.services.Service` shares: its settings, database, catalog and caches.

The service is one object whose methods are written by concept, one module each (scenarios, sessions, the
question-and-answer loop, results, admin); each part derives from :class:`ServiceBase`, which names the
state they share. :class:`app.services.Service` combines them and creates that state.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import numpy as np
from cachetools import LRUCache
from sqlalchemy.orm import Session, sessionmaker

from .. import maps
from ..catalog import Catalog
from ..config import Settings
from .prefetch import Prefetch

if TYPE_CHECKING:
    from collections.abc import Sequence

    from core.scenario import Scenario

    from ..models import AnswerRow, QueryRow, ScenarioRow, SessionRow, StudyRow
    from .results import Download
    from .sessions import SessionSettings
    from .studies import Computed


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

    if TYPE_CHECKING:
        # The methods one part calls on another (implemented in the module named beside each), declared here
        # so each part type-checks on its own; at run time :class:`app.services.Service` has them all.
        def scenario_row(self, scenario_id: str) -> ScenarioRow: ...  # .scenarios
        def basemap(self, row: ScenarioRow) -> maps.Basemap: ...  # .scenarios
        def default_budget(self, row: ScenarioRow) -> float: ...  # .scenarios
        def create_scenario(  # .scenarios
            self,
            data: Any,
            depot: Any,
            *,
            name: str | None = None,
            seed: int | None = None,
            travel: Any = None,
            margin_m: Any = None,
        ) -> ScenarioRow: ...
        def forget_scenario(self, scenario_id: str) -> None: ...  # .scenarios
        def scenario_file(self, row: ScenarioRow) -> Download: ...  # .scenarios
        def load(self, session_id: str) -> SessionRow: ...  # .sessions
        def check_settings(  # .sessions
            self,
            scenario_id: str,
            *,
            robots: int,
            questions: int,
            user_model: str,
            budgets: Sequence[float] | None = None,
            method: str | None = None,
            solver: str | None = None,
        ) -> SessionSettings: ...
        def plan_ahead(self, c: SessionSettings) -> None: ...  # .sessions
        def create_session(  # .sessions
            self,
            scenario_id: str,
            *,
            robots: int,
            questions: int,
            user_model: str,
            budgets: Sequence[float] | None = None,
            method: str | None = None,
            solver: str | None = None,
            seed: int | None = None,
            label: str | None = None,
            study_id: str | None = None,
        ) -> tuple[SessionRow, str]: ...
        def scenario_of(self, sess: SessionRow) -> Scenario: ...  # .sessions
        def answers(self, sess: SessionRow, *, include_undone: bool = False) -> list[AnswerRow]: ...  # .sessions
        def question_maps(self, sess: SessionRow, q: QueryRow) -> dict[str, maps.MapParts]: ...  # .loop
        def weights(self, sess: SessionRow) -> np.ndarray: ...  # .results
        def study_maps(self, study: StudyRow) -> tuple[Computed, dict[str, maps.MapParts]]: ...  # .studies
        def result(self, sess: SessionRow) -> dict[str, Any]: ...  # .results
