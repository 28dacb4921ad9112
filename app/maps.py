"""Folium maps drawn from the GeoJSON the API returns (app.geo), embedded in the app's own pages.

Leaflet itself is served by the app from the ``XStatic-Leaflet`` package (static route ``/vendor/leaflet``),
loaded once per page, so folium's CDN links are switched off and maps work without internet. Under the
regions lies the scenario's land (:mod:`app.land`: the GSHHG shoreline stored with the scenario), filled,
on a plain sea; ``TOURPREF_MAP_TILES`` may name an online tile provider (an ``xyzservices`` name) instead.
The land is not written into the page: each map fetches it from the app (``/land/<scenario>.geojson``, tens
of kB), which the browser then keeps, so the two maps of a question and every later question reuse it.

Layers, bottom to top: land, regions (those the two plans of a question visit differently outlined in
dashes), the points to visit, tours (earlier robots wider, underneath; later ones dashed), the depot. A map
is framed on what the tours visit (:func:`tour_frame`).

Escaping: folium puts tooltip text into a JavaScript template literal and sets it as ``innerHTML`` without
escaping, so every text that may come from a user (region names) goes through :func:`js_html_text`, which
escapes HTML and the template-literal metacharacters ``` ` ``` ``$`` ``\\``.
"""

from __future__ import annotations

import html
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from typing import Any

import folium
import numpy as np
import xyzservices
from branca.element import MacroElement
from jinja2 import Template

from . import land

#: Fill of a region on the question maps, and the colour ramp of learned importance on the result map.
REGION_FILL = "#7f93a8"
IMPORTANCE_RAMP = ((0xFF, 0xF3, 0xB0), (0x08, 0x30, 0x6B))  # pale yellow -> dark blue
#: A region the two plans of a question visit a different number of times: a pale fill none of the robot
#: colours uses, and a dashed dark outline, which tells it apart without colour.
DIFFERS_STYLE = {"color": "#1d2733", "weight": 3, "dashArray": "6 4", "fillColor": "#fde68a", "fillOpacity": 0.8}
#: Land filled in sand, the sea left plain (the page's map background).
LAND_STYLE = {"color": "#9c8f6e", "weight": 0.8, "fillColor": "#ece3c8", "fillOpacity": 1.0}


@dataclass(frozen=True)
class Basemap:
    """What every map of one scenario draws under the tours: its display regions (the API's
    ``regions_geojson``), where its land is served (None: no land) and the tile provider setting."""

    regions: dict[str, Any]
    land_url: str | None
    tiles: str | None = None


class _Land(MacroElement):
    """The land layer: fetched from ``url`` (the browser caches it) and drawn in a pane of its own under the
    regions, whenever it arrives."""

    _template = Template(
        """{% macro script(this, kwargs) %}
(function (map, url) {
  if (!map.getPane("land")) map.createPane("land").style.zIndex = 350;
  // One request for all the maps of a page (the browser's cache serves later pages).
  var cache = window.tourprefLand = window.tourprefLand || {};
  cache[url] = cache[url] || fetch(url).then(function (r) { return r.ok ? r.json() : null; });
  cache[url].then(function (geom) {
    if (geom) L.geoJSON(geom, {{ this.options|tojson }}).addTo(map);
  });
})({{ this._parent.get_name() }}, {{ this.url|tojson }});
{% endmacro %}"""
    )

    def __init__(self, url: str) -> None:
        super().__init__()
        self._name = "Land"
        self.url = url
        self.options = {
            "style": LAND_STYLE,
            "pane": "land",
            "interactive": False,  # the regions above take the pointer; land has nothing to say
            "attribution": html.escape(land.ATTRIBUTION),
        }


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


def light_text_on(colour: str) -> bool:
    """Whether white text reads better than black on ``colour`` (``#rrggbb``): the larger WCAG 2 contrast
    ratio. One of the two always reaches 4.58:1, above the 4.5:1 that normal text needs, so every cell of a
    heat map coloured on the importance ramp stays readable (its value is written in it)."""
    channels = [int(colour[i : i + 2], 16) / 255 for i in (1, 3, 5)]
    r, g, b = (c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in channels)
    lum = 0.2126 * r + 0.7152 * g + 0.0722 * b
    return (1.05 / (lum + 0.05)) > ((lum + 0.05) / 0.05)


