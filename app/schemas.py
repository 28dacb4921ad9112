"""Request and response bodies of the REST API (pydantic; they make FastAPI's OpenAPI document at /docs).

The OpenAPI document is the contract: every constraint the service enforces that JSON Schema can state is in
these models (bounds, lengths, enums, the fleet rule), so a request the schema admits is refused only for what
no schema can say (an upload's polygon that does not enclose any area, a budget too short to reach any region
of that scenario). Unknown fields are rejected (``extra="forbid"``) so a misspelt field is a 422 naming it.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from core import learning, planning
from core.io import geojson as G

from .config import DEFAULT_ROBOTS, MAX_BUDGET_M, MAX_QUESTIONS, MAX_REGIONS, MAX_ROBOTS

#: Text that every backend stores as given: no NUL character (PostgreSQL refuses it).
NO_NUL = r"^[^\u0000]*$"


class ErrorItem(BaseModel):
    loc: list[str | int] = Field(description="where: e.g. ['body', 'budgets', 0]")
    msg: str
    type: str


class Error(BaseModel):
    """Every 4xx answer: one line for a person, and the fields at fault when the request failed validation."""

    detail: str = Field(description="what is wrong, in one line")
    errors: list[ErrorItem] = Field(description="request validation: each field at fault (empty otherwise)")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# -- scenarios -------------------------------------------------------------------------------------------------
def _position() -> dict[str, Any]:
    return {
        "type": "array",
        "minItems": 2,
        "maxItems": 3,
        "prefixItems": [
            {"type": "number", "minimum": -180, "maximum": 180},
            {"type": "number", "minimum": -90, "maximum": 90},
            {"type": "number"},
        ],
    }


def _polygon() -> dict[str, Any]:
    ring = {"type": "array", "minItems": 4, "items": _position(), "description": "a closed ring: first = last position"}
    return {"type": "array", "minItems": 1, "items": ring}


def _geometry(kind: str, coordinates: dict[str, Any]) -> dict[str, Any]:
    return _foreign_members(
        {
            "type": "object",
            "required": ["type", "coordinates"],
            "properties": {"type": {"const": kind}, "coordinates": coordinates},
        }
    )


def _json_value(depth: int = 3) -> dict[str, Any]:
    """Any JSON value whose keys and strings have no NUL character (the database refuses it), spelled out to
    ``depth`` levels of nesting; deeper values are any JSON (the service checks them all the same)."""
    if depth == 0:
        return {}
    inner = _json_value(depth - 1)
    return {
        "anyOf": [
            {"type": "string", "pattern": NO_NUL},
            {"type": ["number", "boolean", "null"]},
            {"type": "array", "items": inner},
            {"type": "object", "propertyNames": {"pattern": NO_NUL}, "additionalProperties": inner},
        ]
    }


def _foreign_members(schema: dict[str, Any]) -> dict[str, Any]:
    """GeoJSON objects may carry members of any name (RFC 7946 section 6.1): without NUL, like everything stored."""
    return {**schema, "propertyNames": {"pattern": NO_NUL}, "additionalProperties": _json_value(2)}


def _depot() -> dict[str, Any]:
    return {
        "type": "array",
        "minItems": 2,
        "maxItems": 2,
        "description": "[longitude, latitude] of the depot",
        "prefixItems": [
            {"type": "number", "minimum": -180, "maximum": 180},
            {"type": "number", "minimum": -90, "maximum": 90},
        ],
    }


#: The upload example the OpenAPI document shows (and the contract run sends first): the built-in demo's regions.
SCENARIO_UPLOAD_EXAMPLE: dict[str, Any] = G.demo_upload()


def scenario_upload_schema() -> dict[str, Any]:
    """JSON Schema of ``POST /api/v1/scenarios``: a GeoJSON FeatureCollection (RFC 7946) plus the depot.

    The route reads the body itself (size and nesting are checked before parsing), so this schema documents
    it. What it cannot state: a polygon must enclose some area (self-intersections are repaired, a ring that
    collapses to a line is refused), and the regions and coordinates together stay within the upload limits.
    """
    feature = _foreign_members(
        {
            "type": "object",
            "required": ["type", "geometry"],
            "properties": {
                "type": {"const": "Feature"},
                "properties": {
                    "type": ["object", "null"],
                    "description": "'name' names the region. A Point feature with a 'role' is a start or end point, "
                    "not a region: 'depot' (start and end), 'start' or 'end' of robot 'robot' (1, 2, ...; a "
                    "'depot' without one is the fleet's). A file placing points for robots 1..K fixes the fleet at "
                    "K robots; robots without their own points start and end at the depot. null for either is none.",
                    "properties": {
                        # null is "none" (a region; no robot), as GIS exports write an empty attribute
                        "role": {"enum": ["depot", "start", "end", None]},
                        "robot": {"type": ["integer", "null"], "minimum": 1, "maximum": MAX_ROBOTS},
                    },
                    "propertyNames": {"pattern": NO_NUL},
                    "additionalProperties": _json_value(),
                },
                "geometry": {
                    "anyOf": [  # disjoint by "type"; anyOf is much cheaper to generate than oneOf
                        _geometry("Point", _position()),
                        _geometry("MultiPoint", {"type": "array", "minItems": 1, "items": _position()}),
                        _geometry("Polygon", _polygon()),
                        _geometry("MultiPolygon", {"type": "array", "minItems": 1, "items": _polygon()}),
                    ]
                },
            },
        }
    )
    return _foreign_members(
        {
            "title": "ScenarioUpload",
            "type": "object",
            "required": ["type", "features", "depot"],
            "description": "GeoJSON FeatureCollection of regions (Polygon, MultiPolygon, Point or MultiPoint features) "
            "plus the depot where every robot without its own start and end points starts and ends",
            "properties": {
                "type": {"const": "FeatureCollection"},
                "features": {"type": "array", "minItems": 1, "maxItems": MAX_REGIONS, "items": feature},
                "depot": _depot(),
                "name": {"type": ["string", "null"], "maxLength": 200, "pattern": NO_NUL},
                "seed": {
                    "type": ["integer", "null"],
                    "minimum": 0,
                    "maximum": 2**31 - 1,
                    "description": "places the observation vertices (default 0)",
                },
                "travel": {
                    "enum": ["water", "air", None],
                    "description": "water (default): points are placed in water and every leg is the shortest path "
                    "that keeps margin_m off the GSHHG shoreline; air: straight great-circle legs",
                },
                "margin_m": {
                    "type": ["number", "null"],
                    "minimum": 0,
                    "maximum": 2000,
                    "description": "the safety margin from the shore of water routes, metres (default 100)",
                },
            },
        }
    )


class ScenarioOut(BaseModel):
    id: str
    name: str
    kind: Literal["builtin", "upload"]
    regions: int
    vertices: int
    depot: list[float]
    default_budget_m: float
    attribution: str | None
    gammas: list[float]
    travel: Literal["water", "air"] = Field(description="water: legs keep margin_m off land; air: straight legs")
    margin_m: float | None = Field(description="the safety margin of water routes, metres (None by air)")
    travel_note: dict[str, Any] | None = Field(
        default=None,
        description="(upload and detail answers) mode; by water the points moved off land to water (what, from, "
        "to, metres) and the vertices no water route reaches; by air why, if water was asked for",
    )
    published: bool = Field(
        default=False,
        description="listed for everyone: a built-in, or an upload the admin published; otherwise the upload is "
        "private to its owner token (X-TourPref-Owner) and the studies that use it",
    )


class ScenarioCreated(ScenarioOut):
    owner_token: str = Field(
        description="the owner token of this upload (private until the admin publishes it): send it as "
        "'X-TourPref-Owner' to list, fetch and start sessions on it, and with later uploads to keep them under "
        "the same token; it is returned only here (the server keeps its hash)"
    )


class PublishIn(Strict):
    published: bool = Field(strict=True, description="true: listed for everyone; false: back to its owner only")


class ScenarioDetail(ScenarioOut):
    region_names: list[str]
    regions_geojson: dict[str, Any]
    points: list[list[float]] = Field(description="[lon, lat, region index] of every observation vertex")
    starts: list[list[float]] = Field(
        description="[lon, lat] where each robot starts: one row (the depot) when any fleet may plan on it, one per "
        "robot when the scenario places each robot's start and end (then sessions have that many robots)"
    )
    ends: list[list[float]] = Field(description="[lon, lat] where each robot ends, as starts")
    seed: int
    dist_m: list[list[float]] | None = Field(
        default=None,
        description="by water, the distance in metres between every two nodes (the observation vertices in the "
        "order of points, then the distinct starts, then the distinct ends); None by air, where a leg is the "
        "great-circle distance",
    )


# -- sessions --------------------------------------------------------------------------------------------------
def _fleet_rule(schema: dict[str, Any]) -> None:
    """``budgets`` is absent, empty, one budget for every robot, or one per robot (JSON Schema ties the two)."""

    def budgets(k: int) -> dict[str, Any]:
        return {
            "anyOf": [
                {"type": "null"},
                {"type": "array", "maxItems": 1},
                {"type": "array", "minItems": k, "maxItems": k},
            ]
        }

    branches: list[dict[str, Any]] = [
        {"required": ["robots"], "properties": {"robots": {"const": k}, "budgets": budgets(k)}}
        for k in range(1, MAX_ROBOTS + 1)
    ]
    branches.append({"not": {"required": ["robots"]}, "properties": {"budgets": budgets(DEFAULT_ROBOTS)}})
    schema["anyOf"] = branches


def _names(registry: Any) -> Any:
    """The registry's names as the field's enum, read when the schema is built (strategies register by name)."""

    def extra(schema: dict[str, Any]) -> None:
        for option in schema.get("anyOf", [schema]):
            if option.get("type") == "string":
                option["enum"] = sorted(registry)

    return extra


class Fleet(Strict):
    """What a session and a study both fix: scenario, fleet, questions, user model, method."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=_fleet_rule)

    scenario_id: str = Field(max_length=40, description="a scenario of GET /api/v1/scenarios (404 if none)")
    # strict: true, 2.0 or "2" are type errors (422), not silently taken as numbers
    robots: int = Field(DEFAULT_ROBOTS, ge=1, le=MAX_ROBOTS, strict=True)
    questions: int = Field(10, ge=1, le=MAX_QUESTIONS, strict=True)
    user_model: Literal["deterministic", "noisy"] = "noisy"
    method: str | None = Field(
        None,
        max_length=64,
        json_schema_extra=_names(learning.GENERATORS),
        description="a query generator (default: by user_model)",
    )
    budgets: list[Annotated[float, Field(strict=True, gt=0, le=MAX_BUDGET_M)]] | None = Field(
        None,
        max_length=MAX_ROBOTS,
        description="metres: none (the scenario's default), one for every robot, or one per robot; 422 if no "
        "robot could reach any region of the scenario",
    )


