"""Studies: one join link through which many people each start a session, and the group's plan for the fleet.

A study fixes a session's settings (scenario, fleet, questions, user model, method; the solver is the
server's at creation) and hands out one link, ``/join/<id>``. Whoever opens it starts an ordinary session
(:meth:`.sessions.Sessions.create_session` with ``study_id``), so everything about sessions works for study
sessions too. Joining counts against the sessions rate limit, like starting a session; a closed study refuses
it (409).

What the dashboard and ``GET /api/v1/studies/{id}`` show is computed here (:mod:`core.consensus` does the
science): each participant's learned weights and region importance, the consensus plan (``GTOP`` of the mean
of the normalised weights of everyone who has answered at least once), the fair plan (max-min of the shares)
and each participant's share of their own best plan, ``R_p(T) / R_p(T*_p)``. It is computed once per change,
not per view: the key is the study's status and every session's (id, revision, status), read with one small
query, and a new computation reuses each ``T*_p`` whose session did not change, so an answer costs one
participant's plan, the consensus and the fair plan. The cache is per process (each worker computes once).
"""

from __future__ import annotations

import csv
import io
import json
import secrets
import threading
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from core import consensus
from core.features import tour_lengths
from core.scenario import Scenario
from core.users import region_weights

from .. import geo, maps
from ..catalog import Catalog
from ..db import transaction, unstorable_text
from ..errors import BadInput, Conflict, NotFound
from ..models import MarkRow, SessionRow, StudyRow
from .results import MISSION_FORMATS, TOUR_FORMATS, TOUR_MEDIA_TYPES, Results, check_robot, tours_download
from .scenarios import Scenarios
from .sessions import Sessions, iso
from .types import Computed, Download, Key

#: The two plans a study offers, by the name the downloads use.
PLANS = ("consensus", "fair")
#: A study's files: the whole study (JSON), participants' weights and shares (CSV), a plan's tours (the fleet's
#: GeoJSON and GPX, and per robot its mission: :data:`app.services.results.MISSION_FORMATS`).
STUDY_MEDIA_TYPES: dict[str, str] = {
    "json": "application/json",
    "csv": "text/csv; charset=utf-8",
    **TOUR_MEDIA_TYPES,
    **{fmt: media for fmt, (media, _) in MISSION_FORMATS.items()},
}
STUDY_CSV_COLUMNS = [
    "record",
    "session_id",
    "label",
    "status",
    "answered",
    "share",
    "fair_share",
    "region_index",
    "region",
    "gamma",
    "weight",
]
#: Studies whose computed view is kept per process (a few hundred participants each: a few MB at most).
STUDY_CACHE_SIZE = 32


class Person(NamedTuple):
    """A participant as the computation sees them."""

    id: str
    revision: int
    status: str
    label: str | None
    answered: int
    questions: int
    weights: np.ndarray


def study_summary(study: StudyRow, participants: int) -> dict[str, Any]:
    """A study's settings (:class:`app.schemas.StudyOut` without its links)."""
    return {
        "id": study.id,
        "label": study.label,
        "scenario_id": study.scenario_id,
        "robots": study.robots,
        "budgets_m": study.budgets,
        "questions": study.questions,
        "user_model": study.user_model,
        "method": study.method,
        "solver": study.solver,
        "status": study.status,
        "participants": participants,
        "created_at": iso(study.created_at),
    }


