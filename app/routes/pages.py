"""The HTML pages: start, question, result, resume and admin. Thin: forms in, :mod:`app.services` calls, templates out.

The study pages (join link, QR code, dashboard) are in :mod:`.studies`.

A browser holds a session's token in an HttpOnly cookie scoped to the session's URL (``/s/<id>``), set when the
session starts, so the session URL resumes where it stopped. Another browser resumes by entering the session
key (shown on the pages) once. Forms post and redirect (303), so a reload never answers twice; a stale form
(a double click, an old tab) gets the 409 of the service and a notice on the current question instead.
A browser's uploads and drawings are its own (app/services/owners.py): the first one sets a year-long HttpOnly
owner cookie (``tourpref_owner``, SameSite=Lax) that every later one reuses, and the start page lists the
built-ins, the published scenarios and the ones of this cookie. The start and upload forms count against the
same per-address rate limits as the API (app/ratelimit.py); over one, the start page comes back (429,
``Retry-After``) with the message and what was typed.
Every text is escaped by Jinja2's autoescape; map labels by :mod:`app.maps`.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Form, Request, UploadFile
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, RedirectResponse, Response

from core import learning, planning

from .. import geo
from ..config import DEFAULT_ROBOTS
from ..errors import BadInput, Conflict, ServiceError, TooLarge
from ..models import SessionRow
from ..ratelimit import RateLimited, limit_scenarios, limit_sessions
from ..services.export import EXPORT_MEDIA_TYPES
from ..services.results import DOWNLOADS, is_download
from ..services.scenarios import METHOD_FOR_USER_MODEL, Scenarios, parse_json
from ..services.tokens import OWNER_COOKIE, OWNER_COOKIE_MAX_AGE_S, access_of, owner_token
from ..services.types import Access
from .deps import AdminDep, LoopDep, ResultsDep, ScenariosDep, SessionsDep, ViewsDep, services
from .files import attachment
from .public import unreachable_warning

router = APIRouter(include_in_schema=False)

SESSION_COOKIE = "tourpref_session"
ADMIN_COOKIE = "tourpref_admin"

NOTICES = {
    "stale": "That answer was for a question that is no longer current (a double click, or another tab); "
    "nothing was recorded. Here is the current question.",
    "undone": "Your last answer or mark was taken back.",
    "nothing": "There is no answer or mark to undo.",
    "finished": "This session is finished.",
    "marked": "Your marks are noted: the plans below are the question asked again in their light.",
}


def _render(
    request: Request, name: str, status: int = 200, headers: dict[str, str] | None = None, **ctx: Any
) -> HTMLResponse:
    settings = request.app.state.settings
    ctx.setdefault("attribution", None)
    return request.app.state.templates.TemplateResponse(
        request, name, {"admin_enabled": bool(settings.admin_token), **ctx}, status_code=status, headers=headers
    )


def _error_headers(exc: ServiceError) -> dict[str, str] | None:
    """Retry-After on a rate-limited form, as on the API."""
    return exc.headers if isinstance(exc, RateLimited) else None


def _session(request: Request, session_id: str) -> SessionRow:
    return services(request).sessions.authenticate(session_id, request.cookies.get(SESSION_COOKIE))


#: What the resume and admin pages say when they cannot open what was asked, in words for a person (the API's
#: messages, which speak of headers, are for scripts). None: the page's own explanation is enough.
RESUME_MESSAGES = {
    401: None,  # this browser has no key for the session yet
    404: "That key does not open a session at this address. Check that the whole key was copied, and the address.",
}
ADMIN_MESSAGES = {
    401: None,  # not signed in yet
    403: "The admin page is switched off on this server. Whoever runs it can switch it on by setting an admin "
    "token (the TOURPREF_ADMIN_TOKEN setting) and restarting it.",
}


def _resume_page(request: Request, session_id: str, exc: ServiceError, **ctx: Any) -> HTMLResponse:
    message = RESUME_MESSAGES.get(exc.status, exc.message)
    return _render(request, "resume.html", status=exc.status, session_id=session_id, message=message, **ctx)


def _admin_page(request: Request, exc: ServiceError, *, tried: bool = False) -> HTMLResponse:
    """The admin sign-in (or, when admin is off, why not); ``tried``: a token was entered and is wrong."""
    message = "That admin token is not the one this server was given." if tried else ADMIN_MESSAGES.get(exc.status)
    disabled = not request.app.state.settings.admin_token
    return _render(request, "admin.html", status=exc.status, message=message, disabled=disabled, sessions=None)


def _set_session_cookie(response: Response, session_id: str, token: str) -> None:
    response.set_cookie(
        SESSION_COOKIE, token, path=f"/s/{session_id}", httponly=True, samesite="lax", max_age=60 * 60 * 24 * 365
    )


def _access(request: Request) -> Access:
    """Which scenarios this browser sees: the built-ins, the published ones and those of its owner cookie."""
    return access_of(request.cookies.get(OWNER_COOKIE))


def _owner(request: Request) -> str:
    """The owner token this browser's next upload or drawing is stored under (its cookie's, else a new one)."""
    return owner_token(request.cookies.get(OWNER_COOKIE))


def _set_owner_cookie(response: Response, token: str) -> None:
    response.set_cookie(OWNER_COOKIE, token, path="/", httponly=True, samesite="lax", max_age=OWNER_COOKIE_MAX_AGE_S)


# -- start page ----------------------------------------------------------------------------------------------
def _start_context(request: Request, **extra: Any) -> dict[str, Any]:
    """The start page (also as a refused form comes back to it): the scenarios this browser sees and the forms'
    choices."""
    service = services(request).scenarios
    settings = service.settings
    scenarios = [service.scenario_info(r) for r in service.list_scenarios(_access(request))]
    return {
        "scenarios": scenarios,
        "selected": request.query_params.get("scenario") or (scenarios[0]["id"] if scenarios else None),
        "methods": sorted(learning.GENERATORS),
        "solvers": sorted(planning.INTERACTIVE),
        "default_solver": settings.solver,
        "auto_methods": METHOD_FOR_USER_MODEL,
        "max_robots": settings.max_robots,
        "default_robots": DEFAULT_ROBOTS,
        "robot_colours": geo.ROBOT_COLOURS,
        "max_questions": settings.max_questions,
        "max_upload": settings.max_upload_bytes,
        "form": {},
        **extra,
    }


@router.get("/", response_class=HTMLResponse)
def start_page(request: Request, scenarios: ScenariosDep) -> HTMLResponse:
    return _render(request, "start.html", **_start_context(request), **_uploaded(request, scenarios))


def _uploaded(request: Request, scenarios: Scenarios) -> dict[str, Any]:
    """What the start page says of the scenario just uploaded (``?scenario=``): what was read from it, what
    placing it in water did, and a warning of points on land; nothing for a built-in or another's upload."""
    scenario_id = request.query_params.get("scenario")
    said: dict[str, Any] = {"uploaded": None, "placed": None, "land_warning": None}
    if not scenario_id:
        return said
    try:
        row = scenarios.scenario_row(scenario_id, _access(request))
    except ServiceError:
        return said
    return {
        "uploaded": scenarios.upload_summary(row),
        "placed": scenarios.placement(row),
        "land_warning": scenarios.land_warning(row),
    }


