"""A question's pair of options as the API and the pages show them, built from a core proposal.

A core :class:`~core.learning.Query` holds two fleets of tours (T_curr, the incumbent, and T_new) and their
features. Here they become the two options ``A`` and ``B`` (GeoJSON tours, lengths, budgets, visits per region,
features) and, for the question page, their two maps. Which side shows the incumbent is drawn from the session
seed and the step, so a session rebuilt anywhere shows the same.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from core import learning
from core.scenario import Scenario

from .. import geo, maps


@dataclass(frozen=True)
class NextPair:
    """A proposal with its two options as the API returns them, and (when rendered ahead) their maps."""

    proposal: learning.Query
    incumbent: str = "A"
    options: dict[str, Any] | None = None
    maps: dict[str, maps.MapParts] | None = None


def build_pair(scen: Scenario, seed: int, proposal: learning.Query) -> NextPair:
    """The options of a proposal; which side shows the incumbent is drawn from the session seed and the step,
    so a rebuilt session shows the same."""
    if proposal.converged:
        return NextPair(proposal)
    assert proposal.new is not None and proposal.phi_new is not None  # a query not converged has both
    rng = np.random.default_rng([int(seed), int(proposal.step), 0x51DE])
    incumbent = "A" if rng.random() < 0.5 else "B"
    other = "B" if incumbent == "A" else "A"
    options = {
        incumbent: _option(scen, proposal.current, proposal.phi_current),
        other: _option(scen, proposal.new, proposal.phi_new),
    }
    return NextPair(proposal, incumbent, {"A": options["A"], "B": options["B"]})


def _option(scen: Scenario, tours: Sequence[np.ndarray], phi: np.ndarray) -> dict[str, Any]:
    fc = geo.tours_geojson(scen, tours)
    return {
        "tours": fc,
        "lengths_m": [f["properties"]["length_m"] for f in fc["features"] if f["properties"]["kind"] == "tour"],
        "budgets_m": [round(float(b), 1) for b in scen.budgets],
        "visits": geo.visits_per_region(scen, tours),
        "features": geo.feature_list(scen, phi),
    }


def differing_regions(options: Mapping[str, Any]) -> list[int]:
    """Indices of the regions the two options visit a different number of times."""
    return [
        a["region"]
        for a, b in zip(options["A"]["visits"], options["B"]["visits"], strict=True)
        if a["visits"] != b["visits"]
    ]


def render_maps(base: maps.Basemap, options: Mapping[str, Any], points: list) -> dict[str, maps.MapParts]:
    """The question page's two maps, drawn from the options' GeoJSON: one frame for both (what both fleets'
    tours visit; the page then pans and zooms them together), the regions where they differ highlighted."""
    frame = maps.tour_frame(base.regions, options["A"]["tours"], options["B"]["tours"])
    differs = set(differing_regions(options))
    return {
        side: maps.render(base, options[side]["tours"], points=points, differs=differs, frame=frame)
        for side in ("A", "B")
    }


def maps_nbytes(parts: Mapping[str, maps.MapParts]) -> int:
    """Estimated memory of a question's rendered maps: their text (one byte a character: folium writes ASCII)."""
    return sum(len(m.html) + len(m.script) + 256 for m in parts.values())
