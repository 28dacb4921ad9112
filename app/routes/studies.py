"""Studies over REST (``/api/v1/studies``) and their pages: the join link, its QR code and the admin's dashboard.

Thin, like :mod:`.api` and :mod:`.pages`: parse, authenticate, call :mod:`app.services.studies`. Creating,
reading, closing and the downloads need the admin token (bearer on the API, the admin cookie on the pages);
joining needs only the link and counts against the sessions rate limit, as starting a session does. The admin
token is checked before the study is looked up, so ids cannot be probed without it.
"""

from __future__ import annotations

import io
from typing import Annotated, Any, Literal

import segno
from fastapi import APIRouter, Depends, Form, Query, Request
from fastapi.responses import HTMLResponse, PlainTextResponse, RedirectResponse, Response

from .. import schemas
from ..errors import BadInput, ServiceError
from ..models import StudyRow
from ..ratelimit import limit_sessions
from ..services.sessions import session_summary
from ..services.studies import PLANS, STUDY_MEDIA_TYPES, Studies, study_summary
from .api import _SESSION, _SESSION_OPS, RobotQuery, _errors, _links, bearer, rate_limited
from .deps import StudiesDep, ViewsDep, services
from .files import attachment
from .pages import (
    _admin_page,
    _admin_refusal,
    _error_headers,
    _parse_budgets,
    _render,
    _set_session_cookie,
    admin_context,
)
from .public import public_base, unreachable_warning

router = APIRouter(prefix="/api/v1", generate_unique_id_function=lambda route: route.name, tags=["studies"])
pages = APIRouter(include_in_schema=False)

Token = Annotated[str | None, Depends(bearer)]

#: From a study to its admin operations: the same admin token as the request that created or read it.
_STUDY = {"study_id": "$response.body#/id", "header.authorization": "$request.header.authorization"}
_SAME_STUDY = {"study_id": "$request.path.study_id", "header.authorization": "$request.header.authorization"}


def links(request: Request, study: StudyRow) -> dict[str, str]:
    """The study's join link and QR code as absolute URLs (:func:`public_base`)."""
    base = public_base(request)
    return {"join_url": f"{base}/join/{study.id}", "qr_url": f"{base}/join/{study.id}/qr.png"}


def out(request: Request, studies: Studies, study: StudyRow) -> dict[str, Any]:
    return {**study_summary(study, studies.participants(study)), **links(request, study)}


def check_admin(request: Request, token: str | None) -> None:
    """401 or 403 unless ``token`` is the admin token. Called first in the route's body, not as a dependency:
    FastAPI runs dependencies before it validates the request, and a request that fails validation gets 422."""
    services(request).admin.check_admin(token)


@router.post(
    "/studies",
    status_code=201,
    response_model=schemas.StudyOut,
    responses={
        201: {
            "links": {
                **_links(_STUDY, GetStudy="get_study", CloseStudy="close_study", GetStudyFile="get_study_file"),
                "JoinStudy": {"operationId": "join_study", "parameters": {"study_id": "$response.body#/id"}},
            }
        },
        **_errors(401, 403, 404, 422),
    },
)
def create_study(body: schemas.StudyCreate, request: Request, studies: StudiesDep, token: Token) -> dict[str, Any]:
    """Create a study (admin token): the settings every participant's session gets, and its join link."""
    check_admin(request, token)
    study = studies.create_study(
        body.scenario_id,
        label=body.label,
        robots=body.robots,
        questions=body.questions,
        user_model=body.user_model,
        budgets=body.budgets,
        method=body.method,
    )
    return out(request, studies, study)


@router.get(
    "/studies/{study_id}",
    response_model=schemas.StudyDetail,
    responses={
        200: {"links": _links(_SAME_STUDY, GetStudyFile="get_study_file")},
        **_errors(401, 403, 404),
    },
)
def get_study(study_id: str, request: Request, studies: StudiesDep, token: Token) -> Response:
    """Every participant's progress, weights and shares, and the group's two plans (admin token)."""
    check_admin(request, token)
    study = studies.study_row(study_id)
    # Sent as encoded once per change (the schema documents it), not validated and encoded per view.
    return Response(studies.study_json(study, links(request, study)), media_type="application/json")


