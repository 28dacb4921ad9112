"""What several services hand each other: a file to download, a session's checked settings, a study's view.

Each is defined here, not in the service that makes it, so the services that read it import this module and
not each other's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.scenario import Scenario

from .. import maps
from ..models import ScenarioRow


@dataclass(frozen=True)
class Access:
    """Which scenarios a caller may list, fetch and start sessions on: the built-ins, the published ones, the
    uploads stored under ``owner_hash`` (the hash of the caller's owner token) and, with ``everything``, all (the
    admin; a study's participants, whose study fixes its scenario; the services' own calls)."""

    owner_hash: str | None = None
    everything: bool = False


#: No check: the services' own calls (a study's join, a drawing's session on the drawing just stored).
TRUSTED = Access(everything=True)


@dataclass(frozen=True)
class Download:
    """A file to download: its text, its media type and the name it is saved under."""

    body: str
    media_type: str
    filename: str


@dataclass(frozen=True)
class SessionSettings:
    """A session's settings as checked and completed by :meth:`app.services.scenarios.Scenarios.check_settings`."""

    row: ScenarioRow
    robots: int
    budgets: list[float]
    questions: int
    user_model: str
    method: str
    solver: str
    scenario: Scenario


#: What a study's computed view was computed at: the study's status and every session's (id, revision, status).
Key = tuple[str, tuple[tuple[str, int, str], ...]]


@dataclass
class Computed:
    """A study's view at one key: the API's study body (without the per-request links) and its plans."""

    key: Key
    body: dict[str, Any]
    best: dict[tuple[str, int], float]  # R_p(T*_p) by (session id, revision)
    plans: dict[str, tuple[np.ndarray, ...]]
    maps: dict[str, maps.MapParts] = field(default_factory=dict)
    #: The API's answer as sent, by the study's links (they name the server as each request reached it).
    answers: dict[str, bytes] = field(default_factory=dict)
    #: What the dashboard lays out (:meth:`app.services.views.Views.study_view`), built on its first view.
    view: dict[str, Any] | None = None
