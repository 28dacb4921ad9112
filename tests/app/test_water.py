"""Scenarios that travel by water through the service: placed in water, said so, refused when they cannot be,
and every tour a person is shown or takes to the field keeps clear of the full-resolution shore."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, shape
from sqlalchemy import func, select

from app.errors import BadInput
from app.models import ScenarioRow
from app.services.scenarios import placement_sentence
from core.geography import sea, shoreline
from core.geography.shore import box_of

from .conftest import sea_upload

NS = {"g": "http://www.topografix.com/GPX/1/1"}


def _rows(svc) -> int:
    with svc.factory() as db:
        return db.scalar(select(func.count()).select_from(ScenarioRow))


def _land_near(scen):
    """The GSHHG land (full resolution, not grown) around a scenario, in its gnomonic plane."""
    place = sea.placement(scen.nodes)
    parts = shoreline.pieces(box_of(scen.nodes))
    land = shapely.union_all([shapely.transform(p, place.shore.proj.forward) for lv in (1, 3) for p in parts[lv]])
    shapely.prepare(land)
    return place.shore.proj, land


def _too_near(lines_lonlat, proj, land, margin):
    legs = np.array([LineString(proj.forward(np.asarray(c))) for c in lines_lonlat], dtype=object)
    return int(shapely.dwithin(legs, land, margin * 0.999).sum())


def test_an_upload_by_water_is_placed_in_water_and_says_what_moved(make_services) -> None:
    svc = make_services(TOURPREF_PREFETCH="0")
    row = svc.scenarios.create_scenario(sea_upload(), [145.7806, -16.9211], name="reefs")
    info = svc.scenarios.scenario_info(row, note=True)
    assert info["travel"] == "water" and info["margin_m"] == sea.MARGIN_M
    note = info["travel_note"]
    depot = [m for m in note["moved"] if m["what"] == "the depot"]
    assert depot and 0 < depot[0]["metres"] < sea.MAX_MOVE_M
    assert "the depot was on land" in placement_sentence(note).lower()
    with svc.factory() as db:
        assert db.scalar(select(ScenarioRow.water).where(ScenarioRow.id == row.id))  # stored with the row
    detail = svc.scenarios.scenario_info(row, detail=True)
    assert len(detail["dist_m"]) == svc.catalog.base(row).n_nodes  # a script can rebuild the distances
    again = json.loads(svc.scenarios.scenario_file(row).body)
    assert again["travel"] == "water" and again["margin_m"] == sea.MARGIN_M


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"depot": [133.88, -23.70]}, r"the depot at .* is on land, .* km from water"),  # Alice Springs
        (
            {
                "features": [
                    {"type": "Feature", "properties": {"name": "Dry"}, "geometry": {"type": "Point", "coordinates": c}}
                    for c in ([145.45, -17.27], [145.50, -17.30])  # the Atherton Tableland
                ]
            },
            r"feature 0 \('Dry'\), point 1 at .* is on land",
        ),
        ({"travel": "boat"}, r"travel must be one of \['water', 'air'\]"),
        ({"margin_m": -5}, r"margin_m must be a number of metres from 0 to 2000"),
        ({"margin_m": "wide"}, r"margin_m must be a number"),
    ],
    ids=["depot inland", "every point on land", "travel", "margin below 0", "margin not a number"],
)
def test_an_upload_that_cannot_sail_is_refused_naming_why_and_stores_nothing(make_services, change, message) -> None:
    svc = make_services(TOURPREF_PREFETCH="0")
    before = _rows(svc)
    data = {**sea_upload(), **change}
    with pytest.raises(BadInput, match=message):
        svc.scenarios.create_scenario(data, data["depot"], name="bad")
    assert _rows(svc) == before


def test_air_is_kept_when_asked_for(make_services) -> None:
    svc = make_services(TOURPREF_PREFETCH="0")
    row = svc.scenarios.create_scenario({**sea_upload(), "travel": "air"}, [145.7806, -16.9211], name="flying")
    scen = svc.catalog.base(row)
    assert row.travel == "air" and scen.routes is None
    assert svc.scenarios.scenario_info(row)["margin_m"] is None


def _first_question_lines(svc, sess):
    cur = svc.loop.current(sess)
    assert cur.query is not None
    lines = []
    for opt in cur.query.options.values() if isinstance(cur.query.options, dict) else cur.query.options:
        for f in opt["tours"]["features"]:
            if f["properties"]["kind"] == "tour":
                assert f["properties"]["travel"] == "water"
                lines.append(f["geometry"]["coordinates"])
    return lines


def test_questions_results_and_field_files_keep_clear_of_the_shore(make_services) -> None:
    """An upload round Green Island and a drawing round Fitzroy Island: both options of the first question, the
    result's GeoJSON and GPX routes: no drawn leg comes within the margin of the GSHHG full-resolution land."""
    svc = make_services(TOURPREF_PREFETCH="0")
    row = svc.scenarios.create_scenario(sea_upload(), [145.7806, -16.9211], name="reefs")
    up, _ = svc.sessions.create_session(row.id, robots=2, questions=3, user_model="deterministic")
    drawing = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "Fitzroy north"},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [
                        [[145.99, -16.90], [146.03, -16.90], [146.03, -16.87], [145.99, -16.87], [145.99, -16.90]]
                    ],
                },
            },
            {
                "type": "Feature",
                "properties": {"name": "Fitzroy south"},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [
                        [[145.98, -16.96], [146.02, -16.96], [146.02, -16.93], [145.98, -16.93], [145.98, -16.96]]
                    ],
                },
            },
        ],
        "depot": [145.7806, -16.9211],
    }
    drawn, _ = svc.sessions.create_drawn_session(
        drawing, name="drawn", robots=1, budgets=None, questions=3, user_model="deterministic"
    )
    for sess in (up, drawn):
        scen = svc.sessions.scenario_of(sess)
        proj, land = _land_near(scen)
        margin = scen.routes.margin_m
        lines = _first_question_lines(svc, sess)
        assert lines and _too_near(lines, proj, land, margin) == 0
        straight = [scen.nodes[[a, b]] for a in range(scen.n_nodes) for b in range(a + 1, scen.n_nodes)]
        assert _too_near(straight, proj, land, 0.0) > 0  # the straight legs here do cross land
        fc = json.loads(svc.results.tours_file(svc.sessions.load(sess.id), "geojson").body)
        result = [f["geometry"]["coordinates"] for f in fc["features"] if f["properties"]["kind"] == "tour"]
        assert _too_near(result, proj, land, margin) == 0
        gpx = ET.fromstring(svc.results.tours_file(svc.sessions.load(sess.id), "gpx").body)
        routes = [
            [[float(p.get("lon")), float(p.get("lat"))] for p in r.findall("g:rtept", NS)]
            for r in gpx.findall("g:rte", NS)
        ]
        assert routes and _too_near(routes, proj, land, margin) == 0
        stops = [
            [p for p in r.findall("g:rtept", NS) if p.find("g:type", NS).text == "stop"]
            for r in gpx.findall("g:rte", NS)
        ]
        assert [len(s) for s in stops] == [
            len(line)
            for line in (f["properties"]["stops"] for f in fc["features"] if f["properties"]["kind"] == "tour")
        ]
        for f in fc["features"]:
            if f["properties"]["kind"] == "tour":
                assert shape(f["geometry"]).is_valid
