"""Scenarios: the built-ins' rows, uploads checked and stored, and what the API and the start page list.

An upload is checked (size, nesting, text, then :mod:`app.catalog`'s limits and core's validation) before
anything is stored; a row stores the upload's GeoJSON, depot and seed, from which :mod:`app.catalog`
rebuilds the scenario exactly on any worker. The row also keeps what the scenario list shows (the default
budget and the decays), so listing builds no scenario: with many uploads, a list after a restart would
otherwise build every one of them.

A session's settings on a scenario are checked here too (:meth:`Scenarios.check_settings`: its fleet,
learner and planner), for sessions and studies alike, and the once-per-fleet work they need is started ahead
(:meth:`Scenarios.plan_ahead`), also for the fleet an upload's sessions ask for by default.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any
from urllib.parse import quote

import numpy as np
from sqlalchemy import delete, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from core import learning, planning
from core.geography import sea
from core.io.geojson import regions_geojson
from core.scenario import Scenario, ScenarioError

from .. import land, maps
from ..catalog import BUILTINS, Catalog, UploadTooLarge, build_upload, new_scenario_id
from ..config import DEFAULT_ROBOTS, MAX_BUDGET_M, Settings
from ..db import transaction, unstorable_text
from ..errors import BadInput, NotFound, TooLarge
from ..models import ScenarioRow, SessionRow
from .owners import visible, visible_clause
from .prefetch import Prefetch
from .stored import stored_geojson
from .tokens import hash_token
from .types import TRUSTED, Access, Download, SessionSettings

#: Deepest nesting of arrays and objects accepted in an upload (GeoJSON needs about 8).
MAX_JSON_DEPTH = 32

#: The budget a session gets when it names none: this times the distance from the depot to the furthest
#: vertex, for every robot (the paper's rule, Section V-A).
DEFAULT_BUDGET_FACTOR = 2.0

#: How the learner is chosen when a session names no method. A noisy person (the usual case) gets the
#: project's learner, ``default``: it models Boltzmann noise and, unlike the paper's max-regret, keeps
#: improving on the GBR scenario (docs/experiments.md). A deterministic person gets the paper's Section IV-A
#: method, whose Proposition 1 is about exactly that user. Any generator can be named explicitly.
METHOD_FOR_USER_MODEL = {"deterministic": "max-regret-deterministic", "noisy": "default"}
USER_MODELS = tuple(METHOD_FOR_USER_MODEL)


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
            raise BadInput(
                f"the {what} has text with a NUL character (\\u0000) or an unpaired surrogate (\\ud800-\\udfff)"
            )
        for child in children:
            if isinstance(child, (dict, list)):
                if depth + 1 > MAX_JSON_DEPTH:
                    raise BadInput(f"the {what} nests arrays or objects too deeply (at most {MAX_JSON_DEPTH} levels)")
                stack.append((child, depth + 1))
    return data


def listed(scen: Scenario) -> dict[str, Any]:
    """The row's fields the scenario list shows that need the scenario built: a robot's default budget (core's
    budget rule: :data:`DEFAULT_BUDGET_FACTOR` times the distance to the furthest vertex) and the decays."""
    return {
        "default_budget_m": float(scen.with_budget_factor(DEFAULT_BUDGET_FACTOR).budgets.max()),
        "gammas": list(scen.gammas),
    }


#: The safety margin an upload may ask for, metres.
MARGIN_RANGE_M = (0.0, 2000.0)


def check_travel(travel: Any, margin_m: Any) -> tuple[str, float]:
    """An upload's travel mode and margin (defaults: water, :data:`core.geography.sea.MARGIN_M`), or BadInput."""
    if travel is None:
        travel = "water"
    if travel not in sea.TRAVEL:
        raise BadInput(f"travel must be one of {list(sea.TRAVEL)}, got {travel!r}")
    if margin_m is None:
        return str(travel), sea.MARGIN_M
    lo, hi = MARGIN_RANGE_M
    if isinstance(margin_m, bool) or not isinstance(margin_m, (int, float)) or not (lo <= margin_m <= hi):
        raise BadInput(f"margin_m must be a number of metres from {lo:g} to {hi:g}, got {margin_m!r}")
    return str(travel), float(margin_m)


def travel_note(scen: Scenario) -> dict[str, Any]:
    """How the scenario travels and what placing it in water did: the points moved off land (what, from, to,
    metres), the vertices no water route reaches, or why it is planned in straight lines."""
    note = dict(scen.metadata.get("travel") or {"mode": scen.travel})
    if note.get("mode") == "water":
        note.setdefault("moved", [])
        note.setdefault("unreachable", [])
    return note


