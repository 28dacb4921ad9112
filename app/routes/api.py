"""The REST API, versioned under ``/api/v1``. Thin: parse, authenticate, call :mod:`app.services`.

Every 4xx is :class:`app.schemas.Error` with the status of the :class:`~app.errors.ServiceError` raised, and
each operation documents every status it can return. The OpenAPI links say how a client walks a session: the
``id`` and ``token`` of ``POST /sessions`` open every session operation, ``query_id`` of ``GET .../query``
answers it, an upload's ``id`` starts sessions on it.

An upload is private to its ``owner_token`` (sent back as ``X-TourPref-Owner``; docs/app.md, "Who sees which
scenario"): the scenario routes and ``POST /sessions`` see the built-ins, the published uploads and the
caller's own, and answer 404 for another's, as for an unknown id. The admin publishes one (``/admin/scenarios``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Cookie, Depends, Header, Path, Query, Request
from fastapi.responses import JSONResponse, Response

from .. import schemas
from ..config import MAX_REGIONS, MAX_ROBOTS
from ..errors import BadInput, TooLarge
from ..models import SessionRow
from ..ratelimit import limit_scenarios, limit_sessions
from ..services.scenarios import parse_json
from ..services.sessions import session_summary
from ..services.tokens import OWNER_COOKIE, OWNER_HEADER, access_of, owner_token
from ..services.types import Access
from .deps import AdminDep, LoopDep, ResultsDep, ScenariosDep, SessionsDep
from .files import attachment

# Operation ids are the function names: the OpenAPI links below and generated clients refer to them.
router = APIRouter(prefix="/api/v1", generate_unique_id_function=lambda route: route.name)


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error statuses, all with the one error body."""
    return {code: {"model": schemas.Error, "description": ERROR_MEANING[code]} for code in codes}


ERROR_MEANING = {
    401: "no bearer token, or not the right one for this route",
    403: "admin is disabled on this server (no admin token configured)",
    404: "no such resource (for sessions: no such session for this token, so ids cannot be probed)",
    409: "the request conflicts with the session's state (a stale or repeated query_id, nothing to undo, a mark on a "
    "finished session)",
    413: "the body is larger than the upload limit",
    422: "the request is not valid: the body, a parameter or a value the scenario cannot take",
}

#: Every session operation takes the session from ``id`` and the token from ``token`` of ``POST /sessions``.
_SESSION = {"session_id": "$response.body#/id", "header.authorization": "Bearer {$response.body#/token}"}
#: ...and, from one session operation to the next, the same session and token as the request had.
_SAME_SESSION = {"session_id": "$request.path.session_id", "header.authorization": "$request.header.authorization"}


def _links(params: dict[str, str], **targets: str) -> dict[str, Any]:
    """OpenAPI links from a response to the operations ``targets`` (link name -> operationId)."""
    return {name: {"operationId": op, "parameters": params} for name, op in targets.items()}


_SESSION_OPS = {
    "GetSession": "get_session",
    "GetQuery": "get_query",
    "Undo": "post_undo",
    "GetResult": "get_result",
    "GetTours": "get_tours",
}


def rate_limited(setting: str) -> dict[int | str, dict[str, Any]]:
    """The OpenAPI answer of a rate-limited route (app/ratelimit.py)."""
    return {
        429: {
            "model": schemas.Error,
            "description": f"too many from this client address for `{setting}`; nothing was created",
            "headers": {
                "Retry-After": {
                    "description": "whole seconds until one more is accepted (at least 1)",
                    "schema": {"type": "integer", "minimum": 1},
                }
            },
        }
    }


def bearer(authorization: Annotated[str | None, Header()] = None) -> str | None:
    if authorization and authorization[:7].lower() == "bearer ":
        return authorization[7:].strip() or None
    return None


def session_for(session_id: str, sessions: SessionsDep, token: Annotated[str | None, Depends(bearer)]) -> SessionRow:
    return sessions.authenticate(session_id, token)