@router.post(
    "/studies/{study_id}/sessions",
    status_code=201,
    response_model=schemas.SessionCreated,
    responses={
        201: {"links": _links(_SESSION, **_SESSION_OPS)},
        **_errors(404, 409, 422),
        **rate_limited("TOURPREF_RATE_SESSIONS"),
    },
    dependencies=[Depends(limit_sessions)],
)
def join_study(study_id: str, studies: StudiesDep, body: schemas.StudyJoin | None = None) -> dict[str, Any]:
    """Join: a session of one's own with the study's settings (no token; 409 once the study is closed)."""
    sess, token = studies.join_study(study_id, label=body.label if body else None)
    return {**session_summary(sess), "token": token}


@router.post(
    "/studies/{study_id}/close",
    response_model=schemas.StudyOut,
    responses={200: {"links": _links(_SAME_STUDY, GetStudy="get_study")}, **_errors(401, 403, 404)},
)
def close_study(study_id: str, request: Request, studies: StudiesDep, token: Token) -> dict[str, Any]:
    """Refuse new participants from now on (admin token); sessions already started go on."""
    check_admin(request, token)
    return out(request, studies, studies.close_study(study_id))


_FILE_CONTENT = {
    "application/json": {
        "schema": {
            "type": "object",
            "description": "the study as GET /studies/{id} gives it (format=qgc-plan: a robot's QGroundControl plan)",
        }
    },
    "text/csv": {"schema": {"type": "string", "description": "a row per participant and weight, then the consensus"}},
    "application/geo+json": {"schema": {"type": "object", "description": "the plan's tours: a LineString per robot"}},
    "application/gpx+xml": {"schema": {"type": "string", "description": "GPX 1.1: waypoints and a route per robot"}},
    "text/plain": {"schema": {"type": "string", "description": "format=mavlink: a robot's QGC WPL 110 mission"}},
}


@router.get(
    "/studies/{study_id}/consensus",
    response_class=Response,
    responses={
        200: {"description": "the study or one of its plans as a file", "content": _FILE_CONTENT},
        **_errors(401, 403, 404, 409, 422),
    },
)
def get_study_file(
    study_id: str,
    request: Request,
    studies: StudiesDep,
    token: Token,
    format: Literal["json", "csv", "geojson", "gpx", "mavlink", "qgc-plan"] = Query("json"),  # noqa: A002
    plan: Literal["consensus", "fair"] = Query("consensus"),
    robot: int | None = RobotQuery,
) -> Response:
    """Downloads (admin token): JSON, CSV, a plan's tours as GeoJSON or GPX, or one robot's mission
    (``format=mavlink`` or ``qgc-plan`` with ``robot``); 409 before anyone answered."""
    check_admin(request, token)
    return attachment(studies.study_file(studies.study_row(study_id), format, plan, robot))


# -- pages -----------------------------------------------------------------------------------------------------
@pages.get("/join/{study_id}", response_class=HTMLResponse)
def join_page(request: Request, study_id: str, studies: StudiesDep) -> HTMLResponse:
    try:
        study = studies.study_row(study_id)
    except ServiceError as exc:
        return _render(request, "join.html", status=exc.status, study=None, message=exc.message)
    status = 409 if study.status != "open" else 200
    message = "This study is closed: it takes no new participants." if status == 409 else None
    return _render(request, "join.html", status=status, study=study, message=message)


@pages.post("/join/{study_id}")
def join_form(request: Request, study_id: str, studies: StudiesDep, label: str = Form("")) -> Response:
    try:
        limit_sessions(request)  # first: over the limit, nothing else is looked at
        if len(label) > 200:
            raise BadInput("your name or note may have at most 200 characters")
        sess, token = studies.join_study(study_id, label=label)
    except ServiceError as exc:
        study = None
        try:
            study = studies.study_row(study_id)
        except ServiceError:
            pass
        headers = _error_headers(exc)
        return _render(request, "join.html", status=exc.status, headers=headers, study=study, message=exc.message)
    resp = RedirectResponse(f"/s/{sess.id}", status_code=303)
    _set_session_cookie(resp, sess.id, token)
    return resp