def _parse_budgets(text: str) -> list[float] | None:
    """Budgets in km from the form: empty (paper rule), one number for all robots, or one per robot."""
    text = text.strip()
    if not text:
        return None
    try:
        km = [float(x) for x in text.replace(";", ",").split(",") if x.strip()]
    except ValueError:
        raise BadInput(f"budget must be a number of km, or numbers separated by commas; got {text!r}") from None
    return [k * 1000.0 for k in km]


@router.post("/start")
def start_session(
    request: Request,
    sessions: SessionsDep,
    scenario_id: str = Form(...),
    robots: str = Form("2"),
    budget_km: str = Form(""),
    questions: str = Form("10"),
    user_model: str = Form("noisy"),
    method: str = Form(""),
    solver: str = Form(""),
    label: str = Form(""),
) -> Response:
    form = {
        "scenario_id": scenario_id,
        "robots": robots,
        "budget_km": budget_km,
        "questions": questions,
        "user_model": user_model,
        "method": method,
        "solver": solver,
        "label": label,
    }
    try:
        limit_sessions(request)  # first: over the limit, nothing else is looked at
        try:
            n_robots, n_questions = int(robots), int(questions)
        except ValueError:
            raise BadInput("robots and questions must be whole numbers") from None
        if len(label) > 200:
            raise BadInput("the note may have at most 200 characters")
        sess, token = sessions.create_session(
            scenario_id,
            robots=n_robots,
            questions=n_questions,
            user_model=user_model,
            budgets=_parse_budgets(budget_km),
            method=method or None,
            solver=solver or None,
            label=label.strip() or None,
            access=_access(request),
        )
    except ServiceError as exc:
        ctx = _start_context(request, error=exc.message, form=form)
        ctx["selected"] = scenario_id
        return _render(request, "start.html", status=exc.status, headers=_error_headers(exc), **ctx)
    resp = RedirectResponse(f"/s/{sess.id}", status_code=303)
    _set_session_cookie(resp, sess.id, token)
    return resp