Sess = Annotated[SessionRow, Depends(session_for)]


def presented_owner(
    header: Annotated[
        str | None,
        Header(
            alias=OWNER_HEADER,
            description="your owner token (from POST /scenarios): your private uploads are listed and opened too; "
            "the tourpref_owner cookie is accepted instead. An unknown or malformed token simply owns nothing.",
        ),
    ] = None,
    cookie: Annotated[str | None, Cookie(alias=OWNER_COOKIE, include_in_schema=False)] = None,
) -> str | None:
    """The caller's owner token: the header, else the browser's cookie."""
    return header or cookie


def caller_access(
    admin: AdminDep,
    owner: Annotated[str | None, Depends(presented_owner)],
    token: Annotated[str | None, Depends(bearer)],
) -> Access:
    """Which scenarios the caller sees: the built-ins, the published ones, its own; the admin's bearer token
    (optional) sees every one."""
    return access_of(owner, admin=admin.is_admin(token))


Caller = Annotated[Access, Depends(caller_access)]


def admin_only(admin: AdminDep, token: Annotated[str | None, Depends(bearer)]) -> None:
    admin.check_admin(token)


# -- scenarios -----------------------------------------------------------------------------------------------
@router.get(
    "/scenarios",
    response_model=list[schemas.ScenarioOut],
    tags=["scenarios"],
    responses={
        200: {
            "links": {
                "GetScenario": {"operationId": "get_scenario", "parameters": {"scenario_id": "$response.body#/0/id"}},
                "GetScenarioGeojson": {
                    "operationId": "get_scenario_geojson",
                    "parameters": {"scenario_id": "$response.body#/0/id"},
                },
                "CreateSession": {
                    "operationId": "create_session",
                    "requestBody": {"scenario_id": "$response.body#/0/id"},
                },
            }
        }
    },
)
def list_scenarios(scenarios: ScenariosDep, access: Caller) -> list[dict[str, Any]]:
    """Built-in scenarios (the GBR one only while its data is present), the published uploads and the caller's
    own (those uploaded with the owner token sent as ``X-TourPref-Owner``); the admin's bearer token lists all."""
    return [scenarios.scenario_info(r) for r in scenarios.list_scenarios(access)]


@router.get(
    "/scenarios/{scenario_id}", response_model=schemas.ScenarioDetail, tags=["scenarios"], responses=_errors(404)
)
def get_scenario(scenario_id: str, scenarios: ScenariosDep, access: Caller) -> dict[str, Any]:
    """Regions (display GeoJSON), every observation vertex and the depot: enough to rebuild it exactly.
    Another's private upload is 404, as an unknown id (send your ``X-TourPref-Owner`` for your own)."""
    return scenarios.scenario_info(scenarios.scenario_row(scenario_id, access), detail=True)


@router.get(
    "/scenarios/{scenario_id}/geojson",
    tags=["scenarios"],
    responses={
        200: {
            "content": {"application/geo+json": {}},
            "description": "The scenario as POST /api/v1/scenarios takes it: regions, start and end points (Point "
            "features with a role), depot, name and seed; uploading it again rebuilds the same scenario.",
        },
        **_errors(404),
    },
)
def get_scenario_geojson(scenario_id: str, scenarios: ScenariosDep, access: Caller) -> Response:
    """The scenario as a GeoJSON file (a drawn scenario as drawn); another's private upload is 404."""
    return attachment(scenarios.scenario_file(scenarios.scenario_row(scenario_id, access)))