def bounds(regions: dict[str, Any], *tours: dict[str, Any] | None) -> list[list[float]]:
    """``[[south, west], [north, east]]`` of the regions and every tour given: the frame of a map."""
    xs: list[float] = []
    ys: list[float] = []

    def walk(c: Any) -> None:
        if isinstance(c, (list, tuple)) and c and isinstance(c[0], (int, float)):
            xs.append(float(c[0]))
            ys.append(float(c[1]))
        elif isinstance(c, (list, tuple)):
            for x in c:
                walk(x)

    for fc in (regions, *tours):
        for f in (fc or {}).get("features", []):
            walk(f["geometry"]["coordinates"])
    return [[min(ys), min(xs)], [max(ys), max(xs)]]


def tour_frame(regions: dict[str, Any], *tours: dict[str, Any] | None) -> list[list[float]]:
    """The frame of a map of plans: what the tours visit (their lines, starts and ends), so the regions no
    robot reaches are drawn but do not shrink the tours to a strip. The regions and tours when the tours go
    nowhere (every robot stays at its depot): a frame round one point would zoom in without end."""
    visited = [t for t in tours if t and any(f["properties"].get("kind") == "tour" for f in t["features"])]
    if visited:
        (south, west), (north, east) = frame = bounds({"features": []}, *visited)
        if north - south > 1e-4 or east - west > 1e-4:
            return frame
    return bounds(regions, *tours)


#: Line patterns of the robots' tours after the first (Leaflet's dashArray), so two robots on one route show
#: both, apart from their colours: robot 1 solid, robot 2 the first pattern, and so on round.
ROBOT_DASHES = ("12 8", "2 7", "16 5 3 5")


def robot_dash(robot: int) -> str | None:
    """The dash pattern of robot ``robot``'s line (from 1); None: solid."""
    return None if robot <= 1 else ROBOT_DASHES[(robot - 2) % len(ROBOT_DASHES)]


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


#: A region smaller than this share of the map's frame (its larger side) also gets a marker of fixed size at
#: its centre, so a reef a few hundred metres across stays visible on a map of a hundred kilometres; a region
#: where the plans differ always gets one, with its name beside it.
SMALL_REGION = 0.03


def _small_regions(
    regions: dict[str, Any],
    feats: list[dict[str, Any]],
    frame: list[list[float]],
    differs: Collection[int],
    fills: dict[int, str],
) -> list[folium.GeoJson]:
    """Region markers: one layer for the regions where the plans differ (their names shown beside them) and one
    for the other regions too small to see at the first zoom (names on hover). Returns the layers, not added."""
    import shapely
    from shapely.geometry import shape

    span = max(frame[1][0] - frame[0][0], frame[1][1] - frame[0][1], 1e-9)
    marks: dict[bool, list[dict[str, Any]]] = {True: [], False: []}
    for f, feat in zip(regions["features"], feats, strict=True):
        geom = shape(f["geometry"])
        x0, y0, x1, y1 = geom.bounds
        if feat["id"] in differs or max(x1 - x0, y1 - y0) < SMALL_REGION * span:
            c = shapely.get_coordinates(geom.representative_point())[0]
            point = {"type": "Point", "coordinates": [float(c[0]), float(c[1])]}
            differ = feat["id"] in differs
            key = "name" if differ else "label"  # the name shown beside it, or the label on hover
            marks[differ].append({**feat, "geometry": point, "properties": {key: feat["properties"][key]}})
    layers = []
    for differ, fs in marks.items():
        if not fs:
            continue
        layers.append(
            folium.GeoJson(
                {"type": "FeatureCollection", "features": fs},
                marker=folium.CircleMarker(radius=7),
                style_function=lambda f, d=differ: (
                    DIFFERS_STYLE
                    if d
                    else {"color": "#22313f", "weight": 1.5, "fillOpacity": 0.8, "fillColor": fills[int(f["id"])]}
                ),
                tooltip=None if differ else folium.GeoJsonTooltip(fields=["label"], labels=False),
            )
        )
    return layers


class _Names(MacroElement):
    """Each feature's name beside it, always shown (a permanent tooltip bound to a whole folium layer opens on
    one feature only): right of a dot in the map's left half, left of it in the right half, so a name near the
    map's edge is not cut off by it. The names were escaped for HTML when the features were built
    (:func:`js_html_text`)."""

    _template = Template(
        """{% macro script(this, kwargs) %}
{{ this.layer.get_name() }}.eachLayer(function (l) {
  l.bindTooltip(l.feature.properties.name, {permanent: true, direction: "auto", className: "region-name"});
});
{% endmacro %}"""
    )

    def __init__(self, layer: folium.GeoJson) -> None:
        super().__init__()
        self._name = "Names"
        self.layer = layer