@router.post("/upload")
async def upload_scenario(
    request: Request,
    scenarios: ScenariosDep,
    file: UploadFile,
    depot_lon: str = Form(""),
    depot_lat: str = Form(""),
    name: str = Form(""),
    travel: str = Form(""),
) -> Response:
    limit = scenarios.settings.max_upload_bytes
    owner = _owner(request)
    form = {"depot_lon": depot_lon, "depot_lat": depot_lat, "name": name, "travel": travel}
    try:
        limit_scenarios(request)
        declared = request.headers.get("content-length", "")
        if declared.isdigit() and int(declared) > limit + 100_000:  # the form fields' overhead on top
            raise TooLarge(f"the upload is larger than {limit} bytes")
        raw = await file.read(limit + 1)
        if len(raw) > limit:
            raise TooLarge(f"the file is larger than {limit} bytes")
        if not raw.strip():
            raise BadInput("the file is empty: choose a GeoJSON file of regions")
        data = parse_json(raw, "file")
        try:
            depot = [float(depot_lon), float(depot_lat)]
        except ValueError:
            raise BadInput("place the depot: longitude and latitude must be numbers (click the map)") from None
        # The form's choice; without one, the file's own ("travel" beside its features), else water.
        row = scenarios.create_scenario(
            data, depot, name=name.strip() or (file.filename or None), travel=travel or None, owner=owner
        )
    except ServiceError as exc:
        ctx = _start_context(request, upload_error=exc.message, upload_form=form)
        return _render(request, "start.html", status=exc.status, headers=_error_headers(exc), **ctx)
    resp = RedirectResponse(f"/?scenario={row.id}", status_code=303)
    _set_owner_cookie(resp, owner)
    return resp


def _open_session(request: Request, session_id: str) -> SessionRow | Response:
    """The session of a page request, or the resume page (asking for the key) when it cannot be opened."""
    try:
        return _session(request, session_id)
    except ServiceError as exc:
        return _resume_page(request, session_id, exc)


# -- question page -------------------------------------------------------------------------------------------
@router.get("/s/{session_id}", response_class=HTMLResponse)
def question_page(request: Request, session_id: str, views: ViewsDep, notice: str | None = None) -> Response:
    sess = _open_session(request, session_id)
    if isinstance(sess, Response):
        return sess
    page = views.question_page(sess)
    if page is None:  # the session is done
        return RedirectResponse(f"/s/{session_id}/result", status_code=303)
    return _render(
        request,
        "question.html",
        **page,
        notice=NOTICES.get(notice or ""),
        token=request.cookies.get(SESSION_COOKIE),
    )


@router.post("/s/{session_id}/answer")
def answer_form(
    request: Request, session_id: str, loop: LoopDep, query_id: str = Form(...), choice: str = Form(...)
) -> Response:
    sess = _open_session(request, session_id)
    if isinstance(sess, Response):
        return sess
    try:
        loop.answer(sess, query_id, choice)
    except Conflict:
        return RedirectResponse(f"/s/{session_id}?notice=stale", status_code=303)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    return RedirectResponse(f"/s/{session_id}", status_code=303)


@router.post("/s/{session_id}/marks")
def mark_form(
    request: Request, session_id: str, loop: LoopDep, region: str = Form(...), mark: str = Form(...)
) -> Response:
    """The marks form of templates/_marks.html, for a page without script: ``mark`` is a mark word or ``none``."""
    sess = _open_session(request, session_id)
    if isinstance(sess, Response):
        return sess
    try:
        if not region.isdigit():
            raise BadInput(f"region must be a region's index, got {region!r}")
        loop.mark(sess, int(region), None if mark == "none" else mark)
    except Conflict:
        return RedirectResponse(f"/s/{session_id}?notice=finished", status_code=303)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    return RedirectResponse(f"/s/{session_id}?notice=marked#marks", status_code=303)


@router.post("/s/{session_id}/undo")
def undo_form(request: Request, session_id: str, loop: LoopDep) -> Response:
    sess = _open_session(request, session_id)
    if isinstance(sess, Response):
        return sess
    try:
        loop.undo(sess)
    except Conflict:
        return RedirectResponse(f"/s/{session_id}?notice=nothing", status_code=303)
    return RedirectResponse(f"/s/{session_id}?notice=undone", status_code=303)


@router.post("/s/{session_id}/resume")
def resume_form(request: Request, session_id: str, sessions: SessionsDep, key: str = Form("")) -> Response:
    try:
        sessions.authenticate(session_id, key.strip())
    except ServiceError as exc:
        return _resume_page(request, session_id, exc)
    resp = RedirectResponse(f"/s/{session_id}", status_code=303)
    _set_session_cookie(resp, session_id, key.strip())
    return resp