async def read_json_body(request: Request, limit: int) -> Any:
    """The request body as JSON, refusing more than ``limit`` bytes before reading them all (413)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise TooLarge(f"the upload is {int(declared)} bytes; at most {limit} bytes are accepted")
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > limit:
            raise TooLarge(f"the upload is larger than {limit} bytes")
    if not body.strip():
        raise BadInput("the request body is empty: send a GeoJSON FeatureCollection with a 'depot'")
    return parse_json(body, "body")


@router.post(
    "/scenarios",
    status_code=201,
    response_model=schemas.ScenarioCreated,
    tags=["scenarios"],
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {
                    "schema": schemas.scenario_upload_schema(),
                    "example": schemas.SCENARIO_UPLOAD_EXAMPLE,
                }
            },
        }
    },
    responses={
        201: {
            "links": {
                "GetScenario": {"operationId": "get_scenario", "parameters": {"scenario_id": "$response.body#/id"}},
                "GetScenarioGeojson": {
                    "operationId": "get_scenario_geojson",
                    "parameters": {"scenario_id": "$response.body#/id"},
                },
                "CreateSession": {
                    "operationId": "create_session",
                    "requestBody": {"scenario_id": "$response.body#/id"},
                },
            }
        },
        **_errors(413, 422),
        **rate_limited("TOURPREF_RATE_SCENARIOS"),
    },
    dependencies=[Depends(limit_scenarios)],
)
async def create_scenario(
    request: Request, scenarios: ScenariosDep, owner: Annotated[str | None, Depends(presented_owner)]
) -> dict[str, Any]:
    """Upload regions: a GeoJSON FeatureCollection with ``depot: [lon, lat]`` (optional ``name``, ``seed``,
    ``travel``: ``water`` (default) or ``air``, and ``margin_m``). The answer's ``travel_note`` says which points
    were moved off land to water, and by how much.

    The upload is private: listed and opened only with the answer's ``owner_token`` (send it as
    ``X-TourPref-Owner``), and started on by the studies that use it, until the admin publishes it. Send your
    owner token with the upload and the new one is stored under it too (the answer repeats it); without one,
    or with one this server would not have made, a new token is made."""
    data = await read_json_body(request, scenarios.settings.max_upload_bytes)
    if not isinstance(data, dict):
        raise BadInput("expected a JSON object: a GeoJSON FeatureCollection with a 'depot' [lon, lat]")
    if "depot" not in data:
        raise BadInput("'depot' is missing: give the depot as [longitude, latitude]")
    token = owner_token(owner)
    row = scenarios.create_scenario(data, data.get("depot"), name=data.get("name"), seed=data.get("seed"), owner=token)
    return {**scenarios.scenario_info(row, note=True), "owner_token": token}


# -- sessions ------------------------------------------------------------------------------------------------
@router.post(
    "/sessions",
    status_code=201,
    response_model=schemas.SessionCreated,
    tags=["sessions"],
    responses={
        201: {"links": _links(_SESSION, **_SESSION_OPS)},
        **_errors(404, 422),
        **rate_limited("TOURPREF_RATE_SESSIONS"),
    },
    dependencies=[Depends(limit_sessions)],
)
def create_session(body: schemas.SessionCreate, sessions: SessionsDep, access: Caller) -> dict[str, Any]:
    """Start a session; the returned token is needed (``Authorization: Bearer``) for everything about it.
    Another's private upload is 404 (a study's participants join the study instead)."""
    sess, token = sessions.create_session(
        body.scenario_id,
        robots=body.robots,
        questions=body.questions,
        user_model=body.user_model,
        budgets=body.budgets,
        method=body.method,
        solver=body.solver,
        seed=body.seed,
        label=body.label,
        access=access,
    )
    out = session_summary(sess)
    out["token"] = token
    return out


@router.get("/sessions/{session_id}", response_model=schemas.SessionOut, tags=["sessions"], responses=_errors(401, 404))
def get_session(sess: Sess, sessions: SessionsDep) -> dict[str, Any]:
    """The session's settings, progress and current marks."""
    return sessions.summary(sess)


