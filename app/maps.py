"""Folium maps drawn from the GeoJSON the API returns (app.geo), embedded in the app's own pages.

Leaflet itself is served by the app from the ``XStatic-Leaflet`` package (static route ``/vendor/leaflet``),
loaded once per page, so folium's CDN links are switched off and maps work without internet. There is no
basemap unless ``TOURPREF_MAP_TILES`` names one (tiles come from the internet).

Escaping: folium puts tooltip text into a JavaScript template literal and sets it as ``innerHTML`` without
escaping, so every text that may come from a user (region names) goes through :func:`js_html_text`, which
escapes HTML and the template-literal metacharacters ``` ` ``` ``$`` ``\\``.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import folium
import numpy as np

#: Fill of a region on the question maps, and the colour ramp of learned importance on the result map.
REGION_FILL = "#8da0b3"
IMPORTANCE_RAMP = ((0xFF, 0xF3, 0xB0), (0x08, 0x30, 0x6B))  # pale yellow -> dark blue


@dataclass(frozen=True)
class MapParts:
    """A folium map for a page: the map ``<div>`` and its script (Leaflet and CSS come from the page)."""

    html: str
    script: str


def js_html_text(text: object) -> str:
    """``text`` safe inside folium's tooltip template literal and as HTML."""
    return html.escape(str(text), quote=True).replace("\\", "&#92;").replace("`", "&#96;").replace("$", "&#36;")


def importance_colour(value: float, top: float) -> str:
    """Hex colour of ``value`` on the light-to-dark ramp, scaled to the largest importance ``top``."""
    t = 0.0 if top <= 0 else float(np.clip(value / top, 0.0, 1.0))
    (r0, g0, b0), (r1, g1, b1) = IMPORTANCE_RAMP
    return f"#{round(r0 + t * (r1 - r0)):02x}{round(g0 + t * (g1 - g0)):02x}{round(b0 + t * (b1 - b0)):02x}"


def _bounds(regions: dict[str, Any], tours: dict[str, Any] | None) -> list[list[float]]:
    xs: list[float] = []
    ys: list[float] = []

    def walk(c: Any) -> None:
        if isinstance(c, (list, tuple)) and c and isinstance(c[0], (int, float)):
            xs.append(float(c[0]))
            ys.append(float(c[1]))
        elif isinstance(c, (list, tuple)):
            for x in c:
                walk(x)

    for fc in (regions, tours):
        for f in (fc or {}).get("features", []):
            walk(f["geometry"]["coordinates"])
    return [[min(ys), min(xs)], [max(ys), max(xs)]]


def _points_layer(lonlats: Sequence[Sequence[float]], style: dict[str, Any]) -> folium.GeoJson:
    """One GeoJSON layer of circle markers at ``lonlats``."""
    fc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {},
                "geometry": {"type": "Point", "coordinates": [float(c[0]), float(c[1])]},
            }
            for c in lonlats
        ],
    }
    return folium.GeoJson(fc, marker=folium.CircleMarker(), style_function=lambda _f: style)


def render(
    regions: dict[str, Any],
    tours: dict[str, Any] | None,
    *,
    points: Sequence[Sequence[float]] | None = None,
    importance: Sequence[float] | None = None,
    tiles: str | None = None,
) -> MapParts:
    """A map of the regions, optionally the observation vertices, a fleet's tours and region importance.

    ``regions`` is :func:`core.io.geojson.regions_geojson` output, ``tours`` is :func:`app.geo.tours_geojson`
    output, ``importance`` (one value per region) colours the regions (result page).
    """
    # zoomSnap 0.25: fit the regions closely instead of jumping a whole zoom level out.
    m = folium.Map(tiles=tiles, control_scale=True, zoom_control=True, zoomSnap=0.25, zoomDelta=0.5)
    # Leaflet comes from the page (static files), not folium's CDN links; no glyphicon CSS (no icon markers).
    m.default_js = []
    m.default_css = []
    m.glyphicons_css = ""
    top = max(importance) if importance is not None and len(importance) else 0.0
    feats, fills = [], {}
    for f in regions["features"]:
        i = int(f["properties"]["index"])
        name = f["properties"]["name"]
        if importance is not None:
            fills[i], label = importance_colour(importance[i], top), f"{name}: importance {importance[i]:.3f}"
        else:
            fills[i], label = REGION_FILL, name
        # The label is escaped here because folium's GeoJsonTooltip writes it into innerHTML as it is.
        feats.append(
            {"type": "Feature", "id": i, "geometry": f["geometry"], "properties": {"label": js_html_text(label)}}
        )
    folium.GeoJson(
        {"type": "FeatureCollection", "features": feats},
        style_function=lambda f: {
            "color": "#34495e",
            "weight": 1,
            "fillColor": fills[int(f["id"])],
            "fillOpacity": 0.55,
        },
        tooltip=folium.GeoJsonTooltip(fields=["label"], labels=False),
    ).add_to(m)
    # Few folium elements, many features: folium renders a Jinja template per element (about 1 ms each), so
    # points are one GeoJSON layer each (all observation points; each robot's visits), never one per point.
    if points:
        _points_layer(
            points, {"radius": 2, "color": "#555", "weight": 1, "fillColor": "#555", "fillOpacity": 0.8}
        ).add_to(m)
    if tours is not None:
        n_tours = sum(1 for f in tours["features"] if f["properties"].get("kind") == "tour")
        for f in tours["features"]:
            props = f["properties"]
            if props.get("kind") == "tour":
                coords = f["geometry"]["coordinates"]
                tip = f"Robot {props['robot']}: {props['length_m'] / 1000:.1f} km of {props['budget_m'] / 1000:.1f} km"
                # Earlier robots are drawn wider (and underneath), so two robots on one route show both colours.
                width = 3 + 3 * (n_tours - props["robot"])
                folium.PolyLine(
                    [(c[1], c[0]) for c in coords],
                    color=props["colour"],
                    weight=width,
                    opacity=0.9,
                    tooltip=folium.Tooltip(js_html_text(tip)),
                ).add_to(m)
                if len(coords) > 2:
                    _points_layer(
                        coords[1:-1],
                        {"radius": 4, "color": props["colour"], "weight": 2, "fillColor": "#ffffff", "fillOpacity": 1},
                    ).add_to(m)
            elif props.get("kind") == "depot":
                lon, lat = f["geometry"]["coordinates"]
                folium.CircleMarker(
                    (lat, lon),
                    radius=7,
                    color="#000",
                    weight=2,
                    fill=True,
                    fill_color="#ffd700",
                    fill_opacity=1,
                    tooltip=folium.Tooltip(js_html_text(props.get("name", "Depot"))),  # which robots start or end
                ).add_to(m)
    m.fit_bounds(_bounds(regions, tours), padding=(10, 10))
    root = m.get_root()
    assert isinstance(root, folium.Figure)  # a Map is always placed in a Figure, which has html and script
    root.render()
    # folium's header (page-wide CSS, 100vw widths) is not used: templates/base.html styles ``.folium-map``.
    return MapParts(html=root.html.render(), script=root.script.render())