class SessionCreate(Fleet):
    seed: int | None = Field(None, ge=0, lt=2**31, strict=True)
    solver: str | None = Field(
        None,
        max_length=64,
        json_schema_extra=_names(planning.INTERACTIVE),
        description="a GTOP solver (default: the server's)",
    )
    label: str | None = Field(
        None, max_length=200, pattern=NO_NUL, description="a note shown on the pages and in the export"
    )


class MarkOut(BaseModel):
    region: int = Field(description="the region's index in the scenario's regions")
    name: str = Field(description="the region's name")
    mark: Literal["matters", "not-of-interest"]


class MarkIn(Strict):
    mark: Literal["matters", "not-of-interest"] = Field(
        description='"matters": the region is why the person is here; "not-of-interest": they do not care about it '
        "(DELETE the mark to say neither)"
    )


class SessionOut(BaseModel):
    id: str
    scenario_id: str
    label: str | None
    robots: int
    budgets_m: list[float]
    questions: int
    user_model: str
    method: str
    solver: str
    seed: int
    status: Literal["active", "done", "converged"] = Field(
        description="converged: the learner cannot ask a more informative question"
    )
    answered: int
    created_at: str | None
    updated_at: str | None
    study_id: str | None = Field(description="the study the session was joined through (null: started on its own)")
    marks: list[MarkOut] = Field(description="the person's current marks on regions, by region index")