@router.get(
    "/sessions/{session_id}/query",
    response_model=schemas.QueryOut | schemas.DoneOut,
    tags=["sessions"],
    responses={
        200: {
            "links": {
                "Answer": {
                    "operationId": "post_answer",
                    "parameters": _SAME_SESSION,
                    "requestBody": {"query_id": "$response.body#/query_id"},
                }
            }
        },
        **_errors(401, 404),
    },
)
def get_query(sess: Sess, loop: LoopDep) -> JSONResponse:
    """The current question (the same one until it is answered), or ``{done: true}``."""
    cur = loop.current(sess)
    if cur.done:
        return JSONResponse({"done": True, "status": cur.session.status, "answered": cur.session.answered})
    q = cur.query
    assert q is not None  # not done
    # Returned as built (the schema documents it): validating the stored GeoJSON again costs milliseconds.
    return JSONResponse(
        {
            "done": False,
            "query_id": q.id,
            "question": q.k,
            "of": cur.session.questions,
            "incumbent": q.incumbent_side,
            "options": q.options,
        }
    )


@router.post(
    "/sessions/{session_id}/answers",
    status_code=201,
    response_model=schemas.AnswerOut,
    tags=["sessions"],
    responses={201: {"links": _links(_SAME_SESSION, **_SESSION_OPS)}, **_errors(401, 404, 409, 422)},
)
def post_answer(body: schemas.AnswerIn, sess: Sess, loop: LoopDep) -> dict[str, Any]:
    """Record the choice for ``query_id``; a stale or repeated ``query_id`` gets 409 and records nothing."""
    after = loop.answer(sess, body.query_id, body.choice)
    return {"recorded": True, "question": after.answered, "answered": after.answered, "status": after.status}


@router.post(
    "/sessions/{session_id}/undo",
    response_model=schemas.SessionOut,
    tags=["sessions"],
    responses={200: {"links": _links(_SAME_SESSION, GetQuery="get_query")}, **_errors(401, 404, 409)},
)
def post_undo(sess: Sess, loop: LoopDep) -> dict[str, Any]:
    """Take back the last action, an answer or a mark, in the order they were made."""
    return loop.sessions.summary(loop.undo(sess))


#: ``{region}`` of the marks routes: the region's index in the scenario's ``regions`` list.
RegionPath = Annotated[
    int,
    Path(
        ge=0,
        lt=MAX_REGIONS,
        description="the region's index in the scenario's regions (GET /scenarios/{id}: region_names); an index "
        "the session's scenario does not have is 422",
    ),
]


@router.put(
    "/sessions/{session_id}/marks/{region}",
    response_model=schemas.SessionOut,
    tags=["sessions"],
    responses={
        200: {"links": _links(_SAME_SESSION, GetQuery="get_query", Undo="post_undo")},
        **_errors(401, 404, 409, 422),
    },
)
def put_mark(region: RegionPath, body: schemas.MarkIn, sess: Sess, loop: LoopDep) -> dict[str, Any]:
    """Mark a region "matters" or "not-of-interest" (the last mark on a region wins; the same mark again changes
    nothing). The next question served is asked in the light of it; undo takes it back like an answer."""
    return loop.sessions.summary(loop.mark(sess, region, body.mark))


@router.delete(
    "/sessions/{session_id}/marks/{region}",
    response_model=schemas.SessionOut,
    tags=["sessions"],
    responses={
        200: {"links": _links(_SAME_SESSION, GetQuery="get_query", Undo="post_undo")},
        **_errors(401, 404, 409, 422),
    },
)
def delete_mark(region: RegionPath, sess: Sess, loop: LoopDep) -> dict[str, Any]:
    """Clear a region's mark (an unmarked region changes nothing); undo puts it back."""
    return loop.sessions.summary(loop.mark(sess, region, None))


@router.get(
    "/sessions/{session_id}/result", response_model=schemas.ResultOut, tags=["sessions"], responses=_errors(401, 404)
)
def get_result(sess: Sess, results: ResultsDep) -> dict[str, Any]:
    """Learned weights per region and decay, the final tours (T_curr) and the answers so far."""
    return results.result(sess)