def placement_sentence(note: Mapping[str, Any]) -> str | None:
    """:func:`travel_note` in words for a page: the points moved to water and how far, the points no water
    route reaches, or why the scenario flies straight; None when there is nothing to say."""
    if note.get("mode") != "water":
        reason = note.get("reason")
        return f"This scenario is planned in straight lines: {reason}." if reason else None
    said = []
    moved = list(note.get("moved") or [])
    for m in moved[:4]:
        said.append(
            f"{m['what']} was on land or nearer the shore than {note.get('margin_m', 0):g} m and was moved "
            f"{m['metres']:.0f} m to water"
        )
    if len(moved) > 4:
        said.append(f"{len(moved) - 4} more points were moved to water")
    far = list(note.get("unreachable") or [])
    if far:
        names = sorted({u["region"] for u in far})
        said.append(
            f"{len(far)} points to visit have no water route from the start and are never visited "
            f"({', '.join(names[:5])}{', ...' if len(names) > 5 else ''})"
        )
    if not said:
        return None
    text = "; ".join(said)
    return text[0].upper() + text[1:] + "."


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def land_url(scenario_id: str) -> str:
    """Where the pages fetch a scenario's land (the route in app/routes/pages.py)."""
    return f"/land/{quote(scenario_id, safe='')}.geojson"


