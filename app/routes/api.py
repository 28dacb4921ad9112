"""The REST API, versioned under ``/api/v1`` (issue 4). Thin: parse, authenticate, call :mod:`app.services`.

Errors are ``{"detail": "<message>"}`` with the status of the :class:`~app.services.ServiceError` raised.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.responses import JSONResponse, PlainTextResponse, Response

from .. import schemas
from ..db import unstorable_text
from ..services import BadInput, Service, SessionRow, TooLarge, session_summary

router = APIRouter(prefix="/api/v1")

_ERRORS = {
    401: {"model": schemas.Message, "description": "token missing"},
    404: {"model": schemas.Message, "description": "no such session for this token"},
}


def service(request: Request) -> Service:
    return request.app.state.service


def bearer(authorization: Annotated[str | None, Header()] = None) -> str | None:
    if authorization and authorization[:7].lower() == "bearer ":
        return authorization[7:].strip() or None
    return None


def session_for(session_id: str, svc: Service = Depends(service), token: str | None = Depends(bearer)) -> SessionRow:
    return svc.authenticate(session_id, token)


Svc = Annotated[Service, Depends(service)]
Sess = Annotated[SessionRow, Depends(session_for)]


# -- scenarios -----------------------------------------------------------------------------------------------
@router.get("/scenarios", response_model=list[schemas.ScenarioOut], tags=["scenarios"])
def list_scenarios(svc: Svc) -> list[dict[str, Any]]:
    """Built-in scenarios (the GBR one only while its data is present) and uploads."""
    return [svc.scenario_info(r) for r in svc.list_scenarios()]


@router.get("/scenarios/{scenario_id}", response_model=schemas.ScenarioDetail, tags=["scenarios"])
def get_scenario(scenario_id: str, svc: Svc) -> dict[str, Any]:
    """Regions (display GeoJSON), every observation vertex and the depot: enough to rebuild it exactly."""
    return svc.scenario_info(svc.scenario_row(scenario_id), detail=True)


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


#: Deepest nesting of arrays and objects accepted in an upload (GeoJSON needs about 8; issue 5).
MAX_JSON_DEPTH = 32


def parse_json(raw: bytes | bytearray, what: str) -> Any:
    """``raw`` as JSON, or BadInput naming the problem; also refuses nesting deeper than MAX_JSON_DEPTH.

    The depth limit matters: Python's parser recurses once per level, so ``[[[[...`` a few thousand deep
    would end in a RecursionError (a 500) here or later, when the stored JSON is written out again.
    """
    try:
        data = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadInput(f"the {what} is not valid JSON ({exc})") from None
    except RecursionError:
        raise BadInput(f"the {what} nests arrays or objects too deeply (at most {MAX_JSON_DEPTH} levels)") from None
    stack = [(data, 1)]
    while stack:  # iterative: the check itself cannot run out of stack
        node, depth = stack.pop()
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        texts = [c for c in (*(node.keys() if isinstance(node, dict) else ()), *children) if isinstance(c, str)]
        if depth == 1 and isinstance(node, str):
            texts.append(node)
        if any(unstorable_text(t) for t in texts):  # names end up in pages, JSON answers and the database
            raise BadInput(f"the {what} has text with a NUL character (\\u0000) or an unpaired surrogate (\\ud800-\\udfff)")
        for child in children:
            if isinstance(child, (dict, list)):
                if depth + 1 > MAX_JSON_DEPTH:
                    raise BadInput(f"the {what} nests arrays or objects too deeply (at most {MAX_JSON_DEPTH} levels)")
                stack.append((child, depth + 1))
    return data


@router.post(
    "/scenarios", status_code=201, response_model=schemas.ScenarioOut, tags=["scenarios"],
    openapi_extra={"requestBody": {"required": True, "content": {"application/json": {
        "schema": schemas.ScenarioUpload.model_json_schema()}}}},
    responses={413: {"model": schemas.Message}, 422: {"model": schemas.Message}},
)
async def create_scenario(request: Request, svc: Svc) -> dict[str, Any]:
    """Upload regions: a GeoJSON FeatureCollection with ``depot: [lon, lat]`` (optional ``name``, ``seed``)."""
    data = await read_json_body(request, svc.settings.max_upload_bytes)
    if not isinstance(data, dict):
        raise BadInput("expected a JSON object: a GeoJSON FeatureCollection with a 'depot' [lon, lat]")
    if "depot" not in data:
        raise BadInput("'depot' is missing: give the depot as [longitude, latitude]")
    row = svc.create_scenario(data, data.get("depot"), name=data.get("name"), seed=data.get("seed"))
    return svc.scenario_info(row)


# -- sessions ------------------------------------------------------------------------------------------------
@router.post("/sessions", status_code=201, response_model=schemas.SessionCreated, tags=["sessions"])
def create_session(body: schemas.SessionCreate, svc: Svc) -> dict[str, Any]:
    """Start a session; the returned token is needed (``Authorization: Bearer``) for everything about it."""
    sess, token = svc.create_session(
        body.scenario_id, robots=body.robots, questions=body.questions, user_model=body.user_model,
        budgets=body.budgets, method=body.method, solver=body.solver, seed=body.seed, label=body.label,
    )
    out = session_summary(sess)
    out["token"] = token
    return out


@router.get("/sessions/{session_id}", tags=["sessions"], responses=_ERRORS)
def get_session(sess: Sess) -> dict[str, Any]:
    """The session's settings and progress."""
    return session_summary(sess)