# -- result page ---------------------------------------------------------------------------------------------
@router.get("/s/{session_id}/result", response_class=HTMLResponse)
def result_page(request: Request, session_id: str, views: ViewsDep) -> Response:
    sess = _open_session(request, session_id)
    if isinstance(sess, Response):
        return sess
    return _render(
        request,
        "result.html",
        session=sess,
        **views.result_view(sess),
        scenario_name=sess.scenario.name,
        attribution=sess.scenario.attribution,
        token=request.cookies.get(SESSION_COOKIE),
    )


@router.get("/s/{session_id}/download/{name}")
def download(request: Request, session_id: str, name: str, results: ResultsDep) -> Response:
    if not is_download(name):
        choices = f"{sorted(DOWNLOADS)} or robot-<k>.waypoints / robot-<k>.plan"
        return PlainTextResponse(f"no download named {name!r}; choose one of {choices}", status_code=404)
    sess = _open_session(request, session_id)
    if isinstance(sess, Response):
        return sess
    return attachment(results.session_file(sess, name))


# -- the land under the maps ---------------------------------------------------------------------------------
#: A scenario's land never changes once stored: browsers keep it a day, so every question reuses it.
LAND_MAX_AGE_S = 86400


@router.get("/land.geojson")
def land_of_view(scenarios: ScenariosDep, west: float, south: float, east: float, north: float) -> Response:
    """The land of a map view that shows no scenario yet (the start page's drawing and upload maps)."""
    try:
        feature = scenarios.view_land(west, south, east, north)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    return JSONResponse(
        feature, media_type="application/geo+json", headers={"Cache-Control": f"public, max-age={LAND_MAX_AGE_S}"}
    )


@router.get("/land/{scenario_id}.geojson")
def land_file(scenario_id: str, scenarios: ScenariosDep) -> Response:
    """The land drawn under a scenario's maps (GeoJSON geometry), fetched by every map of its pages."""
    try:
        row = scenarios.scenario_row(scenario_id)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    return JSONResponse(
        scenarios.land(row),
        media_type="application/geo+json",
        headers={"Cache-Control": f"public, max-age={LAND_MAX_AGE_S}"},
    )


# -- admin page ----------------------------------------------------------------------------------------------
def admin_context(request: Request, **extra: Any) -> dict[str, Any]:
    """The signed-in admin page (also as a refused study form comes back to it): every session, every study
    and the new-study form's choices."""
    settings = request.app.state.settings
    return {
        **services(request).views.admin_view(),
        "methods": sorted(learning.GENERATORS),
        "max_robots": settings.max_robots,
        "default_robots": DEFAULT_ROBOTS,
        "max_questions": settings.max_questions,
        "unreachable": unreachable_warning(request),
        "message": None,
        "disabled": False,
        "form": {},
        **extra,
    }


def _admin_refusal(request: Request) -> ServiceError | None:
    """Why the admin cookie does not open the admin pages (401 or 403), or None when it does."""
    try:
        services(request).admin.check_admin(request.cookies.get(ADMIN_COOKIE))
    except ServiceError as exc:
        return exc
    return None


@router.get("/admin", response_class=HTMLResponse)
def admin_page(request: Request) -> Response:
    if (exc := _admin_refusal(request)) is not None:
        return _admin_page(request, exc)
    return _render(request, "admin.html", **admin_context(request))


@router.post("/admin/login")
def admin_login(request: Request, admin: AdminDep, token: str = Form("")) -> Response:
    try:
        admin.check_admin(token.strip())
    except ServiceError as exc:
        return _admin_page(request, exc, tried=exc.status == 401)
    resp = RedirectResponse("/admin", status_code=303)
    resp.set_cookie(ADMIN_COOKIE, token.strip(), path="/admin", httponly=True, samesite="strict")
    return resp


@router.get("/admin/export.{fmt}")
def admin_export_page(request: Request, fmt: str, admin: AdminDep) -> Response:
    try:
        admin.check_admin(request.cookies.get(ADMIN_COOKIE))
    except ServiceError as exc:
        return _admin_page(request, exc)
    if fmt not in EXPORT_MEDIA_TYPES:
        return PlainTextResponse("export format must be json or csv", status_code=404)
    return attachment(admin.export_file(fmt))


@router.post("/admin/scenarios/{scenario_id}/publish")
def admin_publish_form(
    request: Request, scenario_id: str, scenarios: ScenariosDep, published: str = Form("")
) -> Response:
    """The admin page's publish and unpublish buttons (``published`` is ``true`` or ``false``)."""
    if (refusal := _admin_refusal(request)) is not None:
        return _admin_page(request, refusal)
    try:
        if published not in ("true", "false"):
            raise BadInput(f"published must be 'true' or 'false', got {published!r}")
        scenarios.set_published(scenario_id, published == "true")
    except ServiceError as exc:
        ctx = admin_context(request, scenario_error=exc.message)
        return _render(request, "admin.html", status=exc.status, **ctx)
    return RedirectResponse("/admin#scenarios", status_code=303)
