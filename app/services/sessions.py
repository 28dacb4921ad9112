"""Sessions: starting one (its fleet, learner and planner checked), its bearer token, loading and summarising it.

Bearer tokens come from :mod:`secrets`; only their SHA-256 is stored and it is compared in constant time.
An unknown session id and a wrong token give the same answer, so ids cannot be probed.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import select

from core import learning, planning
from core.scenario import Scenario, ScenarioError

from ..catalog import check_drawing
from ..config import MAX_BUDGET_M
from ..db import transaction, unstorable_text
from ..errors import BadInput, NotFound, ServiceError, Unauthorized
from ..models import AnswerRow, ScenarioRow, SessionRow
from .base import ServiceBase

#: How the learner is chosen when a session names no method. A noisy person (the usual case) gets the
#: project's learner, ``default``: it models Boltzmann noise and, unlike the paper's max-regret, keeps
#: improving on the GBR scenario (docs/experiments.md). A deterministic person gets the paper's Section IV-A
#: method, whose Proposition 1 is about exactly that user. Any generator can be named explicitly.
METHOD_FOR_USER_MODEL = {"deterministic": "max-regret-deterministic", "noisy": "default"}
USER_MODELS = tuple(METHOD_FOR_USER_MODEL)

#: Same message for an unknown id and a wrong token (ids cannot be probed).
NOT_FOUND = "no such session for this token"


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


#: Compared against when the session id does not exist, so both cases cost the same.
_DUMMY_HASH = hash_token(secrets.token_urlsafe(24))


@dataclass(frozen=True)
class SessionSettings:
    """A session's settings as checked and completed by :meth:`Sessions.check_settings`."""

    row: ScenarioRow
    robots: int
    budgets: list[float]
    questions: int
    user_model: str
    method: str
    solver: str
    scenario: Scenario


