"""The start page's drawing form: regions drawn on the map, the depot (and each robot's own start and end)
placed, per-robot budgets set, and a session started on the drawing in one post.

The page's script (``static/draw.js``) sends the drawing as the GeoJSON ``POST /api/v1/scenarios`` takes (a
FeatureCollection with ``depot``; robots' own points as Point features with ``role`` and ``robot``), so it is
checked and stored like an upload. A refused drawing comes back on the start page with the message and the
drawing, to be corrected.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Form, Request
from fastapi.responses import RedirectResponse, Response

from ..errors import BadInput, ServiceError
from ..ratelimit import limit_scenarios, limit_sessions
from ..services.scenarios import parse_json
from .deps import SessionsDep
from .pages import _error_headers, _owner, _render, _set_owner_cookie, _set_session_cookie, _start_context

router = APIRouter(include_in_schema=False)

#: The largest drawing accepted (the form's GeoJSON text): far above any drawing by hand.
MAX_DRAWING_CHARS = 1_000_000


def _budgets(texts: list[str], robots: int) -> list[float] | None:
    """Per-robot budgets in km from the form: all empty (the paper's rule for each), else one for every robot."""
    if len(texts) != robots:
        raise BadInput(f"{len(texts)} budgets for {robots} robots: give each robot a budget, or leave all empty")
    if not any(t.strip() for t in texts):
        return None
    out = []
    for k, text in enumerate(texts, start=1):
        try:
            out.append(float(text) * 1000.0)
        except ValueError:
            raise BadInput(f"robot {k}: the budget must be a number of km (or leave every budget empty)") from None
    return out


@router.post("/draw")
def start_drawn(
    request: Request,
    sessions: SessionsDep,
    geojson: str = Form(""),
    name: str = Form(""),
    robots: str = Form("1"),
    budget_km: Annotated[list[str] | None, Form()] = None,
    questions: str = Form("10"),
    user_model: str = Form("noisy"),
    travel: str = Form(""),
) -> Response:
    budget_km = budget_km or []
    owner = _owner(request)
    form = {
        "geojson": geojson,
        "name": name,
        "budget_km": budget_km,
        "questions": questions,
        "user_model": user_model,
        "travel": travel,
    }
    try:
        limit_sessions(request)  # over either limit, nothing else is looked at
        limit_scenarios(request)
        if not geojson.strip():
            raise BadInput("draw at least one region: click 'Draw a region', click its corners, then 'Finish'")
        if len(geojson) > MAX_DRAWING_CHARS:
            raise BadInput(f"the drawing is larger than {MAX_DRAWING_CHARS} characters")
        if len(name) > 200:
            raise BadInput("the name may have at most 200 characters")
        try:
            n_robots, n_questions = int(robots), int(questions)
        except ValueError:
            raise BadInput("robots and questions must be whole numbers") from None
        sess, token = sessions.create_drawn_session(
            parse_json(geojson.encode("utf-8", "surrogatepass"), "drawing"),
            name=name.strip() or None,
            robots=n_robots,
            budgets=_budgets(budget_km, n_robots),
            questions=n_questions,
            user_model=user_model,
            travel=travel or None,  # without the form's choice, the drawing's own, else water
            owner=owner,
        )
    except ServiceError as exc:
        ctx = _start_context(request, draw_error=exc.message, draw_form=form)
        return _render(request, "start.html", status=exc.status, headers=_error_headers(exc), **ctx)
    resp = RedirectResponse(f"/s/{sess.id}", status_code=303)
    _set_session_cookie(resp, sess.id, token)
    _set_owner_cookie(resp, owner)  # the drawing is this browser's: listed on its start page
    return resp