class Studies:
    """Study rows, joining them, and their computed views (kept per process, one per change)."""

    def __init__(
        self,
        factory: sessionmaker[Session],
        catalog: Catalog,
        scenarios: Scenarios,
        sessions: Sessions,
        results: Results,
    ) -> None:
        self.factory = factory
        self.catalog = catalog
        self.scenarios = scenarios
        self.sessions = sessions
        self.results = results
        #: Computed views by study id, least recently computed first (at most STUDY_CACHE_SIZE).
        self._studies: dict[str, Computed] = {}
        #: Held while a view is computed or its maps rendered.
        self._study_lock = threading.Lock()

    def create_study(
        self,
        scenario_id: str,
        *,
        label: str,
        robots: int,
        questions: int,
        user_model: str,
        budgets: Sequence[float] | None = None,
        method: str | None = None,
    ) -> StudyRow:
        """A new open study; its settings are checked as a session's are (nothing is stored if one is bad)."""
        if not label.strip():
            raise BadInput("a study needs a label: say what it asks, e.g. 'Reef survey priorities 2027'")
        c = self.scenarios.check_settings(
            scenario_id, robots=robots, questions=questions, user_model=user_model, budgets=budgets, method=method
        )
        study = StudyRow(
            id=secrets.token_hex(8),
            label=label.strip(),
            scenario_id=c.row.id,
            robots=c.robots,
            budgets=c.budgets,
            questions=c.questions,
            user_model=c.user_model,
            method=c.method,
            solver=c.solver,
            status="open",
        )
        with transaction(self.factory) as db:
            db.add(study)
        self.scenarios.plan_ahead(c)  # its participants' fleet, before the first of them joins
        return self.study_row(study.id)

    def study_row(self, study_id: str) -> StudyRow:
        row = None
        if len(study_id) <= 40 and not unstorable_text(study_id):
            with self.factory() as db:
                row = db.get(StudyRow, study_id)
        if row is None:
            raise NotFound(f"no study with id {study_id!r}")
        return row

    def all_studies(self) -> list[StudyRow]:
        with self.factory() as db:
            return list(db.scalars(select(StudyRow).order_by(StudyRow.created_at)).all())

    def join_study(self, study_id: str, label: str | None = None) -> tuple[SessionRow, str]:
        """A new session in the study (its settings, a seed of its own) and its token; 409 once closed."""
        study = self.study_row(study_id)
        if study.status != "open":
            raise Conflict(f"the study {study.label!r} is closed: it takes no new participants")
        return self.sessions.create_session(
            study.scenario_id,
            robots=study.robots,
            questions=study.questions,
            user_model=study.user_model,
            budgets=study.budgets,
            method=study.method,
            solver=study.solver,
            label=(label or "").strip() or None,
            study_id=study.id,
        )

    def close_study(self, study_id: str) -> StudyRow:
        """Close the study to new participants (closing a closed study changes nothing)."""
        study = self.study_row(study_id)
        with transaction(self.factory) as db:
            db.execute(update(StudyRow).where(StudyRow.id == study.id).values(status="closed"))
        return self.study_row(study.id)

    def participants(self, study: StudyRow) -> int:
        return len(self._study_key(study)[1])

    # -- the computed view ---------------------------------------------------------------------------------
    def _study_key(self, study: StudyRow) -> Key:
        cols = (SessionRow.id, SessionRow.revision, SessionRow.status)
        with self.factory() as db:
            rows = db.execute(select(*cols).where(SessionRow.study_id == study.id).order_by(SessionRow.created_at))
            return study.status, tuple((r[0], int(r[1]), r[2]) for r in rows)

    def study_scenario(self, study: StudyRow) -> Scenario:
        return self.catalog.for_fleet(study.scenario, study.robots, study.budgets)

    def study_computed(self, study: StudyRow) -> Computed:
        """The study's view, computed once per change (module docstring)."""
        key = self._study_key(study)
        with self._study_lock:  # one computation at a time; a view waiting on it gets the new one
            prev = self._studies.get(study.id)
            if prev is not None and prev.key == key:
                return prev
            done = self._compute(study, key, prev)
            self._studies.pop(study.id, None)  # re-inserted last: the dict's order is least recently computed first
            self._studies[study.id] = done
            while len(self._studies) > STUDY_CACHE_SIZE:
                self._studies.pop(next(iter(self._studies)))
            return done

    def _compute(self, study: StudyRow, key: Key, prev: Computed | None) -> Computed:
        scen = self.study_scenario(study)
        with self.factory() as db:
            cols = (SessionRow.id, SessionRow.label, SessionRow.answered, SessionRow.questions)
            info = {r[0]: r for r in db.execute(select(*cols).where(SessionRow.study_id == study.id))}
        marks = self._current_marks(study)
        names = [r.name for r in scen.regions]
        people = []
        for sid, revision, status in key[1]:
            _, label, n_answered, questions = info[sid]
            w = self.results.weights_at(sid, revision)
            people.append(Person(sid, revision, status, label, int(n_answered), int(questions), w))
        voters = [p for p in people if p.answered > 0]
        best: dict[tuple[str, int], float] = {}
        plans: dict[str, tuple[np.ndarray, ...]] = {}
        shares: dict[str, dict[str, float]] = {}
        group: dict[str, Any] = {"consensus": None, "fair": None}
        if voters:
            W = consensus.normalised([p.weights for p in voters])
            old = prev.best if prev is not None else {}
            todo = [i for i, p in enumerate(voters) if (p.id, p.revision) not in old]
            fresh = consensus.own_best(scen, W[todo], study.solver) if todo else []
            for i, plan in zip(todo, fresh, strict=True):
                best[voters[i].id, voters[i].revision] = plan.reward
            for p in voters:
                best.setdefault((p.id, p.revision), old.get((p.id, p.revision), 0.0))
            R = np.array([best[p.id, p.revision] for p in voters])
            mean = consensus.consensus(scen, W, R, study.solver)
            starts = [mean.tours, *(f.tours for f in fresh)]
            fair = consensus.fair(scen, W, R, study.solver, candidates=starts)
            plans = {"consensus": mean.tours, "fair": fair.tours}
            wg = consensus.mean_weights(W)
            group["consensus"] = self._plan_out(scen, mean, consensus.COMBINATION, len(voters), wg)
            group["fair"] = self._plan_out(scen, fair, consensus.FAIR_RULE, len(voters), None)
            for i, p in enumerate(voters):
                shares[p.id] = {"share": float(mean.shares[i]), "fair_share": float(fair.shares[i])}
        body = {
            "regions": [r.name for r in scen.regions],
            "sessions": [
                {
                    "id": sid,
                    "label": label,
                    "status": status,
                    "answered": n,
                    "questions": q,
                    "weights": _weights(scen, w),
                    "importance": [float(v) for v in region_weights(scen, w)],
                    "share": shares.get(sid, {}).get("share"),
                    "fair_share": shares.get(sid, {}).get("fair_share"),
                    "marks": [
                        {"region": r, "name": names[r], "mark": m} for r, m in sorted(marks.get(sid, {}).items())
                    ],
                }
                for sid, _, status, label, n, q, w in people
            ],
            **group,
        }
        return Computed(key, body, best, plans)

    def _current_marks(self, study: StudyRow) -> dict[str, dict[int, str]]:
        """Each participant's current marks, region -> mark: their marks not undone, replayed in order (the
        last on a region wins, a clear removes it), in one query rather than one learner state per person."""
        with self.factory() as db:
            rows = db.execute(
                select(MarkRow.session_id, MarkRow.region, MarkRow.mark)
                .join(SessionRow, SessionRow.id == MarkRow.session_id)
                .where(SessionRow.study_id == study.id, MarkRow.undone_at.is_(None))
                .order_by(MarkRow.session_id, MarkRow.revision)
            ).all()
        out: dict[str, dict[int, str]] = {}
        for sid, region, mark in rows:
            held = out.setdefault(sid, {})
            if mark is None:
                held.pop(int(region), None)
            else:
                held[int(region)] = mark
        return out

    @staticmethod
    def _plan_out(scen: Scenario, plan: consensus.GroupPlan, rule: str, n: int, w: np.ndarray | None) -> dict[str, Any]:
        return {
            "rule": rule,
            "method": plan.method,
            "participants": n,
            "weights": None if w is None else _weights(scen, w),
            "importance": None if w is None else [float(v) for v in region_weights(scen, w)],
            "tours": geo.tours_geojson(scen, plan.tours),
            "lengths_m": [round(float(x), 1) for x in tour_lengths(scen, plan.tours)],
            "share_min": float(plan.shares.min()),
            "share_mean": float(plan.shares.mean()),
        }

    def study_detail(self, study: StudyRow) -> dict[str, Any]:
        """:class:`app.schemas.StudyDetail` without its links: settings, participants, both plans."""
        done = self.study_computed(study)
        return {**study_summary(study, len(done.key[1])), **done.body}

    def study_json(self, study: StudyRow, links: dict[str, str]) -> bytes:
        """:meth:`study_detail` with ``links`` as JSON bytes, encoded once per change (and per server address)."""
        done = self.study_computed(study)
        with self._study_lock:
            hit = done.answers.get(links["join_url"])
        if hit is None:
            body = {**study_summary(study, len(done.key[1])), **done.body, **links}
            hit = json.dumps(body, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode("utf-8")
            with self._study_lock:
                done.answers[links["join_url"]] = hit
        return hit

    def study_maps(self, study: StudyRow) -> tuple[Computed, dict[str, maps.MapParts]]:
        """The dashboard's two maps (consensus shaded by the group's importance, fair), rendered once per change."""
        done = self.study_computed(study)
        with self._study_lock:
            if not done.maps and done.body["consensus"] is not None:
                base = self.scenarios.basemap(study.scenario)
                imp = done.body["consensus"]["importance"]
                for name in PLANS:
                    done.maps[name] = maps.render(base, done.body[name]["tours"], importance=imp)
        return done, done.maps

    # -- files ---------------------------------------------------------------------------------------------
    def study_file(self, study: StudyRow, fmt: str, plan: str = "consensus", robot: int | None = None) -> Download:
        """The study as JSON, its participants as CSV, or a plan's tours as GeoJSON or GPX or one robot's
        mission (``robot`` from 1); 409 before anyone has answered (there is no plan yet)."""
        if fmt not in STUDY_MEDIA_TYPES:
            raise BadInput(f"format must be one of {sorted(STUDY_MEDIA_TYPES)}, got {fmt!r}")
        if plan not in PLANS:
            raise BadInput(f"plan must be one of {list(PLANS)}, got {plan!r}")
        scen = self.study_scenario(study)
        if fmt in TOUR_FORMATS:
            check_robot(scen, fmt, robot)  # a bad robot is named before the plan is computed
        elif robot is not None:
            raise BadInput(f"robot applies only to the missions {sorted(MISSION_FORMATS)}; format={fmt} is the study's")
        detail = self.study_detail(study)
        name = f"tourpref-study-{study.id}"
        if fmt == "json":
            return Download(json.dumps(detail, indent=2), STUDY_MEDIA_TYPES[fmt], f"{name}.json")
        if fmt == "csv":
            return Download(study_csv(detail), STUDY_MEDIA_TYPES[fmt], f"{name}.csv")
        if detail[plan] is None:
            raise Conflict("no participant has answered yet: there is no plan to download")
        extra: dict[str, Any] = {"plan": plan, "rule": detail[plan]["rule"], "study_id": study.id}
        if study.scenario.attribution:
            extra["attribution"] = study.scenario.attribution
        return tours_download(
            scen,
            self.study_computed(study).plans[plan],
            fmt,
            robot=robot,
            title=f"TourPref study {study.label}: {plan} plan",
            stem=f"{name}-{plan}",
            fleet_stem=f"{name}-{plan}",
            geojson=extra,
        )


def _weights(scen: Scenario, w: np.ndarray) -> list[dict[str, Any]]:
    return [{"region": r["region"], "gamma": r["gamma"], "weight": r["weight"]} for r in geo.weights_table(scen, w)]


def study_csv(detail: dict[str, Any]) -> str:
    """Long form: one row per participant and weight (``record`` participant), then the consensus weights."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(STUDY_CSV_COLUMNS)
    n_gammas = len(detail["sessions"][0]["weights"]) // len(detail["regions"]) if detail["sessions"] else 1

    def share(v: float | None) -> str:
        return "" if v is None else f"{v:.6f}"

    for s in detail["sessions"]:
        head = ["participant", s["id"], s["label"] or "", s["status"], s["answered"]]
        head += [share(s["share"]), share(s["fair_share"])]
        for i, w in enumerate(s["weights"]):
            out.writerow([*head, i // n_gammas, w["region"], w["gamma"], f"{w['weight']:.10g}"])
    if detail["consensus"] is not None:
        c = detail["consensus"]
        head = ["consensus", "", "", "", "", "", ""]
        for i, w in enumerate(c["weights"]):
            out.writerow([*head, i // n_gammas, w["region"], w["gamma"], f"{w['weight']:.10g}"])
    return buf.getvalue()
