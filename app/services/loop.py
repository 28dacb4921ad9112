"""The question-and-answer loop: the current question, an answer, a mark, an undo, and the maps a question shows.

* Every answer is one transaction that begins with a compare-and-set on ``sessions.revision`` (see
  :mod:`app.models`), so a stale, repeated or concurrent ``query_id`` records nothing and gets 409.
* A mark on a region ("matters", "not-of-interest", or cleared) is a state change like an answer: it moves the
  revision on, so the question asked before it is not served after it (the question at the new revision is
  proposed from the state with the mark), and the questions prepared ahead are keyed on the marks too.
* An undo takes back the last action, answer or mark, in the order they were made (each row keeps the state it
  produced, and the revision it was made at orders them).
* The next query is computed from the stored learner state (``propose`` is a pure function of it) and stored
  at the session's revision; two requests that compute it at once store one, the other reads it back.
* Nothing about a session lives in this process: any worker, before or after a restart, serves any session.
"""

from __future__ import annotations

import secrets
import threading
from dataclasses import dataclass
from datetime import datetime
from typing import Any, cast

from cachetools import LRUCache
from sqlalchemy import select, update
from sqlalchemy.engine import CursorResult  # what Session.execute returns for an UPDATE (typed as Result)
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from core import learning

from .. import maps
from ..db import transaction, unstorable_text
from ..errors import BadInput, Conflict
from ..models import AnswerRow, MarkRow, QueryRow, SessionRow, utcnow
from .pairs import NextPair, build_pair, maps_nbytes, render_maps
from .prefetch import PREFETCH_MIN_THINK_S, Prefetch, next_pair
from .scenarios import Scenarios
from .sessions import Sessions

#: Bound of the rendered-maps cache, in characters of map HTML and script (:func:`maps_nbytes`): the maps of
#: a question are kept from when its query is stored (or first shown) so a reload draws nothing again. A
#: question's pair is 47 kB on the demo and 85 kB on the 17 GBR zones, up to several MB for uploads near the
#: caps: 16 MiB holds about 190 GBR questions, far more than the ones on screen in one process.
RENDERED_CACHE_BYTES = 16 * 2**20
#: The answers a person can give (the API's and the form's ``choice``), as stored.
CHOICES = ("A", "B", "same")
#: ``AnswerRow.preferred`` by core's pick (0 keeps T_curr, 1 takes T_new, ``learning.SAME`` = 2).
PREFERRED = ("incumbent", "new", "same")


@dataclass(frozen=True)
class CurrentQuery:
    """What the question page and ``GET /query`` show: the stored query row, or done."""

    session: SessionRow
    query: QueryRow | None

    @property
    def done(self) -> bool:
        return self.query is None


