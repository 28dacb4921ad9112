"""What a route depends on: the one service of the app's :class:`~app.services.Services` it calls.

Each handler names the service of its concept (``loop: LoopDep``) and calls that one; a page's helpers that
every page of a kind shares (the session from its cookie, the admin check, the start page a refused form
comes back to) take the request and read what they need through :func:`services`.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from ..services import Services
from ..services.export import Admin
from ..services.loop import Loop
from ..services.results import Results
from ..services.scenarios import Scenarios
from ..services.sessions import Sessions
from ..services.studies import Studies
from ..services.views import Views


def services(request: Request) -> Services:
    """The app's services, built once by :func:`app.main.create_app`."""
    return request.app.state.services


def get_scenarios(request: Request) -> Scenarios:
    return services(request).scenarios


def get_sessions(request: Request) -> Sessions:
    return services(request).sessions


def get_loop(request: Request) -> Loop:
    return services(request).loop


def get_results(request: Request) -> Results:
    return services(request).results


def get_admin(request: Request) -> Admin:
    return services(request).admin


def get_studies(request: Request) -> Studies:
    return services(request).studies


def get_views(request: Request) -> Views:
    return services(request).views


ScenariosDep = Annotated[Scenarios, Depends(get_scenarios)]
SessionsDep = Annotated[Sessions, Depends(get_sessions)]
LoopDep = Annotated[Loop, Depends(get_loop)]
ResultsDep = Annotated[Results, Depends(get_results)]
AdminDep = Annotated[Admin, Depends(get_admin)]
StudiesDep = Annotated[Studies, Depends(get_studies)]
ViewsDep = Annotated[Views, Depends(get_views)]
