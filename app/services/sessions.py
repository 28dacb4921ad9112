"""Sessions: starting one (its fleet, learner and planner checked by :meth:`.scenarios.Scenarios.check_settings`),
its bearer token, loading and summarising it; a drawn scenario and its session in one step.

Bearer tokens come from :mod:`secrets`; only their SHA-256 is stored and it is compared in constant time.
An unknown session id and a wrong token give the same answer, so ids cannot be probed.
"""

from __future__ import annotations

import hmac
import secrets
from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from core import learning
from core.scenario import Scenario, ScenarioError

from ..catalog import Catalog, check_drawing
from ..db import transaction, unstorable_text
from ..errors import BadInput, NotFound, ServiceError, Unauthorized
from ..models import AnswerRow, MarkRow, SessionRow
from .scenarios import Scenarios
from .tokens import hash_token
from .types import TRUSTED, Access

#: Same message for an unknown id and a wrong token (ids cannot be probed).
NOT_FOUND = "no such session for this token"


#: Compared against when the session id does not exist, so both cases cost the same.
_DUMMY_HASH = hash_token(secrets.token_urlsafe(24))


class Sessions:
    """Session rows: started on a scenario's checked settings, authenticated by token, loaded, their answers."""

    def __init__(self, factory: sessionmaker[Session], catalog: Catalog, scenarios: Scenarios) -> None:
        self.factory = factory
        self.catalog = catalog
        self.scenarios = scenarios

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
        access: Access = TRUSTED,
    ) -> tuple[SessionRow, str]:
        """A new session and its bearer token (returned once, stored only as a hash). ``access``: whose call it
        is; a scenario it may not see is not found (the routes pass the caller's, a study's join no check)."""
        c = self.scenarios.check_settings(
            scenario_id,
            access=access,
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
        self.scenarios.plan_ahead(c)  # e.g. the plan library, while the client asks for question 1
        return self.load(sess.id), token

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
        owner: str | None = None,
    ) -> tuple[SessionRow, str]:
        """A scenario drawn on the start page (GeoJSON with its ``depot``, as an upload) and a session on it.

        The drawing is stored like an upload, private to ``owner`` (an owner token, :mod:`.tokens`); when the
        session cannot start (a budget too short to reach any region, say) the scenario is removed again, so a
        refused drawing leaves nothing behind.
        """
        if not isinstance(data, dict):
            raise BadInput("the drawing is not a GeoJSON FeatureCollection")
        try:
            check_drawing(data)
        except ScenarioError as exc:
            raise BadInput(str(exc)) from None
        if data.get("depot") is None:
            raise BadInput("place the depot: click 'Place the depot', then the map")
        row = self.scenarios.create_scenario(
            data, data["depot"], name=name or "Drawn regions", travel=travel, owner=owner
        )
        try:
            return self.create_session(
                row.id, robots=robots, budgets=budgets, questions=questions, user_model=user_model, label=label
            )
        except ServiceError:
            self.scenarios.forget_scenario(row.id)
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

    def summary(self, sess: SessionRow) -> dict[str, Any]:
        """:func:`session_summary` with the current marks named after their regions."""
        return session_summary(sess, [r.name for r in self.scenario_of(sess).regions])

    def mark_events(self, sess: SessionRow, *, include_undone: bool = True) -> list[MarkRow]:
        """The session's marks in the order made (clears included); undone ones unless ``include_undone`` is
        false."""
        with self.factory() as db:
            stmt = select(MarkRow).where(MarkRow.session_id == sess.id)
            if not include_undone:
                stmt = stmt.where(MarkRow.undone_at.is_(None))
            return list(db.scalars(stmt.order_by(MarkRow.revision)).all())

    def answers(self, sess: SessionRow, *, include_undone: bool = False) -> list[AnswerRow]:
        """The session's answers in order; undone ones only with ``include_undone``."""
        with self.factory() as db:
            stmt = select(AnswerRow).where(AnswerRow.session_id == sess.id)
            if not include_undone:
                stmt = stmt.where(AnswerRow.undone_at.is_(None))
            return list(db.scalars(stmt.order_by(AnswerRow.id)).all())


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


def current_marks(state: dict[str, Any], region_names: Sequence[str] | None) -> list[dict[str, Any]]:
    """The marks a stored learner state holds, by region index: ``{region, name, mark}`` each (the names are
    needed only when there is a mark)."""
    marks = sorted((int(r), str(m)) for r, m in state.get("marks", []))
    if marks:
        assert region_names is not None, "marks are named after their regions: pass the scenario's region names"
    return [{"region": r, "name": region_names[r], "mark": m} for r, m in marks]  # type: ignore[index]


def mark_dict(m: MarkRow, region_names: Sequence[str]) -> dict[str, Any]:
    """A mark event as the admin export lists it (``mark`` null: the region's mark was cleared)."""
    return {
        "region": m.region,
        "name": region_names[m.region] if 0 <= m.region < len(region_names) else None,
        "mark": m.mark,
        "marked_at": iso(m.created_at),
        "undone_at": iso(m.undone_at),
    }


def session_summary(sess: SessionRow, region_names: Sequence[str] | None = None) -> dict[str, Any]:
    """A session's settings, progress and current marks (:class:`app.schemas.SessionOut`); ``region_names``
    (the scenario's) name the marks, and may be left out only for a session that has none (a new one)."""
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
        "marks": current_marks(sess.state, region_names),
    }
