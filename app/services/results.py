"""Results: the learned estimate, the result the API and the result page show, and a session's files.

The estimate is ``core.learning.estimate`` (the default learner's posterior mean, the paper's methods'
Chebyshev centre); a session's state changes only with its revision, so it is memoised per (id, revision).
The files a result page offers (weights as JSON or CSV, tours as GeoJSON or GPX, and per robot its mission for
the boat's autopilot: a ``QGC WPL 110`` waypoint file and a QGroundControl ``.plan``) are built here, and the
tours are the same files ``GET /api/v1/sessions/{id}/tours`` answers.
"""

from __future__ import annotations

import json
import re
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np
from cachetools import LRUCache

from core import learning
from core.features import features, tour_lengths
from core.learning import bayes
from core.scenario import Scenario
from core.users import region_weights

from .. import geo
from ..errors import BadInput, NotFound
from ..models import SessionRow
from .scenarios import Scenarios
from .sessions import Sessions, answer_dict
from .types import Download

#: Learned estimates kept, by count: one per (session, revision), a vector of 3 weights per region, at most
#: 12 kB (500 regions), so 1024 take at most about 12 MB. Result pages and exports read them repeatedly.
ESTIMATE_CACHE_SIZE = 1024

#: The files a session's tours are exported as, by format name, with their media types.
TOUR_MEDIA_TYPES: dict[str, str] = {"geojson": "application/geo+json", "gpx": "application/gpx+xml"}

#: One robot's mission for its autopilot, by format name: (media type, file extension). ``mavlink``: the
#: ``QGC WPL 110`` waypoint file (ArduPilot's ground stations, pymavlink); ``qgc-plan``: QGroundControl's plan.
MISSION_FORMATS: dict[str, tuple[str, str]] = {
    "mavlink": ("text/plain; charset=utf-8", "waypoints"),
    "qgc-plan": ("application/json", "plan"),
}
#: Every format a plan's tours are exported in: the fleet's (GeoJSON, GPX) and one robot's (the missions).
TOUR_FORMATS = (*TOUR_MEDIA_TYPES, *MISSION_FORMATS)

#: The result page's downloads, by name, with their media types; and per robot its mission files,
#: ``robot-<k>.waypoints`` and ``robot-<k>.plan`` (:data:`ROBOT_DOWNLOAD`).
DOWNLOADS: dict[str, str] = {
    "weights.json": "application/json",
    "weights.csv": "text/csv; charset=utf-8",
    **{f"tours.{fmt}": media for fmt, media in TOUR_MEDIA_TYPES.items()},
    "scenario.geojson": "application/geo+json",
}
ROBOT_DOWNLOAD = re.compile(r"robot-([1-9][0-9]?)\.(waypoints|plan)")
#: A mission download's extension -> its format.
MISSION_BY_EXTENSION = {ext: fmt for fmt, (_, ext) in MISSION_FORMATS.items()}


def is_download(name: str) -> bool:
    """Whether ``name`` is one of the result page's downloads (a robot's mission for any robot number)."""
    return name in DOWNLOADS or ROBOT_DOWNLOAD.fullmatch(name) is not None


def check_robot(scenario: Scenario, fmt: str, robot: int | None) -> None:
    """BadInput unless ``robot`` fits ``fmt``: a mission format needs one robot of the fleet (from 1), the
    fleet's formats take none."""
    n = scenario.n_robots
    if fmt in MISSION_FORMATS:
        if robot is None:
            raise BadInput(f"robot is missing: format={fmt} is one robot's mission; give robot=1..{n}")
        if not 1 <= robot <= n:
            raise BadInput(f"robot must be 1..{n} (the plan has {n} robot{'s' if n != 1 else ''}), got {robot}")
    elif robot is not None:
        raise BadInput(f"robot applies only to the missions {sorted(MISSION_FORMATS)}; format={fmt} is the fleet's")