class SessionCreated(SessionOut):
    token: str = Field(description="send as 'Authorization: Bearer <token>' for everything about this session")


class Option(BaseModel):
    tours: dict[str, Any] = Field(description="GeoJSON FeatureCollection: a LineString per robot, the depot Point")
    lengths_m: list[float]
    budgets_m: list[float]
    visits: list[dict[str, Any]]
    features: list[dict[str, Any]] = Field(description="phi(T) as {region, gamma, value}")


class QueryOut(BaseModel):
    done: Literal[False] = False
    query_id: str
    question: int
    of: int
    incumbent: Literal["A", "B"] = Field(description="the side showing the current best tours T_curr")
    options: dict[Literal["A", "B"], Option]


class DoneOut(BaseModel):
    done: Literal[True] = True
    status: str
    answered: int


class AnswerIn(Strict):
    query_id: str = Field(max_length=64, description="from GET .../query; a stale or repeated one gets 409")
    choice: Literal["A", "B", "same"] = Field(
        description='the plan preferred, or "same": the two plans are about the same to the person (the current '
        "plan is kept, the learners take it as a band around equal rewards)"
    )


class AnswerOut(BaseModel):
    recorded: Literal[True] = True
    question: int
    answered: int
    status: str


class Weight(BaseModel):
    region: str
    gamma: float
    weight: float