#: The 200 answer of ``GET .../tours``: a file in either format (documented per media type).
_TOURS_CONTENT = {
    "application/geo+json": {
        "schema": {
            "type": "object",
            "description": "A FeatureCollection: one LineString per robot (depot, visits, depot; "
            "properties robot, length_m, budget_m, vertices, regions) and the depot Point.",
        }
    },
    "application/gpx+xml": {
        "schema": {"type": "string", "description": "GPX 1.1: a waypoint per visited vertex and one <rte> per robot."}
    },
    "text/plain": {
        "schema": {
            "type": "string",
            "description": "format=mavlink: robot `robot`'s mission as a QGC WPL 110 waypoint file (ArduPilot, "
            "QGroundControl, MAVProxy): home at its start, then a MAV_CMD_NAV_WAYPOINT per route point (via points "
            "over water included) up to its end.",
        }
    },
    "application/json": {
        "schema": {
            "type": "object",
            "description": "format=qgc-plan: the same mission as a QGroundControl .plan (ArduPilot, surface boat).",
        }
    },
}

#: ``robot`` of ``GET .../tours``: which robot's mission (the mission formats only).
RobotQuery = Query(
    None,
    ge=1,
    le=MAX_ROBOTS,
    description="the robot (from 1) whose mission format=mavlink or format=qgc-plan is; required by those "
    "two formats, refused by the others",
)


@router.get(
    "/sessions/{session_id}/tours",
    tags=["sessions"],
    response_class=Response,
    responses={
        200: {"description": "the session's current best tours", "content": _TOURS_CONTENT},
        **_errors(401, 404, 422),
    },
)
def get_tours(
    sess: Sess,
    results: ResultsDep,
    format: Literal["geojson", "gpx", "mavlink", "qgc-plan"] = Query("geojson"),  # noqa: A002 (as in admin export)
    robot: int | None = RobotQuery,
) -> Response:
    """The current best tours (T_curr, as in the result) as GeoJSON or GPX 1.1, or one robot's mission for its
    autopilot (``format=mavlink`` or ``qgc-plan`` with ``robot``): the result page's downloads."""
    return attachment(results.tours_file(sess, format, robot))


# -- admin ---------------------------------------------------------------------------------------------------
@router.get(
    "/admin/export",
    tags=["admin"],
    response_model=schemas.ExportOut,
    responses={
        200: {
            "content": {"text/csv": {"schema": {"type": "string"}}},
            "description": "JSON (format=json) or CSV in long form (format=csv)",
        },
        **_errors(401, 403, 422),
    },
)
def admin_export(
    admin: AdminDep,
    token: str | None = Depends(bearer),
    format: Literal["json", "csv"] = Query("json"),  # noqa: A002 (the documented name)
) -> Any:
    """Every session's learned weights, answers and timestamps (``Authorization: Bearer <admin token>``)."""
    admin.check_admin(token)
    if format == "csv":
        return attachment(admin.export_file("csv"))
    return JSONResponse({"sessions": admin.export()})


@router.get(
    "/admin/scenarios",
    tags=["admin"],
    response_model=list[schemas.ScenarioOut],
    responses=_errors(401, 403),
    dependencies=[Depends(admin_only)],
)
def admin_scenarios(scenarios: ScenariosDep) -> list[dict[str, Any]]:
    """Every scenario, private uploads included, with ``published`` (``Authorization: Bearer <admin token>``)."""
    return [scenarios.scenario_info(r) for r in scenarios.list_scenarios()]


@router.put(
    "/admin/scenarios/{scenario_id}/published",
    tags=["admin"],
    response_model=schemas.ScenarioOut,
    responses=_errors(401, 403, 404, 422),
    dependencies=[Depends(admin_only)],
)
def publish_scenario(scenario_id: str, body: schemas.PublishIn, scenarios: ScenariosDep) -> dict[str, Any]:
    """Publish an upload (``{"published": true}``: listed for everyone) or take it back (``false``: its owner's
    and its studies' only); a built-in is always listed (422). ``Authorization: Bearer <admin token>``."""
    return scenarios.scenario_info(scenarios.set_published(scenario_id, body.published))