def tours_download(
    scenario: Scenario,
    tours: geo.Tours,
    fmt: str,
    *,
    robot: int | None,
    title: str,
    stem: str,
    fleet_stem: str,
    geojson: Mapping[str, Any],
) -> Download:
    """A plan's tours as a file: the fleet's as GeoJSON (``geojson`` added to the FeatureCollection) or GPX
    (``title`` its name), or robot ``robot``'s mission (:func:`app.geo.mission_waypoints`,
    :func:`app.geo.mission_plan`); named ``<fleet_stem>.<fmt>`` or ``<stem>-robot-<k>.<extension>``."""
    if fmt not in TOUR_FORMATS:
        raise BadInput(f"format must be one of {sorted(TOUR_FORMATS)}, got {fmt!r}")
    check_robot(scenario, fmt, robot)
    if fmt in MISSION_FORMATS:
        assert robot is not None  # check_robot
        media, ext = MISSION_FORMATS[fmt]
        if fmt == "mavlink":
            body = geo.mission_waypoints(scenario, tours, robot)
        else:
            body = json.dumps(geo.mission_plan(scenario, tours, robot), indent=4)
        return Download(body, media, f"{stem}-robot-{robot}.{ext}")
    if fmt == "geojson":
        body = json.dumps({**geo.tours_geojson(scenario, tours), **geojson}, indent=2)
    else:
        body = geo.tours_gpx(scenario, tours, title)
    return Download(body, TOUR_MEDIA_TYPES[fmt], f"{fleet_stem}.{fmt}")


def _sureness(belief: bayes.RegionBelief | None, i: int) -> dict[str, Any]:
    """How sure the shipped learner is of region ``i``'s share: its 90 % interval, whether any answer involved
    the region and the person's mark; ``None`` values for learners without a posterior."""
    if belief is None:
        return {"share_low": None, "share_high": None, "answered": None, "mark": None}
    return {
        "share_low": round(float(belief.low[i]), 4),
        "share_high": round(float(belief.high[i]), 4),
        "answered": bool(belief.touched[i]),
        "mark": belief.marks[i] or None,
    }