@pages.get("/join/{study_id}/qr.png")
def join_qr(request: Request, study_id: str, studies: StudiesDep) -> Response:
    try:
        study = studies.study_row(study_id)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    buf = io.BytesIO()
    segno.make(links(request, study)["join_url"], error="m").save(buf, kind="png", scale=8, border=2)
    return Response(buf.getvalue(), media_type="image/png")


def _not_admin(request: Request) -> Response | None:
    """None when the admin cookie holds the admin token, else where the browser goes instead."""
    exc = _admin_refusal(request)
    if exc is None:
        return None
    # Not signed in: the admin sign-in; admin switched off: the page that says so, in words.
    return RedirectResponse("/admin", status_code=303) if exc.status == 401 else _admin_page(request, exc)


@pages.post("/admin/studies")
def create_study_form(
    request: Request,
    studies: StudiesDep,
    scenario_id: str = Form(...),
    label: str = Form(""),
    robots: str = Form("2"),
    questions: str = Form("10"),
    user_model: str = Form("noisy"),
    method: str = Form(""),
    budget_km: str = Form(""),
) -> Response:
    if (refused := _not_admin(request)) is not None:
        return refused
    form = {
        "scenario_id": scenario_id,
        "label": label,
        "robots": robots,
        "questions": questions,
        "user_model": user_model,
        "method": method,
        "budget_km": budget_km,
    }
    try:
        try:
            n_robots, n_questions = int(robots), int(questions)
        except ValueError:
            raise BadInput("robots and questions must be whole numbers") from None
        if len(label) > 200:
            raise BadInput("the label may have at most 200 characters")
        study = studies.create_study(
            scenario_id,
            label=label,
            robots=n_robots,
            questions=n_questions,
            user_model=user_model,
            budgets=_parse_budgets(budget_km),  # in km, as the start page takes them
            method=method or None,
        )
    except ServiceError as exc:
        return _render(
            request, "admin.html", status=exc.status, **admin_context(request, study_error=exc.message, form=form)
        )
    return RedirectResponse(f"/admin/studies/{study.id}", status_code=303)


@pages.get("/admin/studies/{study_id}", response_class=HTMLResponse)
def dashboard(request: Request, study_id: str, views: ViewsDep) -> Response:
    if (refused := _not_admin(request)) is not None:
        return refused
    try:
        page = views.study_page(study_id)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    return _render(
        request, "study.html", **page, links=links(request, page["study"]), unreachable=unreachable_warning(request)
    )


@pages.post("/admin/studies/{study_id}/close")
def close_form(request: Request, study_id: str, studies: StudiesDep) -> Response:
    if (refused := _not_admin(request)) is not None:
        return refused
    try:
        studies.close_study(study_id)
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
    return RedirectResponse(f"/admin/studies/{study_id}", status_code=303)


@pages.get("/admin/studies/{study_id}/consensus.{fmt}")
def download_form(
    request: Request, study_id: str, fmt: str, studies: StudiesDep, plan: str = "consensus", robot: str = ""
) -> Response:
    if (refused := _not_admin(request)) is not None:
        return refused
    if fmt not in STUDY_MEDIA_TYPES or plan not in PLANS:
        return PlainTextResponse(
            f"choose a format of {sorted(STUDY_MEDIA_TYPES)} and a plan of {list(PLANS)}", status_code=404
        )
    try:
        if robot and not robot.isdigit():
            raise BadInput(f"robot must be a robot's number (from 1), got {robot!r}")
        number = int(robot) if robot else None
        return attachment(studies.study_file(studies.study_row(study_id), fmt, plan, number))
    except ServiceError as exc:
        return PlainTextResponse(exc.message, status_code=exc.status)
