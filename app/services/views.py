"""What the question, result, study and admin pages show, built from a session's stored question, its result, a
study's computed view, or the lists of sessions, studies and scenarios.

:class:`Views` is the service the routes of these pages call: it asks the loop for the current question, the
results for the result, the studies for their view, and puts together what the page shows. The pages'
templates only lay these out: per option its map, per robot its colour, length and budget, the
visits per region side by side and, above the maps, one sentence saying in words how plan B's visits differ
from plan A's; on the result page the regions by importance with their weights per decay; on a study's
dashboard the participants x regions heat map, the two group plans on maps and the shares.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import date, datetime
from typing import Any

import numpy as np

from core import learning
from core.scenario import Scenario

from .. import geo, maps
from ..models import QueryRow, SessionRow, StudyRow
from .export import Admin
from .loop import Loop
from .results import Results
from .scenarios import Scenarios
from .sessions import Sessions, current_marks
from .studies import Studies


def to_minute(value: str | datetime | None) -> str:
    """A timestamp (a datetime or the API's ISO 8601 text) to the minute, in UTC: "2026-12-25 14:50 UTC"."""
    if value is None:
        return ""
    t = value if isinstance(value, datetime) else datetime.fromisoformat(value.replace("Z", "+00:00"))
    return t.strftime("%Y-%m-%d %H:%M") + " UTC"


def robot_rows(lengths_m: Sequence[float], budgets_m: Sequence[float]) -> list[dict[str, Any]]:
    """Per robot: its number, colour (as on the maps), tour length and budget in km, and the budget's share used."""
    return [
        {
            "robot": k + 1,
            "colour": geo.ROBOT_COLOURS[k % len(geo.ROBOT_COLOURS)],
            "length_km": length / 1000,
            "budget_km": budget / 1000,
            "share": (length / budget if budget > 0 else 0.0),
        }
        for k, (length, budget) in enumerate(zip(lengths_m, budgets_m, strict=True))
    ]


#: Regions the printed plan lists by learned importance, the most important first.
PRINTED_TOP_REGIONS = 5

#: Regions named in the sentence above the maps, largest changes first; the rest are counted.
SENTENCE_REGIONS = 3


def _times(n: int) -> str:
    return {1: "once", 2: "twice"}.get(n, f"{n} times")


def difference_sentence(visits_a: Sequence[Mapping[str, Any]], visits_b: Sequence[Mapping[str, Any]]) -> str:
    """Plan B against plan A in words, from their visits per region (``{name, visits}`` in region order):
    "Compared with plan A, plan B visits Ramsay Bay 6 more times and skips Scott Reef."

    The regions whose visit counts differ most are named (at most :data:`SENTENCE_REGIONS`, ties in region
    order), the others counted; when no count differs the plans differ only in their routes.
    """
    changes = []
    for i, (a, b) in enumerate(zip(visits_a, visits_b, strict=True)):
        na, nb, name = int(a["visits"]), int(b["visits"]), str(a["name"])
        if na == nb:
            continue
        if na == 0:
            verb, what = "adds", name + (f" ({nb} visits)" if nb > 1 else "")
        elif nb == 0:
            verb, what = "skips", name
        elif nb > na:
            verb, what = "visits", f"{name} {_times(nb - na)} more" if nb - na <= 2 else f"{name} {nb - na} more times"
        else:
            verb, what = "visits", f"{name} once less" if na - nb == 1 else f"{name} {na - nb} fewer times"
        changes.append((-abs(nb - na), i, verb, what))
    if not changes:
        return "Both plans visit every region the same number of times; only their routes differ."
    changes.sort()
    shown = changes[:SENTENCE_REGIONS]
    shown.sort(key=lambda c: ("visits", "adds", "skips").index(c[2]))  # one verb for each kind of change
    named, verb_before = [], ""
    for _, _, verb, what in shown:
        named.append(what if verb == verb_before else f"{verb} {what}")
        verb_before = verb
    rest = len(changes) - len(shown)
    if rest:
        named.append(f"differs in {rest} other region{'s' if rest > 1 else ''}")
    listed = named[0] if len(named) == 1 else ", ".join(named[:-1]) + " and " + named[-1]
    return f"Compared with plan A, plan B {listed}."


def shared_stops(tours: Mapping[str, Any]) -> list[str]:
    """Per pair of robots whose tours (:func:`app.geo.tours_geojson`) stop at the same points, in words:
    "robot 2 repeats 29 of robot 1's 30 stops"."""
    stops = {
        int(f["properties"]["robot"]): set(f["properties"]["vertices"])
        for f in tours["features"]
        if f["properties"].get("kind") == "tour"
    }
    said = []
    for i in sorted(stops):
        for j in sorted(stops):
            if j > i and (common := len(stops[i] & stops[j])):
                said.append(f"robot {j} repeats {common} of robot {i}'s {len(stops[i])} stops")
    return said


def repeat_worth(scenario: Scenario, w: np.ndarray) -> tuple[float, float] | None:
    """What a region's second and third visit add, against its first, under the weights ``w`` (region-major,
    one per decay): ``sum_ij w_ij gamma_j^c / sum_ij w_ij`` for c = 1, 2, the regions counted by their weight
    (:func:`core.features.gain_table`'s columns, summed). None when every weight is zero."""
    table = np.asarray(w, dtype=float).reshape(scenario.n_regions, len(scenario.gammas))
    g = np.asarray(scenario.gammas, dtype=float)
    first = float(table.sum())
    if first <= 0:
        return None
    return float((table @ g).sum() / first), float((table @ g**2).sum() / first)


def repeat_sentence(
    plans: Mapping[str, Mapping[str, Any]], visits: Mapping[str, Sequence[Mapping[str, Any]]], worth: Any, answered: int
) -> str | None:
    """One line on repeated visits, or None when no robot shares a stop and no region is visited twice.

    ``plans``: each plan's tours by its name ("plan A", or "" for the result's single plan); ``visits`` its
    visits per region; ``worth``: :func:`repeat_worth` of the person's learned weights (``answered`` answers
    so far; before the first one it is the learner's starting guess)."""
    shared = [
        f"{name + ': ' if name else ''}{', '.join(pairs)}" for name, t in plans.items() if (pairs := shared_stops(t))
    ]
    again = any(int(v["visits"]) > 1 for vs in visits.values() for v in vs)
    if not shared and not again:
        return None
    head = (
        "; ".join(shared)[:1].upper() + "; ".join(shared)[1:] + " (each robot's stop is a visit of its own)."
        if shared
        else "Some regions are visited more than once."
    )
    if worth is None:
        return head
    second, third = worth
    whose = "To you, from your answers so far," if answered else "Before your first answer TourPref assumes that"
    return (
        f"{head} {whose} a region's second visit is worth about {100 * second:.0f} % of its first, "
        f"and a third about {100 * third:.0f} %."
    )


#: How each decay's share of a region's importance is named on the result page, by its gamma: what a repeat
#: visit of the region is worth in that part.
DECAY_WORDS = {
    0.001: "only the first visit counts",
    0.5: "each visit worth half the one before",
    1.0: "every visit counts the same",
}
#: The colours of the decays' parts of an importance bar, darkest for the first decay (colour-blind safe blues
#: of one hue, told apart by lightness).
DECAY_COLOURS = ("#08306b", "#3a7dbf", "#a9cde9")


def decay_words(gamma: float) -> str:
    """The words for a decay: those of :data:`DECAY_WORDS`, else "visit k worth gamma^(k-1) of the first"."""
    for g, words in DECAY_WORDS.items():
        if abs(g - gamma) < 1e-9:
            return words
    return f"each visit worth {gamma:g} times the one before"


class Views:
    """What the pages show, put together from the services that hold it."""

    def __init__(
        self,
        scenarios: Scenarios,
        sessions: Sessions,
        loop: Loop,
        results: Results,
        admin: Admin,
        studies: Studies,
    ) -> None:
        self.scenarios = scenarios
        self.sessions = sessions
        self.loop = loop
        self.results = results
        self.admin = admin
        self.studies = studies

    def question_page(self, sess: SessionRow) -> dict[str, Any] | None:
        """What the question page shows of the current question (computed and stored when the session has none;
        the next ones are computed ahead, a person will look at the maps), or None once the session is done."""
        cur = self.loop.current(sess, browser=True)
        if cur.done:
            return None
        q = cur.query
        assert q is not None  # not done
        scenario = cur.session.scenario
        return {
            "session": cur.session,
            "query": q,
            **self.question_view(cur.session, q),
            "scenario_name": scenario.name,
            "attribution": scenario.attribution,
            # Before the first answer on a drawn or uploaded map: what placing it in water did.
            "placed": self.scenarios.placement(scenario) if cur.session.answered == 0 else None,
            **self.marks_view(cur.session),
        }

    def marks_view(self, sess: SessionRow) -> dict[str, Any]:
        """The person's marks as the pages list them (``marks``: region, name, mark), every region with its
        mark or None (``mark_regions``: the choices of the marks form), and whether a mark can be undone
        (``marks_undoable``: a clear is an action too, though it leaves no mark)."""
        names = [r.name for r in self.sessions.scenario_of(sess).regions]
        marks = current_marks(sess.state, names)
        held = {m["region"]: m["mark"] for m in marks}
        return {
            "marks": marks,
            "mark_regions": [{"index": i, "name": n, "mark": held.get(i)} for i, n in enumerate(names)],
            "marks_undoable": bool(self.sessions.mark_events(sess, include_undone=False)),
        }

    def question_view(self, sess: SessionRow, q: QueryRow) -> dict[str, Any]:
        """The question page's two options (map, robots, visits) and the visits per region side by side."""
        parts = self.loop.question_maps(sess, q)
        options = [
            {
                "side": side,
                "map": parts[side],
                "robots": robot_rows(q.options[side]["lengths_m"], q.options[side]["budgets_m"]),
                "visited": sum(v["visits"] for v in q.options[side]["visits"]),
            }
            for side in ("A", "B")
        ]
        asked = learning.LearnerState.from_dict(sess.state).answered_regions(len(q.options["A"]["visits"]))
        visits = [
            {"name": a["name"], "vertices": a["vertices"], "A": a["visits"], "B": b["visits"], "asked": bool(asked[i])}
            for i, (a, b) in enumerate(zip(q.options["A"]["visits"], q.options["B"]["visits"], strict=True))
        ]
        explain = repeat_sentence(
            {f"plan {side}": q.options[side]["tours"] for side in ("A", "B")},
            {side: q.options[side]["visits"] for side in ("A", "B")},
            repeat_worth(self.sessions.scenario_of(sess), self.results.weights(sess)),
            sess.answered,
        )
        return {
            "options": options,
            "visits": visits,
            "differences": difference_sentence(q.options["A"]["visits"], q.options["B"]["visits"]),
            "explain": explain,
        }

    def result_view(self, sess: SessionRow) -> dict[str, Any]:
        """The result page's result, its importance bars (largest first), decays, robots, map and the field
        team's plan (:func:`app.geo.waypoints`, one table per robot), with what the printed plan adds above
        the tables: the date, the top regions by learned importance and the map as a static SVG."""
        res = self.results.result(sess)
        importance = [r["importance"] for r in res["importance"]]
        top = max(importance) if importance else 0.0
        gammas = sorted({w["gamma"] for w in res["weights"]})
        by_region: dict[int, dict[float, float]] = {}
        for w in res["weights"]:
            by_region.setdefault(w["region_index"], {})[w["gamma"]] = w["weight"]
        bars = []
        for i, r in enumerate(res["importance"]):
            weights = [by_region[i].get(g, 0.0) for g in gammas]
            bars.append(
                {
                    "name": r["region"],
                    "importance": r["importance"],
                    "share": (r["importance"] / top if top > 0 else 0),
                    "colour": maps.importance_colour(r["importance"], top),
                    "decays": weights,
                    # each decay's part of the bar, as a share of the longest bar's length
                    "parts": [
                        {"share": (d / top if top > 0 else 0), "colour": DECAY_COLOURS[j % len(DECAY_COLOURS)]}
                        for j, d in enumerate(weights)
                    ],
                    # how sure the shipped learner is (None for the paper's learners, which keep no posterior)
                    "low": r.get("share_low"),
                    "high": r.get("share_high"),
                    "answered": r.get("answered"),
                }
            )
        bars.sort(key=lambda b: -b["importance"])
        decays = [
            {"gamma": g, "words": decay_words(g), "colour": DECAY_COLOURS[j % len(DECAY_COLOURS)]}
            for j, g in enumerate(gammas)
        ]
        the_map = maps.render(self.scenarios.basemap(sess.scenario), res["tours"], importance=importance)
        robots = robot_rows(res["lengths_m"], res["budgets_m"])
        explain = repeat_sentence(
            {"": res["tours"]},
            {"": res["visits"]},
            repeat_worth(self.sessions.scenario_of(sess), self.results.weights(sess)),
            sess.answered,
        )
        tours = learning.LearnerState.from_dict(sess.state).tours()
        plan = [
            {**r, "stops": stops}
            for r, stops in zip(robots, geo.waypoints(self.sessions.scenario_of(sess), tours), strict=True)
        ]
        printed = {
            "date": date.today().isoformat(),
            "top": bars[:PRINTED_TOP_REGIONS],
            "map_svg": maps.static_svg(
                self.scenarios.basemap(sess.scenario).regions,
                self.scenarios.land(sess.scenario),
                res["tours"],
                importance,
            ),
        }
        return {
            "result": res,
            "bars": bars,
            "gammas": gammas,
            "decays": decays,
            "explain": explain,
            "robots": robots,
            "map": the_map,
            "plan": plan,
            "printed": printed,
            "marks": self.marks_view(sess)["marks"],
        }

    def study_page(self, study_id: str) -> dict[str, Any]:
        """The study dashboard of ``study_id`` (NotFound when there is none): the study and its view."""
        study = self.studies.study_row(study_id)
        return {"study": study, **self.study_view(study), "attribution": study.scenario.attribution}

    def study_view(self, study: StudyRow) -> dict[str, Any]:
        """The study dashboard: progress and importance per participant (heat map cells coloured on one scale
        for the whole table), each group plan with its map and robots, and the shares; built once per change."""
        done, the_maps = self.studies.study_maps(study)
        if done.view is None:
            done.view = self._study_view(study, done.body, the_maps)
        return done.view

    def admin_view(self) -> dict[str, Any]:
        """The signed-in admin page's lists: every session, every study with its participants, the scenarios."""
        return {
            "sessions": self.admin.all_sessions(),
            "studies": [(st, self.studies.participants(st)) for st in self.studies.all_studies()],
            "scenarios": [self.scenarios.scenario_info(r) for r in self.scenarios.list_scenarios()],
        }

    @staticmethod
    def _study_view(study: StudyRow, body: dict[str, Any], the_maps: dict[str, maps.MapParts]) -> dict[str, Any]:
        top = max((v for s in body["sessions"] for v in s["importance"]), default=0.0)
        rows = [
            {
                **s,
                "cells": [
                    {"value": v, "colour": (c := maps.importance_colour(v, top)), "dark": maps.light_text_on(c)}
                    for v in s["importance"]
                ],
            }
            for s in body["sessions"]
        ]
        plans = []
        for name, title in (("consensus", "Consensus plan"), ("fair", "Fair plan")):
            plan = body[name]
            if plan is not None:
                plans.append(
                    {
                        "name": name,
                        "title": title,
                        "plan": plan,
                        "map": the_maps[name],
                        "robots": robot_rows(plan["lengths_m"], study.budgets),
                    }
                )
        return {
            "regions": body["regions"],
            "rows": rows,
            "plans": plans,
            "participants": len(rows),
            "answered": sum(1 for r in rows if r["answered"] > 0),
            "finished": sum(1 for r in rows if r["status"] != "active"),
        }