class Results:
    """Sessions' learned estimates (kept per process, by revision), results and files."""

    def __init__(self, scenarios: Scenarios, sessions: Sessions) -> None:
        self.scenarios = scenarios
        self.sessions = sessions
        #: Learned estimates by (session id, revision), at most :data:`ESTIMATE_CACHE_SIZE`.
        self._estimates: LRUCache[tuple[str, int], np.ndarray] = LRUCache(ESTIMATE_CACHE_SIZE)
        #: cachetools LRUs are not thread-safe (a lookup reorders them): every access to the cache holds this.
        self._estimates_lock = threading.Lock()

    def weights(self, sess: SessionRow) -> np.ndarray:
        """The learned estimate, memoised per session revision."""
        key = (sess.id, int(sess.revision))
        with self._estimates_lock:
            hit = self._estimates.get(key)
        if hit is None:
            hit = learning.estimate(self.sessions.scenario_of(sess), learning.LearnerState.from_dict(sess.state))
            with self._estimates_lock:
                self._estimates[key] = hit
        return hit.copy()

    def weights_at(self, session_id: str, revision: int) -> np.ndarray:
        """A session's learned weights at ``revision``; the session row (with its learner state) is read only on
        a miss (a study's participants, whose revisions are read without their state)."""
        with self._estimates_lock:
            hit = self._estimates.get((session_id, revision))
        if hit is not None:
            return hit.copy()
        return self.weights(self.sessions.load(session_id))

    def result(self, sess: SessionRow) -> dict[str, Any]:
        """:class:`app.schemas.ResultOut`: weights, each region's importance (the sum of its weights over the
        decays), the current best tours (T_curr) with their lengths, visits and features, and the answers."""
        scen = self.sessions.scenario_of(sess)
        state = learning.LearnerState.from_dict(sess.state)
        w = self.weights(sess)
        imp = region_weights(scen, w)
        tours = state.tours()
        belief = bayes.region_belief(scen, state) if sess.method == "default" else None
        return {
            "id": sess.id,
            "status": sess.status,
            "scenario_id": sess.scenario_id,
            "method": sess.method,
            "user_model": sess.user_model,
            "answered": sess.answered,
            "questions": sess.questions,
            "weights": geo.weights_table(scen, w),
            "estimate": learning.estimate_kind(sess.method),
            "importance": [
                {"region": r.name, "importance": float(v), **_sureness(belief, i)}
                for i, (r, v) in enumerate(zip(scen.regions, imp, strict=True))
            ],
            "tours": geo.tours_geojson(scen, tours),
            "lengths_m": [round(float(x), 1) for x in tour_lengths(scen, tours)],
            "budgets_m": [round(float(b), 1) for b in scen.budgets],
            "visits": geo.visits_per_region(scen, tours),
            "features": geo.feature_list(scen, features(scen, tours)),
            "answers": [answer_dict(a) for a in self.sessions.answers(sess)],
            "attribution": sess.scenario.attribution,
        }

    def tours_file(self, sess: SessionRow, fmt: str, robot: int | None = None) -> Download:
        """The session's current best tours (T_curr, the ones its result shows) as a file (:func:`tours_download`).

        ``geojson``: :func:`app.geo.tours_geojson` (a ``LineString`` per robot from the depot and back, and
        the depot ``Point``), with the scenario's attribution when it has one. ``gpx``: GPX 1.1 from
        :func:`app.geo.tours_gpx` (a waypoint per visited vertex and one route per robot). ``mavlink`` and
        ``qgc-plan``: robot ``robot``'s mission (numbered from 1).
        """
        if fmt not in TOUR_FORMATS:  # before the scenario is built
            raise BadInput(f"format must be one of {sorted(TOUR_FORMATS)}, got {fmt!r}")
        scen = self.sessions.scenario_of(sess)
        tours = learning.LearnerState.from_dict(sess.state).tours()
        attribution = {"attribution": sess.scenario.attribution} if sess.scenario.attribution else {}
        return tours_download(
            scen,
            tours,
            fmt,
            robot=robot,
            title=f"TourPref session {sess.id}: {sess.scenario.name}",
            stem=f"tourpref-{sess.id}",
            fleet_stem=f"tourpref-{sess.id}-tours",
            geojson=attribution,
        )

    def session_file(self, sess: SessionRow, name: str) -> Download:
        """One of the result page's :data:`DOWNLOADS`: the learned weights (JSON or CSV), the tours, or the
        scenario as GeoJSON (a drawn one as it was drawn)."""
        if not is_download(name):
            raise NotFound(
                f"no download named {name!r}; choose one of {sorted(DOWNLOADS)} or robot-<k>.waypoints/.plan"
            )
        if (mission := ROBOT_DOWNLOAD.fullmatch(name)) is not None:
            return self.tours_file(sess, MISSION_BY_EXTENSION[mission.group(2)], int(mission.group(1)))
        if name == "scenario.geojson":
            return self.scenarios.scenario_file(sess.scenario)
        if name.startswith("tours."):
            return self.tours_file(sess, name.removeprefix("tours."))
        scen = self.sessions.scenario_of(sess)
        w = self.weights(sess)
        body = (
            geo.weights_csv(scen, w)
            if name.endswith(".csv")
            else json.dumps(
                {
                    "session": sess.id,
                    "scenario": sess.scenario.name,
                    "method": sess.method,
                    "answered": sess.answered,
                    "attribution": sess.scenario.attribution,
                    "weights": geo.weights_table(scen, w),
                },
                indent=2,
            )
        )
        return Download(body, DOWNLOADS[name], f"tourpref-{sess.id}-{name}")