class Scenarios:
    """Scenario rows and the sessions' settings on them; builds scenarios through the catalog, plans ahead
    through the prefetch."""

    def __init__(
        self, settings: Settings, factory: sessionmaker[Session], catalog: Catalog, prefetch: Prefetch
    ) -> None:
        self.settings = settings
        self.factory = factory
        self.catalog = catalog
        self.prefetch = prefetch

    def ensure_builtins(self) -> None:
        """Insert a row for each built-in scenario (idempotent; safe with several workers)."""
        for b in BUILTINS.values():
            with self.factory() as db:
                if db.get(ScenarioRow, b.key) is not None:
                    continue
            # By water, so its points are placed in water (their number depends on it) and routed now, once.
            scen = b.build(robots=1, seed=0, travel="water")
            row = ScenarioRow(
                id=b.key,
                kind="builtin",
                builtin=b.key,
                name=b.title,
                geojson=None,
                depot=scen.starts[0].tolist(),
                seed=0,
                n_regions=scen.n_regions,
                n_points=scen.n_points,
                attribution=scen.metadata.get("attribution"),
                # Clipped when a map of it is first drawn (:func:`.stored.stored_catalog`), not here: a server
                # starts without reading the coastline (seconds), and a server that draws no map never does.
                land=None,
                travel=scen.travel,
                margin_m=sea.MARGIN_M,
                water=sea.pack(scen) if scen.routes is not None else None,
                **listed(scen),
            )
            try:
                with transaction(self.factory) as db:
                    db.add(row)
            except IntegrityError:
                pass  # another worker inserted it first

    def land(self, row: ScenarioRow) -> dict[str, Any]:
        """The land under the scenario's maps, a GeoJSON geometry (:mod:`app.land`)."""
        return self.catalog.land(row)

    def view_land(self, west: float, south: float, east: float, north: float) -> dict[str, Any]:
        """The land of a map view without a scenario (:func:`app.land.view_land`) as a GeoJSON Feature whose
        properties carry the style and attribution every map draws land with."""
        try:
            geometry = land.view_land(west, south, east, north)
        except ValueError as exc:
            raise BadInput(str(exc)) from None
        return {
            "type": "Feature",
            "geometry": geometry,
            "properties": {"style": maps.LAND_STYLE, "attribution": land.ATTRIBUTION},
        }

    def basemap(self, row: ScenarioRow) -> maps.Basemap:
        """What every map of the scenario draws under the tours: its regions, its land's address, the tiles."""
        return maps.Basemap(self.catalog.display(row), land_url(row.id), self.settings.map_tiles)

    def list_scenarios(self, access: Access = TRUSTED) -> list[ScenarioRow]:
        """The scenarios ``access`` sees (:mod:`.owners`): built-ins first (in :data:`BUILTINS` order), then
        uploads, newest first."""
        with self.factory() as db:
            stmt = select(ScenarioRow).where(visible_clause(access)).order_by(ScenarioRow.created_at.desc())
            rows = db.scalars(stmt).all()
        order = {key: i for i, key in enumerate(BUILTINS)}
        builtins = sorted(
            (r for r in rows if r.kind == "builtin" and r.builtin in order), key=lambda r: order[str(r.builtin)]
        )
        return builtins + [r for r in rows if r.kind == "upload"]

    def scenario_row(self, scenario_id: str, access: Access = TRUSTED) -> ScenarioRow:
        """The scenario, or NotFound when there is none or ``access`` may not see it (the same answer)."""
        row = None
        if not unstorable_text(scenario_id):  # no row can have this id: not found, like any other unknown id
            with self.factory() as db:
                row = db.get(ScenarioRow, scenario_id)
        if row is None or not visible(row, access):
            raise NotFound(f"no scenario with id {scenario_id!r}")
        return row

    def set_published(self, scenario_id: str, published: bool) -> ScenarioRow:
        """Publish an upload (listed for everyone) or take it back to its owner and its studies (the admin's)."""
        row = self.scenario_row(scenario_id)
        if row.kind != "upload":
            raise BadInput(f"{scenario_id!r} is a built-in scenario: it is always listed, only uploads are published")
        with transaction(self.factory) as db:
            db.execute(update(ScenarioRow).where(ScenarioRow.id == row.id).values(published=published))
        return self.scenario_row(row.id)

    def create_scenario(
        self,
        data: Any,
        depot: Any,
        *,
        name: str | None = None,
        seed: int | None = None,
        travel: Any = None,
        margin_m: Any = None,
        owner: str | None = None,
    ) -> ScenarioRow:
        """Validate an upload and store it (nothing is stored when any check fails), then start planning ahead
        for the fleet a session on it asks for by default (:meth:`plan_ahead`). It is private to ``owner`` (an
        owner token, stored as its hash: :mod:`.owners`) until the admin publishes it.

        ``travel`` is ``"water"`` (the default: points placed in water, routes that keep ``margin_m`` metres off
        the shore, :mod:`core.geography.sea`) or ``"air"`` (straight legs); either may also come in ``data``."""
        if not isinstance(data, Mapping):
            raise BadInput("expected a JSON object: a GeoJSON FeatureCollection with a 'depot' [lon, lat]")
        if name is not None and (not isinstance(name, str) or len(name) > 200):
            raise BadInput("name must be a text of at most 200 characters")
        if seed is None:
            seed = 0
        if isinstance(seed, bool) or not isinstance(seed, int) or not (0 <= seed < 2**31):
            raise BadInput("seed must be an integer in [0, 2^31)")
        # The upload may carry them (the REST body and a drawing do); the arguments, when given, decide.
        travel, margin = check_travel(
            data.get("travel") if travel is None else travel, data.get("margin_m") if margin_m is None else margin_m
        )
        geojson = {k: v for k, v in data.items() if k not in ("depot", "name", "seed", "travel", "margin_m")}
        label = (name or "").strip() or "Uploaded regions"
        try:
            scen, fleet_depot = build_upload(
                geojson, depot, name=label, seed=seed, settings=self.settings, travel=travel, margin_m=margin
            )
        except UploadTooLarge as exc:
            raise TooLarge(str(exc)) from None
        except ScenarioError as exc:
            raise BadInput(str(exc)) from None
        row = ScenarioRow(
            id=new_scenario_id(),
            kind="upload",
            builtin=None,
            name=label,
            geojson=geojson,
            depot=fleet_depot,
            seed=seed,
            n_regions=scen.n_regions,
            n_points=scen.n_points,
            attribution=None,
            land=land.land_of(scen),
            travel=scen.travel,
            margin_m=margin,
            water=sea.pack(scen) if scen.routes is not None else None,
            owner_hash=hash_token(owner) if owner else None,
            published=False,
            **listed(scen),
        )
        with transaction(self.factory) as db:
            db.add(row)
        self.catalog.adopt(row, scen)
        try:  # the fleet of a noisy session that asks for nothing else, planned while the form is filled in
            self.plan_ahead(self.check_settings(row.id, robots=DEFAULT_ROBOTS, questions=1, user_model="noisy"))
        except BadInput:  # e.g. a map that places each robot's start fixes another fleet size
            pass
        return row

    def forget_scenario(self, scenario_id: str) -> None:
        """Remove an upload no session uses (a drawing whose session was refused)."""
        with transaction(self.factory) as db:
            if db.scalar(select(SessionRow.id).where(SessionRow.scenario_id == scenario_id).limit(1)) is None:
                db.execute(delete(ScenarioRow).where(ScenarioRow.id == scenario_id, ScenarioRow.kind == "upload"))

    def scenario_file(self, row: ScenarioRow) -> Download:
        """The scenario as the GeoJSON ``POST /api/v1/scenarios`` takes: its regions, its start and end points
        (Point features with a ``role``), ``depot``, ``name``, ``seed`` and how it travels, so uploading it again
        rebuilds the same scenario. A built-in's regions are written from the scenario (its geometry as loaded)."""
        if row.kind == "upload":
            data = stored_geojson(self.factory, row.id)
        else:
            base = self.catalog.base(row)
            data = regions_geojson(base)
            for f in data["features"]:
                f["properties"] = {"name": f["properties"]["name"]}
        assert row.depot is not None  # every row is stored with its depot
        body = {
            **data,
            "depot": [float(x) for x in row.depot],
            "name": row.name,
            "seed": row.seed,
            "travel": row.travel,
        }
        if row.travel == "water":
            body["margin_m"] = row.margin_m
        if row.attribution:
            body["attribution"] = row.attribution
        return Download(json.dumps(body, indent=1), "application/geo+json", f"tourpref-scenario-{row.id}.geojson")

    def default_budget(self, row: ScenarioRow) -> float:
        """A robot's budget when a session names none (metres), as stored with the row."""
        budget = self._listed(row).default_budget_m
        assert budget is not None  # _listed fills it in
        return budget

    def check_settings(
        self,
        scenario_id: str,
        *,
        robots: int,
        questions: int,
        user_model: str,
        budgets: Sequence[float] | None = None,
        method: str | None = None,
        solver: str | None = None,
        access: Access = TRUSTED,
    ) -> SessionSettings:
        """A session's settings checked and completed (the scenario's default budget, the method for the user
        model, the server's solver): BadInput or NotFound naming what is wrong (a scenario ``access`` may not
        see is not found). Studies check theirs here too."""
        s = self.settings
        if not (1 <= robots <= s.max_robots):
            raise BadInput(f"robots must be between 1 and {s.max_robots}, got {robots}")
        if not (1 <= questions <= s.max_questions):
            raise BadInput(f"questions must be between 1 and {s.max_questions}, got {questions}")
        if user_model not in USER_MODELS:
            raise BadInput(f"user_model must be one of {list(USER_MODELS)}, got {user_model!r}")
        method = method or METHOD_FOR_USER_MODEL[user_model]
        if method not in learning.GENERATORS:
            raise BadInput(f"unknown method {method!r}; choose one of {sorted(learning.GENERATORS)}")
        solver = solver or s.solver
        if solver not in planning.INTERACTIVE:
            raise BadInput(f"unknown solver {solver!r}; sessions plan with one of {sorted(planning.INTERACTIVE)}")
        row = self.scenario_row(scenario_id, access)
        if budgets is None or len(budgets) == 0:
            budgets = [self.default_budget(row)] * robots
        elif len(budgets) == 1:
            budgets = list(budgets) * robots
        if len(budgets) != robots:
            raise BadInput(f"{len(budgets)} budgets given for {robots} robots (give one, or one per robot)")
        if any(not np.isfinite(b) or b <= 0 for b in budgets):
            raise BadInput("every budget must be a positive number of metres")
        if any(b > MAX_BUDGET_M for b in budgets):
            raise BadInput(f"every budget must be at most {MAX_BUDGET_M:.0f} metres (twice round the Earth)")
        try:
            scen = self.catalog.for_fleet(row, robots, budgets)
        except ScenarioError as exc:  # a scenario placing each robot's start fixes the number of robots
            raise BadInput(str(exc)) from None
        check_reachable(scen)
        return SessionSettings(row, robots, [float(b) for b in budgets], questions, user_model, method, solver, scen)

    def plan_ahead(self, c: SessionSettings) -> None:
        """Start the once-per-fleet work of ``c``'s learner (the default learner's plan library) in the
        background, once per scenario, fleet and method among the recent ones: a session with these
        settings then finds it done, or waits for it instead of repeating it."""
        self.prefetch.prepare((c.row.id, c.robots, tuple(c.budgets), c.method), c.scenario, c.method)

    def _listed(self, row: ScenarioRow) -> ScenarioRow:
        """``row`` with its listed fields; a row stored before they existed gets them now (built once)."""
        if row.default_budget_m is None or row.gammas is None:
            values = listed(self.catalog.base(row))
            with transaction(self.factory) as db:
                db.execute(update(ScenarioRow).where(ScenarioRow.id == row.id).values(**values))
            for key, value in values.items():
                setattr(row, key, value)
        return row

    def placement(self, row: ScenarioRow) -> str | None:
        """:func:`placement_sentence` of an upload or a drawing (a built-in's depot is the project's own choice)."""
        if row.kind != "upload":
            return None
        return placement_sentence(self.scenario_info(row, note=True)["travel_note"])

    def upload_summary(self, row: ScenarioRow) -> str | None:
        """What was read from an upload or a drawing, in a sentence for the page it returns to: its regions,
        points to visit, fleet and default budget, and how it travels. None for a built-in."""
        if row.kind != "upload":
            return None
        info = self.scenario_info(row)
        base = self.catalog.base(row)
        fleet = (
            "robots start and end at the depot"
            if base.single_depot
            else f"{_count(base.n_robots, 'robot')} with the start and end points the file gives (a session on it "
            f"has {base.n_robots})"
        )
        how = f"travelling by water ({info['margin_m']:g} m off land)" if row.travel == "water" else "in straight lines"
        return (
            f"Read “{row.name}”: {_count(info['regions'], 'region')}, {_count(info['vertices'], 'point')} to visit; "
            f"{fleet}, {info['default_budget_m'] / 1000:.0f} km per robot unless you give a budget (twice the "
            f"distance to the furthest point), {how}. It is listed for this browser only; start a session on it below."
        )

    def land_warning(self, row: ScenarioRow) -> str | None:
        """A warning when points to visit of an upload planned in straight lines lie on the land of its maps
        (by water such points are moved to water or refused, :func:`placement_sentence`); None otherwise."""
        if row.kind != "upload" or row.travel == "water":
            return None
        import shapely
        from shapely.geometry import shape

        geometry = self.land(row)
        if not geometry or not geometry.get("coordinates", geometry.get("geometries")):
            return None
        base = self.catalog.base(row)
        ground = shape(geometry)
        shapely.prepare(ground)
        on = shapely.contains_xy(ground, base.points[:, 0], base.points[:, 1])
        if not on.any():
            return None
        names = sorted({base.regions[int(r)].name for r in base.point_region[on]})
        listed_names = ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")
        return (
            f"{int(on.sum())} of the {len(on)} points to visit lie on land ({listed_names}). The robots are planned "
            "in straight lines, so they will be visited as they are; if the robots are boats, upload the map with "
            "travel by water, which moves points near the shore to water and refuses those inland."
        )

    def scenario_info(self, row: ScenarioRow, *, detail: bool = False, note: bool = False) -> dict[str, Any]:
        """What the scenario list shows of ``row`` (from the row alone) and, with ``detail``, the scenario's
        regions, observation vertices, start and end points and seed (from the scenario built); with ``detail``
        or ``note``, what placing it in water did (:func:`travel_note`)."""
        row = self._listed(row)
        # _listed fills in the listed fields; every row is stored with its depot.
        assert row.default_budget_m is not None and row.gammas is not None and row.depot is not None
        out: dict[str, Any] = {
            "id": row.id,
            "name": row.name,
            "kind": row.kind,
            "regions": row.n_regions,
            "vertices": row.n_points,
            "depot": [float(x) for x in row.depot],
            "default_budget_m": round(row.default_budget_m, 1),
            "attribution": row.attribution,
            "gammas": [float(g) for g in row.gammas],
            "travel": row.travel,
            "margin_m": row.margin_m if row.travel == "water" else None,
            "published": row.kind == "builtin" or bool(row.published),
        }
        if detail or note:
            out["travel_note"] = travel_note(self.catalog.base(row))
        if detail:
            base = self.catalog.base(row)
            out["region_names"] = base.region_names
            out["regions_geojson"] = self.catalog.display(row)
            out["points"] = [
                [float(x), float(y), int(r)] for (x, y), r in zip(base.points, base.point_region, strict=True)
            ]
            out["starts"], out["ends"] = base.starts.tolist(), base.ends.tolist()
            out["seed"] = row.seed
            # By water the distances cannot be recomputed from the points: they are published too, so a script
            # rebuilds the very scenario the server plans on (app.simulate.scenario_from_api).
            out["dist_m"] = base.dist.tolist() if base.routes is not None else None
        return out


def check_reachable(scen: Scenario) -> None:
    """BadInput unless some robot can reach some observation point and come back within its budget.

    Which points a robot can reach is the planner's own decision (its access sets, budgets with their
    round-off slack); a fleet that can reach none would plan empty tours, and every question would be the same.
    """
    if planning.reachable(scen).any():
        return
    reach = planning.single_visit_lengths(scen)
    raise BadInput(
        f"no robot can reach any observation point: the nearest one is {reach.min() / 1000:.1f} km "
        f"there and back, the largest budget is {scen.budgets.max() / 1000:.1f} km"
    )