@router.get("/sessions/{session_id}/query", response_model=schemas.QueryOut | schemas.DoneOut, tags=["sessions"],
            responses=_ERRORS)
def get_query(sess: Sess, svc: Svc) -> JSONResponse:
    """The current question (the same one until it is answered), or ``{done: true}``."""
    cur = svc.current(sess)
    if cur.done:
        return JSONResponse({"done": True, "status": cur.session.status, "answered": cur.session.answered})
    q = cur.query
    # Returned as built (the schema documents it): validating the stored GeoJSON again costs milliseconds.
    return JSONResponse({"done": False, "query_id": q.id, "question": q.k, "of": cur.session.questions,
                         "incumbent": q.incumbent_side, "options": q.options})


@router.post("/sessions/{session_id}/answers", status_code=201, response_model=schemas.AnswerOut, tags=["sessions"],
             responses={**_ERRORS, 409: {"model": schemas.Message, "description": "stale or repeated query_id"}})
def post_answer(body: schemas.AnswerIn, sess: Sess, svc: Svc) -> dict[str, Any]:
    """Record the choice for ``query_id``; a stale or repeated ``query_id`` gets 409 and records nothing."""
    after = svc.answer(sess, body.query_id, body.choice)
    return {"recorded": True, "question": after.answered, "answered": after.answered, "status": after.status}


@router.post("/sessions/{session_id}/undo", tags=["sessions"], responses=_ERRORS)
def post_undo(sess: Sess, svc: Svc) -> dict[str, Any]:
    """Take back the last answer."""
    return session_summary(svc.undo(sess))


@router.get("/sessions/{session_id}/result", tags=["sessions"], responses=_ERRORS)
def get_result(sess: Sess, svc: Svc) -> dict[str, Any]:
    """Learned weights per region and decay, the final tours (T_curr) and the answers so far."""
    return svc.result(sess)


#: The 200 answer of ``GET .../tours``: a file in either format (documented per media type).
_TOURS_CONTENT = {
    "application/geo+json": {"schema": {
        "type": "object", "description": "A FeatureCollection: one LineString per robot (depot, visits, depot; "
        "properties robot, length_m, budget_m, vertices, regions) and the depot Point."}},
    "application/gpx+xml": {"schema": {
        "type": "string", "description": "GPX 1.1: a waypoint per visited vertex and one <rte> per robot."}},
}


@router.get("/sessions/{session_id}/tours", tags=["sessions"], response_class=Response,
            responses={200: {"description": "the session's current best tours", "content": _TOURS_CONTENT},
                       **_ERRORS})  # 422 (a format other than geojson or gpx): FastAPI documents its body
def get_tours(sess: Sess, svc: Svc,
              format: Literal["geojson", "gpx"] = Query("geojson")) -> Response:  # noqa: A002 (as in admin export)
    """The current best tours (T_curr, as in the result) as GeoJSON or GPX 1.1: the result page's downloads."""
    tf = svc.tours_file(sess, format)
    return Response(tf.body, media_type=tf.media_type,
                    headers={"Content-Disposition": f'attachment; filename="{tf.filename}"'})


# -- admin ---------------------------------------------------------------------------------------------------
@router.get("/admin/export", tags=["admin"], responses={401: {"model": schemas.Message}, 403: {"model": schemas.Message}})
def admin_export(svc: Svc, token: str | None = Depends(bearer),
                 format: Literal["json", "csv"] = Query("json")) -> Any:  # noqa: A002 (the issue's name)
    """Every session's learned weights, answers and timestamps (``Authorization: Bearer <admin token>``)."""
    svc.check_admin(token)
    if format == "csv":
        return PlainTextResponse(svc.export_csv(), media_type="text/csv; charset=utf-8",
                                 headers={"Content-Disposition": 'attachment; filename="tourpref-export.csv"'})
    return JSONResponse({"sessions": svc.export()})