def tile_provider(name: str) -> xyzservices.TileProvider:
    """The ``xyzservices`` provider of that name (``OpenStreetMap.Mapnik``, ``Esri.WorldImagery``, ...);
    ValueError (worded to follow "must be") for an unknown one or one that needs an API key."""
    try:
        provider = xyzservices.providers.query_name(name)
    except ValueError:
        raise ValueError("an xyzservices tile provider name such as OpenStreetMap.Mapnik or OpenTopoMap") from None
    if provider.requires_token():
        raise ValueError("a tile provider that needs no API key (this one does)")
    return provider


def render(
    base: Basemap,
    tours: dict[str, Any] | None,
    *,
    points: Sequence[Sequence[float]] | None = None,
    importance: Sequence[float] | None = None,
    differs: Collection[int] = (),
    frame: list[list[float]] | None = None,
) -> MapParts:
    """A map of the land and regions, optionally the observation vertices, a fleet's tours and region importance.

    ``base.regions`` is :func:`core.io.geojson.regions_geojson` output, ``tours`` is
    :func:`app.geo.tours_geojson` output, ``importance`` (one value per region) colours the regions (result
    page), ``differs`` are the indices of the regions to highlight; ``frame`` (default: :func:`tour_frame`, what
    the tours visit) is the ``[[south, west], [north, east]]`` the map shows first.
    """
    frame = frame or tour_frame(base.regions, tours)
    tiles = tile_provider(base.tiles) if base.tiles else None
    # zoomSnap 0.25: fit the regions closely instead of jumping a whole zoom level out.
    m = folium.Map(tiles=tiles, control_scale=True, zoom_control=True, zoomSnap=0.25, zoomDelta=0.5)
    # Leaflet comes from the page (static files), not folium's CDN links; no glyphicon CSS (no icon markers).
    m.default_js = []
    m.default_css = []
    m.glyphicons_css = ""
    if tiles is None and base.land_url is not None:
        _Land(base.land_url).add_to(m)
    top = max(importance) if importance is not None and len(importance) else 0.0
    feats, fills = [], {}
    for f in base.regions["features"]:
        i = int(f["properties"]["index"])
        name = f["properties"]["name"]
        if importance is not None:
            fills[i], label = importance_colour(importance[i], top), f"{name}: importance {importance[i]:.3f}"
        else:
            fills[i], label = REGION_FILL, name
        if i in differs:
            label += " (the plans differ here)"
        # The label is escaped here because folium's GeoJsonTooltip writes it into innerHTML as it is.
        feats.append(
            {
                "type": "Feature",
                "id": i,
                "geometry": f["geometry"],
                "properties": {"label": js_html_text(label), "name": js_html_text(name)},
            }
        )
    plain = {"color": "#22313f", "weight": 1.5, "fillOpacity": 0.6}
    folium.GeoJson(
        {"type": "FeatureCollection", "features": feats},
        style_function=lambda f: (
            DIFFERS_STYLE if int(f["id"]) in differs else {**plain, "fillColor": fills[int(f["id"])]}
        ),
        tooltip=folium.GeoJsonTooltip(fields=["label"], labels=False),
    ).add_to(m)
    for layer in _small_regions(base.regions, feats, frame, differs, fills):
        layer.add_to(m)
        if any(int(f["id"]) in differs for f in layer.data["features"]):
            _Names(layer).add_to(m)
    # Few folium elements, many features: folium renders a Jinja template per element, a cost a layer per point
    # would multiply by the points, so points are one GeoJSON layer each (all observation points; each robot's
    # visits), never one per point.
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
                    dash_array=robot_dash(props["robot"]),
                    tooltip=folium.Tooltip(js_html_text(tip)),
                ).add_to(m)
                # The visited points: a line drawn by water also passes turn points, which are not stops.
                visited = [coords[i] for i in props["stops"][1:-1]] if "stops" in props else coords[1:-1]
                if visited:
                    _points_layer(
                        visited,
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
    # More room on the right where region names are shown beside their dots, so a name at the frame's edge
    # is not cut off by it, and at the foot, where the scale and the attribution lie over the map.
    m.fit_bounds(frame, padding_top_left=(16, 16), padding_bottom_right=(96 if differs else 16, 40))
    root = m.get_root()
    assert isinstance(root, folium.Figure)  # a Map is always placed in a Figure, which has html and script
    root.render()
    # folium's header (page-wide CSS, 100vw widths) is not used: templates/base.html styles ``.folium-map``.
    return MapParts(html=root.html.render(), script=root.script.render())


# -- the printed plan's map ------------------------------------------------------------------------------------
#: Width of the printed map in SVG user units (CSS pixels): about the width of an A4 page inside its margins.
PRINT_WIDTH = 680


def static_svg(
    regions: dict[str, Any],
    land_geometry: dict[str, Any] | None,
    tours: dict[str, Any],
    importance: Sequence[float],
    width: int = PRINT_WIDTH,
) -> str:
    """The result map as one inline SVG for the printed plan: land, regions shaded by ``importance``, each
    robot's tour in its colour with its stops, and the start and end points, framed as the result map is
    (:func:`tour_frame`, a margin round it). No script and no tiles: it prints as it is shown.

    Plate carrée scaled by the cosine of the frame's middle latitude (true to shape at that latitude, which
    is enough over a survey area). Land outside the frame is cut off before it is written.
    """
    from shapely.geometry import box, mapping, shape

    (south, west), (north, east) = tour_frame(regions, tours)
    pad_x, pad_y = max(0.08 * (east - west), 0.01), max(0.08 * (north - south), 0.01)
    west, east, south, north = west - pad_x, east + pad_x, south - pad_y, north + pad_y
    kx = float(np.cos(np.radians((south + north) / 2)))
    scale = width / ((east - west) * kx)
    height = round((north - south) * scale)

    def pt(c: Sequence[float]) -> tuple[float, float]:
        return (c[0] - west) * kx * scale, (north - c[1]) * scale

    def xy(c: Sequence[float]) -> str:
        x, y = pt(c)
        return f"{x:.1f} {y:.1f}"

    def rings(geom: dict[str, Any]) -> str:
        kind, coords = geom["type"], geom.get("coordinates") or []
        if kind == "GeometryCollection":
            return "".join(rings(g) for g in geom["geometries"])
        polys = [coords] if kind == "Polygon" else coords if kind == "MultiPolygon" else []
        return "".join("M" + "L".join(xy(c) for c in ring) + "Z" for poly in polys for ring in poly)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" width="100%" role="img" '
        f'aria-labelledby="plan-map-title" class="plan-map" data-testid="plan-map">',
        '<title id="plan-map-title">Map of the tours</title>',
        f'<rect width="{width}" height="{height}" fill="#f4f8fb" stroke="#888"/>',
    ]
    if land_geometry:
        frame = box(west, south, east, north)
        cut = shape(land_geometry).intersection(frame).simplify(0.5 / scale)
        if not cut.is_empty:
            d = rings(mapping(cut))
            parts.append(
                f'<path d="{d}" fill="{LAND_STYLE["fillColor"]}" stroke="{LAND_STYLE["color"]}" '
                'stroke-width="0.6" fill-rule="evenodd"/>'
            )
    top = max(importance) if len(importance) else 0.0
    for f in regions["features"]:
        i, geom = int(f["properties"]["index"]), f["geometry"]
        fill = importance_colour(importance[i], top) if i < len(importance) else REGION_FILL
        name = html.escape(str(f["properties"]["name"]))
        if geom["type"] in ("Point", "MultiPoint"):
            pts = [geom["coordinates"]] if geom["type"] == "Point" else geom["coordinates"]
            for c in pts:
                x, y = xy(c).split()
                parts.append(
                    f'<circle cx="{x}" cy="{y}" r="4" fill="{fill}" stroke="#22313f"><title>{name}</title></circle>'
                )
        else:
            parts.append(
                f'<path d="{rings(geom)}" fill="{fill}" fill-opacity="0.75" stroke="#22313f" '
                f'stroke-width="0.8" fill-rule="evenodd"><title>{name}</title></path>'
            )
    lines = [f for f in tours["features"] if f["properties"]["kind"] == "tour"]
    for f in reversed(lines):  # robot 1 on top
        coords, colour = f["geometry"]["coordinates"], f["properties"]["colour"]
        dash = robot_dash(f["properties"]["robot"])
        parts.append(
            f'<polyline points="{" ".join(xy(c).replace(" ", ",") for c in coords)}" fill="none" '
            f'stroke="{colour}" stroke-width="2.2" stroke-linejoin="round"'
            + (f' stroke-dasharray="{dash}"' if dash else "")
            + "/>"
        )
        for j in f["properties"]["stops"][1:-1]:
            x, y = xy(coords[j]).split()
            parts.append(f'<circle cx="{x}" cy="{y}" r="2.4" fill="#fff" stroke="{colour}" stroke-width="1.4"/>')
    for f in tours["features"]:
        if f["properties"]["kind"] == "depot":
            dx, dy = pt(f["geometry"]["coordinates"])
            label = html.escape(str(f["properties"]["name"]))
            parts.append(
                f'<rect x="{dx - 5:.1f}" y="{dy - 5:.1f}" width="10" height="10" fill="#000">'
                f"<title>{label}</title></rect>"
            )
            parts.append(
                f'<text x="{dx + 8:.1f}" y="{dy + 4:.1f}" font-size="12" font-family="sans-serif">{label}</text>'
            )
    parts.append("</svg>")
    return "".join(parts)
