"""app/maps.py: folium maps from the API's GeoJSON, offline, with user text escaped."""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from app import geo, maps
from app.catalog import display_regions
from core.io import geojson as G
from core.planning import solve


def test_js_html_text_neutralises_html_and_template_literals() -> None:
    out = maps.js_html_text('<b onclick="x">${alert(1)}`\\')
    for bad in ("<", ">", '"', "${", "`", "\\"):
        assert bad not in out
    assert out.startswith("&lt;b onclick=&quot;x&quot;&gt;")


def test_text_on_every_importance_colour_has_the_contrast_normal_text_needs() -> None:
    def luminance(hexcolour: str) -> float:
        c = [int(hexcolour[i : i + 2], 16) / 255 for i in (1, 3, 5)]
        r, g, b = (x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4 for x in c)
        return 0.2126 * r + 0.7152 * g + 0.0722 * b

    for v in np.linspace(0, 1, 101):
        colour = maps.importance_colour(float(v), 1.0)
        text = 1.0 if maps.light_text_on(colour) else 0.0  # luminance of white or black
        hi, lo = sorted((luminance(colour), text), reverse=True)
        assert (hi + 0.05) / (lo + 0.05) >= 4.5, colour
    assert maps.light_text_on("#08306b") and not maps.light_text_on("#fff3b0")  # the ramp's two ends


def test_importance_colour_ramp_is_monotone() -> None:
    cols = [maps.importance_colour(v, 1.0) for v in np.linspace(0, 1, 6)]
    rgb = [tuple(int(c[i : i + 2], 16) for i in (1, 3, 5)) for c in cols]
    assert rgb[0] == maps.IMPORTANCE_RAMP[0] and rgb[-1] == maps.IMPORTANCE_RAMP[1]
    assert all(sum(a) > sum(b) for a, b in pairwise(rgb))  # darker as importance grows
    assert maps.importance_colour(5.0, 0.0) == cols[0]  # no information: the lightest


def test_render_draws_every_layer_and_loads_nothing_from_outside() -> None:
    scen = G.demo(robots=2)
    tours = solve(scen, np.ones(scen.n_features), solver="greedy").tours
    parts = maps.render(
        maps.Basemap(display_regions(scen), "/land/demo.geojson"),
        geo.tours_geojson(scen, tours),
        points=scen.points.tolist(),
        importance=list(np.linspace(0, 1, scen.n_regions)),
    )
    assert 'class="folium-map"' in parts.html
    assert "http://" not in parts.script and "https://" not in parts.script  # no tiles, no CDN
    assert parts.script.count("L.polyline(") == 2
    for colour in geo.ROBOT_COLOURS[:2]:
        assert colour in parts.script
    assert maps.importance_colour(1.0, 1.0) in parts.script
    # the land: fetched from the app (never written into the page), filled, attributed
    assert '"/land/demo.geojson"' in parts.script and maps.LAND_STYLE["fillColor"] in parts.script
    assert "GSHHG" in parts.script


def test_hostile_region_name_is_escaped_in_the_script() -> None:
    hostile = "</script><script>alert(1)</script>${alert(2)}"
    fc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"index": 0, "name": hostile},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [[[146, -18], [146.1, -18], [146.1, -17.9], [146, -18]]],
                },
            }
        ],
    }
    parts = maps.render(maps.Basemap(fc, None), None)
    assert "</script>" not in parts.script and "<script>" not in parts.script
    assert "${alert" not in parts.script


def test_tiles_setting_draws_online_tiles_instead_of_the_land() -> None:
    scen = G.demo()
    regions, shore = display_regions(scen), "/land/demo.geojson"
    online = maps.render(maps.Basemap(regions, shore, "OpenStreetMap.Mapnik"), None).script
    assert "L.tileLayer(" in online and "tile.openstreetmap.org" in online and "GSHHG" not in online
    offline = maps.render(maps.Basemap(regions, shore), None).script
    assert "L.tileLayer(" not in offline and "GSHHG" in offline


def test_regions_where_the_plans_differ_are_outlined_in_dashes() -> None:
    scen = G.demo()
    base = maps.Basemap(display_regions(scen), None)
    parts = maps.render(base, None, differs={0, 3})
    assert '"dashArray": "6 4"' in parts.script and parts.script.count("(the plans differ here)") == 2
    assert '"dashArray": "6 4"' not in maps.render(base, None).script


def _tour(robot: int, coords: list[list[float]]) -> dict:
    props = {"kind": "tour", "robot": robot, "colour": geo.ROBOT_COLOURS[robot - 1], "length_m": 1.0, "budget_m": 2.0}
    return {"type": "Feature", "properties": props, "geometry": {"type": "LineString", "coordinates": coords}}


def test_a_map_is_framed_on_what_the_tours_visit_not_on_every_region() -> None:
    scen = G.demo()
    regions = display_regions(scen)
    everything = maps.bounds(regions)
    # A tour through a corner of the map: the frame is that tour's box, far smaller than all the regions'.
    (s, w), _ = everything
    tours = {"type": "FeatureCollection", "features": [_tour(1, [[w, s], [w + 0.05, s + 0.04], [w, s]])]}
    assert maps.tour_frame(regions, tours) == [[s, w], [s + 0.04, w + 0.05]]
    # Both options of a question share one frame: the box of both their tours.
    other = {"type": "FeatureCollection", "features": [_tour(1, [[w, s], [w + 0.1, s + 0.01], [w, s]])]}
    assert maps.tour_frame(regions, tours, other) == [[s, w], [s + 0.04, w + 0.1]]
    # Tours that go nowhere (a robot that stays at its depot) fall back to the regions round them.
    idle = {"type": "FeatureCollection", "features": [_tour(1, [[w, s], [w, s]])]}
    assert maps.tour_frame(regions, idle) == everything
    assert maps.tour_frame(regions, None) == everything


def test_robot_lines_after_the_first_are_dashed_on_the_maps_and_the_printed_plan() -> None:
    assert maps.robot_dash(1) is None
    assert len({maps.robot_dash(k) for k in range(2, 2 + len(maps.ROBOT_DASHES))}) == len(maps.ROBOT_DASHES)
    assert "6 4" not in maps.ROBOT_DASHES  # the pattern of a region where the plans differ
    scen = G.demo(robots=2)
    tours = solve(scen, np.ones(scen.n_features), solver="greedy").tours
    fc = geo.tours_geojson(scen, tours)
    script = maps.render(maps.Basemap(display_regions(scen), None), fc).script
    assert script.count(f'"dashArray": "{maps.robot_dash(2)}"') == 1
    svg = maps.static_svg(display_regions(scen), None, fc, [1.0] * scen.n_regions)
    assert svg.count(f'stroke-dasharray="{maps.robot_dash(2)}"') == 1