class ResultOut(BaseModel):
    id: str
    status: str
    scenario_id: str
    method: str
    user_model: str
    answered: int
    questions: int
    weights: list[Weight]
    estimate: str = Field(description="which point estimate the weights are")
    importance: list[dict[str, Any]]
    tours: dict[str, Any] = Field(description="GeoJSON FeatureCollection of the final tours (T_curr)")
    lengths_m: list[float]
    budgets_m: list[float]
    visits: list[dict[str, Any]]
    features: list[dict[str, Any]]
    answers: list[dict[str, Any]]
    attribution: str | None


class ExportOut(BaseModel):
    sessions: list[dict[str, Any]] = Field(description="every session: settings, learned weights, answers")


# -- studies ---------------------------------------------------------------------------------------------------
class StudyCreate(Fleet):
    label: str = Field(
        min_length=1, max_length=200, pattern=r"^[^\u0000]*\S[^\u0000]*$", description="what the study asks"
    )


class StudyJoin(Strict):
    label: str | None = Field(
        None, max_length=200, pattern=NO_NUL, description="the participant's name or note, shown on the dashboard"
    )


class StudyOut(BaseModel):
    id: str
    label: str
    scenario_id: str
    robots: int
    budgets_m: list[float]
    questions: int
    user_model: str
    method: str
    solver: str = Field(description="the planner of every session and of the group's plans")
    status: Literal["open", "closed"] = Field(description="closed: joining is refused (409)")
    participants: int = Field(description="sessions started through the join link")
    created_at: str | None
    join_url: str = Field(description="the link to hand out: each person who opens it gets a session of their own")
    qr_url: str = Field(description="a PNG QR code of join_url")


class Participant(BaseModel):
    id: str = Field(description="the participant's session")
    label: str | None
    status: Literal["active", "done", "converged"]
    answered: int
    questions: int
    weights: list[Weight] = Field(description="the learned estimate, as the session's result gives it")
    importance: list[float] = Field(description="per region (in the order of regions): the sum over decays")
    share: float | None = Field(
        description="R_p(consensus) / R_p(T*_p): the share of their own best plan's reward the consensus gives "
        "them (null until they answer)"
    )
    fair_share: float | None = Field(description="the same under the fair plan")
    marks: list[MarkOut] = Field(description="the participant's current marks on regions, by region index")


class GroupPlanOut(BaseModel):
    rule: str = Field(description="how the plan is made from the participants' weights")
    method: Literal["mean", "exact", "heuristic"] = Field(
        description="mean: GTOP of the consensus weights; exact: the max-min MILP; heuristic: re-weighting"
    )
    participants: int = Field(description="participants who have answered at least once (the others do not count)")
    weights: list[Weight] | None = Field(description="the consensus weights (null for the fair plan)")
    importance: list[float] | None
    tours: dict[str, Any] = Field(description="GeoJSON FeatureCollection: one LineString per robot, the depot Point")
    lengths_m: list[float]
    share_min: float = Field(description="the smallest participant's share under this plan")
    share_mean: float


class StudyDetail(StudyOut):
    regions: list[str]
    sessions: list[Participant]
    consensus: GroupPlanOut | None = Field(description="null until someone has answered")
    fair: GroupPlanOut | None = Field(description="maximises the smallest share; null until someone has answered")
