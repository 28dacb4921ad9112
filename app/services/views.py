"""What the question, result and study pages show, built from a session's stored question, its result, or a
study's computed view.

The pages' templates only lay these out: per option its map, per robot its colour, length and budget, the
visits per region side by side; on the result page the regions by importance with their weights per decay;
on a study's dashboard the participants x regions heat map, the two group plans on maps and the shares.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from core import learning

from .. import geo, maps
from ..models import QueryRow, SessionRow, StudyRow
from .base import ServiceBase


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


class Views(ServiceBase):
    def question_view(self, sess: SessionRow, q: QueryRow) -> dict[str, Any]:
        """The question page's two options (map, robots, visits) and the visits per region side by side."""
        parts = self.question_maps(sess, q)
        options = [
            {
                "side": side,
                "map": parts[side],
                "robots": robot_rows(q.options[side]["lengths_m"], q.options[side]["budgets_m"]),
                "visited": sum(v["visits"] for v in q.options[side]["visits"]),
            }
            for side in ("A", "B")
        ]
        visits = [
            {"name": a["name"], "vertices": a["vertices"], "A": a["visits"], "B": b["visits"]}
            for a, b in zip(q.options["A"]["visits"], q.options["B"]["visits"], strict=True)
        ]
        return {"options": options, "visits": visits}

    def result_view(self, sess: SessionRow) -> dict[str, Any]:
        """The result page's result, its importance bars (largest first), decays, robots, map and the field
        team's plan (:func:`app.geo.waypoints`, one table per robot)."""
        res = self.result(sess)
        importance = [r["importance"] for r in res["importance"]]
        top = max(importance) if importance else 0.0
        gammas = sorted({w["gamma"] for w in res["weights"]})
        by_region: dict[int, dict[float, float]] = {}
        for w in res["weights"]:
            by_region.setdefault(w["region_index"], {})[w["gamma"]] = w["weight"]
        bars = sorted(
            (
                {
                    "name": r["region"],
                    "importance": r["importance"],
                    "share": (r["importance"] / top if top > 0 else 0),
                    "colour": maps.importance_colour(r["importance"], top),
                    "decays": [by_region[i].get(g, 0.0) for g in gammas],
                }
                for i, r in enumerate(res["importance"])
            ),
            key=lambda b: -b["importance"],
        )
        the_map = maps.render(
            self.catalog.display(sess.scenario), res["tours"], importance=importance, tiles=self.settings.map_tiles
        )
        robots = robot_rows(res["lengths_m"], res["budgets_m"])
        tours = learning.LearnerState.from_dict(sess.state).tours()
        plan = [
            {**r, "stops": stops} for r, stops in zip(robots, geo.waypoints(self.scenario_of(sess), tours), strict=True)
        ]
        return {"result": res, "bars": bars, "gammas": gammas, "robots": robots, "map": the_map, "plan": plan}

    def study_view(self, study: StudyRow) -> dict[str, Any]:
        """The study dashboard: progress and importance per participant (heat map cells coloured on one scale
        for the whole table), each group plan with its map and robots, and the shares; built once per change."""
        done, the_maps = self.study_maps(study)
        if done.view is None:
            done.view = self._study_view(study, done.body, the_maps)
        return done.view

    @staticmethod
    def _study_view(study: StudyRow, body: dict[str, Any], the_maps: dict[str, maps.MapParts]) -> dict[str, Any]:
        top = max((v for s in body["sessions"] for v in s["importance"]), default=0.0)
        rows = [
            {
                **s,
                "cells": [
                    {"value": v, "colour": maps.importance_colour(v, top), "dark": top > 0 and v / top > 0.55}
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
