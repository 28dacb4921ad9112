"""Request and response bodies of the REST API (pydantic; they make FastAPI's OpenAPI page at /docs).

Unknown fields are rejected (``extra="forbid"``) so a misspelt field is a 422 naming it, not silently ignored.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ScenarioUpload(BaseModel):
    """A GeoJSON FeatureCollection of regions (Polygon, MultiPolygon or Point features) plus the depot."""

    model_config = ConfigDict(extra="allow")

    type: Literal["FeatureCollection"]
    features: list[dict[str, Any]]
    depot: list[float] = Field(description="[longitude, latitude] of the depot every tour starts and ends at")
    name: str | None = Field(None, max_length=200)
    seed: int | None = Field(None, ge=0, lt=2**31, description="places the observation vertices (default 0)")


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


class ScenarioDetail(ScenarioOut):
    region_names: list[str]
    regions_geojson: dict[str, Any]
    points: list[list[float]] = Field(description="[lon, lat, region index] of every observation vertex")
    seed: int


class SessionCreate(Strict):
    scenario_id: str = Field(max_length=40)
    # strict: true, 2.0 or "2" are type errors (422), not silently taken as numbers (issue 5)
    robots: int = Field(2, ge=1, strict=True)
    questions: int = Field(10, ge=1, strict=True)
    user_model: Literal["deterministic", "noisy"] = "noisy"
    seed: int | None = Field(None, ge=0, lt=2**31, strict=True)
    method: str | None = Field(None, max_length=64, description="a query generator of core.queries.GENERATORS")
    solver: str | None = Field(None, max_length=64, description="a GTOP solver of core.planning.SOLVERS")
    budgets: list[Annotated[float, Field(strict=True)]] | None = Field(
        None, description="metres: one for every robot, or one per robot")
    label: str | None = Field(None, max_length=200, description="a note shown on the pages and in the export")


class SessionCreated(BaseModel):
    id: str
    token: str = Field(description="send as 'Authorization: Bearer <token>' for everything about this session")
    scenario_id: str
    robots: int
    budgets_m: list[float]
    questions: int
    user_model: str
    method: str
    solver: str
    seed: int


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
    query_id: str = Field(max_length=64)
    choice: Literal["A", "B"]


class AnswerOut(BaseModel):
    recorded: Literal[True] = True
    question: int
    answered: int
    status: str


class Message(BaseModel):
    detail: str