class Loop:
    """The question-and-answer loop of every session; keeps the questions' rendered maps (per process)."""

    def __init__(
        self, factory: sessionmaker[Session], prefetch: Prefetch, scenarios: Scenarios, sessions: Sessions
    ) -> None:
        self.factory = factory
        self.prefetch = prefetch
        self.scenarios = scenarios
        self.sessions = sessions
        #: Rendered maps by query id, bounded in characters (:data:`RENDERED_CACHE_BYTES`).
        self._rendered: LRUCache[str, dict[str, maps.MapParts]] = LRUCache(RENDERED_CACHE_BYTES, getsizeof=maps_nbytes)
        #: cachetools LRUs are not thread-safe (a lookup reorders them): every access to the cache holds this.
        self._rendered_lock = threading.Lock()

    def current(self, sess: SessionRow, *, browser: bool = False) -> CurrentQuery:
        """The question to show now, computing and storing it when the session has none at its revision.

        ``browser``: the question page asks (a person will look at the maps), so the next queries are computed
        ahead from the first question on; an API client gets that only once it has paused before answering.
        """
        for _ in range(5):  # a concurrent answer may move the revision on while we compute; then go again
            sess = self.sessions.load(sess.id)
            if sess.status != "active":
                return CurrentQuery(sess, None)
            with self.factory() as db:
                q = db.scalar(
                    select(QueryRow).where(QueryRow.session_id == sess.id, QueryRow.revision == sess.revision)
                )
            if q is not None:
                self._prefetch_next(
                    sess, q, self._last_answer(sess) if self.prefetch.enabled and sess.answered else None, browser
                )
                return CurrentQuery(sess, q)
            scen = self.sessions.scenario_of(sess)
            last = self._last_answer(sess) if self.prefetch.enabled and sess.answered else None
            pair = None
            if last is not None:  # the state is the one this answer produced with the marks made since
                pick = PREFERRED.index(last[0].preferred)
                pair = self.prefetch.take(Prefetch.key(sess.id, last[0].query_id, pick, _marks(sess)))
            if pair is None:
                pair = build_pair(scen, sess.seed, learning.propose(scen, learning.LearnerState.from_dict(sess.state)))
            if pair.proposal.converged:
                # Nothing informative is left to ask (the learner finds no option that differs from T_curr):
                # the session ends early.
                with transaction(self.factory) as db:
                    db.execute(
                        update(SessionRow)
                        .where(SessionRow.id == sess.id, SessionRow.revision == sess.revision)
                        .values(status="converged", updated_at=utcnow())
                    )
                continue
            row = self._query_row(sess, pair)
            try:
                with transaction(self.factory) as db:
                    db.add(row)
            except IntegrityError:
                continue  # another request stored this revision's query first: read it back
            if pair.maps is not None:
                self._remember_maps(row.id, pair.maps)
            self._prefetch_next(sess, row, last, browser)
            return CurrentQuery(sess, row)
        raise Conflict("the session is changing too quickly; ask again")

    def _last_answer(self, sess: SessionRow) -> tuple[AnswerRow, datetime] | None:
        """The last active answer and when its question was stored."""
        with self.factory() as db:
            row = db.execute(
                select(AnswerRow, QueryRow.created_at)
                .join(QueryRow, QueryRow.id == AnswerRow.query_id)
                .where(AnswerRow.session_id == sess.id, AnswerRow.undone_at.is_(None))
                .order_by(AnswerRow.id.desc())
                .limit(1)
            ).first()
        return None if row is None else (row[0], row[1])

    def _prefetch_next(
        self, sess: SessionRow, q: QueryRow, last: tuple[AnswerRow, datetime] | None, browser: bool = False
    ) -> None:
        """Compute, in the background, the next query for each of the two plans ``q`` offers (an "about the
        same" answer, the rarer third, is computed when it comes).

        Only for a client that pauses: if the last answer came within PREFETCH_MIN_THINK_S of its question
        (a script), speculation could not finish in time and would only take a core from real work. Before
        the first answer nothing is known about an API client, so only the question page speculates then.
        """
        if not self.prefetch.enabled or sess.answered + 1 >= sess.questions:
            return
        if last is None and not browser:
            return
        if last is not None and (last[0].created_at - last[1]).total_seconds() < PREFETCH_MIN_THINK_S:
            return
        scen = self.sessions.scenario_of(sess)
        for pick in (0, 1):
            self.prefetch.schedule(
                Prefetch.key(sess.id, q.id, pick, _marks(sess)),
                next_pair,
                scen,
                sess.seed,
                sess.state,
                q.payload,
                pick,
                self.scenarios.basemap(sess.scenario),
            )

    def _query_row(self, sess: SessionRow, pair: NextPair) -> QueryRow:
        return QueryRow(
            id=secrets.token_hex(8),
            session_id=sess.id,
            k=sess.answered + 1,
            revision=sess.revision,
            incumbent_side=pair.incumbent,
            options=pair.options,
            payload=pair.proposal.to_dict(),
            marks=_marks(sess),
        )

    def question_maps(self, sess: SessionRow, q: QueryRow) -> dict[str, maps.MapParts]:
        """Both options' maps: rendered ahead by the prefetch process, or now (and kept for reloads)."""
        with self._rendered_lock:
            hit = self._rendered.get(q.id)
        if hit is None:
            hit = render_maps(
                self.scenarios.basemap(sess.scenario), q.options, self.sessions.scenario_of(sess).points.tolist()
            )
            self._remember_maps(q.id, hit)
        return hit

    def _remember_maps(self, query_id: str, parts: dict[str, maps.MapParts]) -> None:
        nbytes = maps_nbytes(parts)
        with self._rendered_lock:
            if nbytes <= self._rendered.maxsize:  # maps larger than the whole cache are drawn again on a reload
                self._rendered[query_id] = parts

    def answer(self, sess: SessionRow, query_id: str, choice: str) -> SessionRow:
        """Record ``choice`` ("A", "B" or "same") for ``query_id``: one transaction, or 409 and nothing recorded."""
        if choice not in CHOICES:
            raise BadInput(f'choice must be "A", "B" or "same", got {choice!r}')
        with self.factory() as db:
            q = (
                db.get(QueryRow, query_id)
                if isinstance(query_id, str) and len(query_id) <= 40 and not unstorable_text(query_id)
                else None
            )
        sess = self.sessions.load(sess.id)
        if q is None or q.session_id != sess.id:
            raise Conflict(f"query_id {query_id!r} was not asked in this session; GET the current query")
        if q.revision != sess.revision:
            raise Conflict(f"query_id {query_id!r} is not the current question (already answered or undone)")
        if sess.status != "active":
            raise Conflict("this session is finished; no more answers are taken (undo the last answer to change it)")
        scen = self.sessions.scenario_of(sess)
        state = learning.LearnerState.from_dict(sess.state)
        # core: 0 keeps T_curr, 1 takes T_new, SAME keeps T_curr with the band cuts
        pick = learning.SAME if choice == "same" else 0 if choice == q.incumbent_side else 1
        new_state = learning.record(scen, state, learning.Query.from_dict(dict(q.payload)), pick).to_dict()
        answered = sess.answered + 1
        status = "done" if answered >= sess.questions else "active"
        values = {
            "revision": q.revision + 1,
            "answered": answered,
            "state": new_state,
            "status": status,
            "updated_at": utcnow(),
        }
        try:
            with transaction(self.factory) as db:
                # The compare-and-set comes first: it takes the write lock and decides who wins a race.
                res = db.execute(
                    update(SessionRow)
                    .where(SessionRow.id == sess.id, SessionRow.revision == q.revision)
                    .values(**values)
                )
                if cast(CursorResult, res).rowcount != 1:
                    raise Conflict(f"query_id {query_id!r} is not the current question (already answered)")
                db.add(
                    AnswerRow(
                        session_id=sess.id,
                        query_id=q.id,
                        k=q.k,
                        choice=choice,
                        preferred=PREFERRED[pick],
                        state_after=new_state,
                    )
                )
        except IntegrityError:
            raise Conflict(f"query_id {query_id!r} was already answered") from None
        # The row as just committed, without reading it back: a database lost after the commit would make a
        # stored answer look refused (503) to the person who gave it.
        for name, value in values.items():
            setattr(sess, name, value)
        return sess

    def mark(self, sess: SessionRow, region: int, what: str | None) -> SessionRow:
        """Mark region ``region`` (its index in the scenario's regions) ``what`` (``learning.MATTERS`` or
        ``learning.NOT_OF_INTEREST``), or clear its mark (None): one transaction, as an answer. The last mark on
        a region wins; a mark the region already has (or clearing an unmarked one) changes and stores nothing.
        """
        if what is not None and what not in learning.MARKS:
            raise BadInput(f"mark must be one of {', '.join(map(repr, learning.MARKS))}, got {what!r}")
        for _ in range(5):  # an answer or another mark may move the revision on meanwhile; a mark has no stale id
            sess = self.sessions.load(sess.id)
            scen = self.sessions.scenario_of(sess)
            if isinstance(region, bool) or not 0 <= region < scen.n_regions:
                raise BadInput(
                    f"region must be the index of one of this scenario's {scen.n_regions} regions "
                    f"(0..{scen.n_regions - 1}), got {region}"
                )
            if sess.status != "active":
                raise Conflict("this session is finished; no more marks are taken (undo the last answer to change it)")
            state = learning.LearnerState.from_dict(sess.state)
            if state.marks.get(region) == what:
                return sess
            new_state = learning.mark(scen, state, region, what).to_dict()
            with transaction(self.factory) as db:
                res = db.execute(
                    update(SessionRow)
                    .where(SessionRow.id == sess.id, SessionRow.revision == sess.revision)
                    .values(revision=sess.revision + 1, state=new_state, updated_at=utcnow())
                )
                won = cast(CursorResult, res).rowcount == 1
                if won:
                    db.add(
                        MarkRow(
                            session_id=sess.id, revision=sess.revision, region=region, mark=what, state_after=new_state
                        )
                    )
            if won:
                # The questions prepared for the question asked before the mark can no longer be answered.
                self.prefetch.drop(sess.id)
                return self.sessions.load(sess.id)
        raise Conflict("the session is changing too quickly; mark again")

    def _actions(self, sess: SessionRow) -> list[tuple[int, AnswerRow | MarkRow]]:
        """The session's active answers and marks by the revision each was made at, in the order made."""
        with self.factory() as db:
            answers = db.execute(
                select(QueryRow.revision, AnswerRow)
                .join(QueryRow, QueryRow.id == AnswerRow.query_id)
                .where(AnswerRow.session_id == sess.id, AnswerRow.undone_at.is_(None))
            ).all()
            marks = db.scalars(select(MarkRow).where(MarkRow.session_id == sess.id, MarkRow.undone_at.is_(None))).all()
        actions: list[tuple[int, AnswerRow | MarkRow]] = [(int(r), a) for r, a in answers]
        actions += [(m.revision, m) for m in marks]
        return sorted(actions, key=lambda x: x[0])

    def undo(self, sess: SessionRow) -> SessionRow:
        """Take back the last action, an answer or a mark: the session returns to the state before it (the row is
        kept, stamped ``undone_at``)."""
        sess = self.sessions.load(sess.id)
        actions = self._actions(sess)
        if not actions:
            raise Conflict("there is no answer or mark to undo")
        last = actions[-1][1]
        previous = actions[-2][1].state_after if len(actions) > 1 else sess.initial_state
        is_answer = isinstance(last, AnswerRow)
        with transaction(self.factory) as db:
            res = db.execute(
                update(SessionRow)
                .where(SessionRow.id == sess.id, SessionRow.revision == sess.revision)
                .values(
                    revision=sess.revision + 1,
                    answered=sess.answered - (1 if is_answer else 0),
                    state=previous,
                    status="active",
                    updated_at=utcnow(),
                )
            )
            if cast(CursorResult, res).rowcount != 1:
                raise Conflict("the session changed meanwhile; reload and undo again")
            table = AnswerRow if is_answer else MarkRow
            db.execute(update(table).where(table.id == last.id).values(undone_at=utcnow()))
        if not is_answer:
            self.prefetch.drop(sess.id)
        return self.sessions.load(sess.id)


def _marks(sess: SessionRow) -> list[list[Any]]:
    """The session's current marks as its stored learner state holds them: ``[region, mark]`` pairs in the order
    made (the order is the learner's evidence too)."""
    return [[int(r), str(m)] for r, m in sess.state.get("marks", [])]