class Sessions(ServiceBase):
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
    ) -> SessionSettings:
        """A session's settings checked and completed (the scenario's default budget, the method for the user
        model, the server's solver): BadInput or NotFound naming what is wrong. Studies check theirs here too."""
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
        row = self.scenario_row(scenario_id)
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

    def create_session(
        self,
        scenario_id: str,
        *,
        robots: int,
        questions: int,
        user_model: str,
        budgets: Sequence[float] | None = None,
        method: str | None = None,
        solver: str | None = None,
        seed: int | None = None,
        label: str | None = None,
        study_id: str | None = None,
    ) -> tuple[SessionRow, str]:
        """A new session and its bearer token (returned once, stored only as a hash)."""
        c = self.check_settings(
            scenario_id,
            robots=robots,
            questions=questions,
            user_model=user_model,
            budgets=budgets,
            method=method,
            solver=solver,
        )
        if seed is None:
            seed = secrets.randbelow(2**31)
        state = learning.start(c.scenario, method=c.method, seed=seed, solver=c.solver).to_dict()
        token = secrets.token_urlsafe(24)
        sess = SessionRow(
            id=secrets.token_hex(8),
            token_hash=hash_token(token),
            scenario_id=c.row.id,
            label=label or None,
            robots=c.robots,
            budgets=c.budgets,
            questions=c.questions,
            user_model=c.user_model,
            method=c.method,
            solver=c.solver,
            seed=seed,
            status="active",
            revision=0,
            answered=0,
            state=state,
            initial_state=state,
            study_id=study_id,
        )
        with transaction(self.factory) as db:
            db.add(sess)
        self.plan_ahead(c)  # e.g. the plan library, while the client asks for question 1
        return self.load(sess.id), token

    def plan_ahead(self, c: SessionSettings) -> None:
        """Start the once-per-fleet work of ``c``'s learner (the default learner's plan library) in the
        background, once per scenario, fleet and method among the recent ones: a session with these
        settings then finds it done, or waits for it instead of repeating it."""
        self.prefetch.prepare((c.row.id, c.robots, tuple(c.budgets), c.method), c.scenario, c.method)

    def create_drawn_session(
        self,
        data: Any,
        *,
        name: str | None,
        robots: int,
        budgets: Sequence[float] | None,
        questions: int,
        user_model: str,
        label: str | None = None,
        travel: str | None = None,
    ) -> tuple[SessionRow, str]:
        """A scenario drawn on the start page (GeoJSON with its ``depot``, as an upload) and a session on it.

        The drawing is stored like an upload; when the session cannot start (a budget too short to reach any
        region, say) the scenario is removed again, so a refused drawing leaves nothing behind.
        """
        if not isinstance(data, dict):
            raise BadInput("the drawing is not a GeoJSON FeatureCollection")
        try:
            check_drawing(data)
        except ScenarioError as exc:
            raise BadInput(str(exc)) from None
        if data.get("depot") is None:
            raise BadInput("place the depot: click 'Place the depot', then the map")
        row = self.create_scenario(data, data["depot"], name=name or "Drawn regions", travel=travel)
        try:
            return self.create_session(
                row.id, robots=robots, budgets=budgets, questions=questions, user_model=user_model, label=label
            )
        except ServiceError:
            self.forget_scenario(row.id)
            raise

    def load(self, session_id: str) -> SessionRow:
        with self.factory() as db:
            row = db.get(SessionRow, session_id)
        if row is None:
            raise NotFound(NOT_FOUND)
        return row

    def authenticate(self, session_id: str, token: str | None) -> SessionRow:
        """The session if ``token`` is its bearer token; the same NotFound for a wrong id or a wrong token."""
        if not token:
            raise Unauthorized("this session needs its token: send 'Authorization: Bearer <token>'")
        with self.factory() as db:
            # An id no row can have (too long, or text no backend stores) is simply not found.
            row = db.get(SessionRow, session_id) if len(session_id) <= 40 and not unstorable_text(session_id) else None
        ok = hmac.compare_digest(hash_token(token), row.token_hash if row is not None else _DUMMY_HASH)
        if row is None or not ok:
            raise NotFound(NOT_FOUND)
        return row

    def scenario_of(self, sess: SessionRow) -> Scenario:
        return self.catalog.for_fleet(sess.scenario, sess.robots, sess.budgets)

    def answers(self, sess: SessionRow, *, include_undone: bool = False) -> list[AnswerRow]:
        """The session's answers in order; undone ones only with ``include_undone``."""
        with self.factory() as db:
            stmt = select(AnswerRow).where(AnswerRow.session_id == sess.id)
            if not include_undone:
                stmt = stmt.where(AnswerRow.undone_at.is_(None))
            return list(db.scalars(stmt.order_by(AnswerRow.id)).all())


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


def iso(t: datetime | None) -> str | None:
    """A timestamp as the API writes it: ISO 8601 in UTC with ``Z``."""
    return None if t is None else t.isoformat().replace("+00:00", "Z")


def answer_dict(a: AnswerRow) -> dict[str, Any]:
    """An answer as the result and the admin export list it."""
    return {
        "question": a.k,
        "query_id": a.query_id,
        "choice": a.choice,
        "preferred": a.preferred,
        "answered_at": iso(a.created_at),
        "undone_at": iso(a.undone_at),
    }


def session_summary(sess: SessionRow) -> dict[str, Any]:
    """A session's settings and progress (:class:`app.schemas.SessionOut`)."""
    return {
        "id": sess.id,
        "scenario_id": sess.scenario_id,
        "label": sess.label,
        "robots": sess.robots,
        "budgets_m": sess.budgets,
        "questions": sess.questions,
        "user_model": sess.user_model,
        "method": sess.method,
        "solver": sess.solver,
        "seed": sess.seed,
        "status": sess.status,
        "answered": sess.answered,
        "created_at": iso(sess.created_at),
        "updated_at": iso(sess.updated_at),
        "study_id": sess.study_id,
    }
