"""Elicitation sessions: the app's only caller of the learning loop in :mod:`core.queries`.

Routes stay thin and call this module; it turns database rows into core objects and back. The rules:

* Every answer is one transaction that begins with a compare-and-set on ``sessions.revision`` (see
  :mod:`app.models`), so a stale, repeated or concurrent ``query_id`` records nothing and gets 409.
* The next query is computed from the stored learner state (``propose`` is a pure function of it) and stored
  at the session's revision; two requests that compute it at once store one, the other reads it back.
* Nothing about a session lives in this process: any worker, before or after a restart, serves any session.
* Bearer tokens come from :mod:`secrets`; only their SHA-256 is stored and it is compared in constant time.
  An unknown session id and a wrong token give the same answer, so ids cannot be probed.
"""

from __future__ import annotations

import csv
import hashlib
import hmac
import io
import json
import logging
import multiprocessing
import os
import secrets
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from cachetools import LRUCache
from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from core import learning as queries, planning
from core.features import features, tour_lengths
from core.scenario import Scenario, ScenarioError

from . import geo, maps
from .catalog import BUILTINS, Catalog, UploadTooLarge, available_builtins, build_upload, new_scenario_id
from .config import MAX_BUDGET_M, Settings
from .db import transaction, unstorable_text
from .models import AnswerRow, QueryRow, ScenarioRow, SessionRow, utcnow

log = logging.getLogger("tourpref")

#: How the learner is chosen when a session names no method. A noisy person (the usual case) gets the
#: project's learner, ``default``: it models Boltzmann noise and, unlike the paper's max-regret, keeps
#: improving on the GBR scenario (docs/experiments.md). A deterministic person gets the paper's Section IV-A
#: method, whose Proposition 1 is about exactly that user. Any generator can be named explicitly.
METHOD_FOR_USER_MODEL = {"deterministic": "max-regret-deterministic", "noisy": "default"}
USER_MODELS = tuple(METHOD_FOR_USER_MODEL)

#: A client answering faster than this after a question is shown is a script: no prefetch for it (seconds).
PREFETCH_MIN_THINK_S = 0.3

#: Longest wait for a prefetch job that has been handed to the prefetch process (seconds).
TAKE_TIMEOUT_S = 0.25

#: Prefetch jobs kept per process, by count (a job's size is unknown until it finishes). A finished job holds
#: its NextPair (options GeoJSON and both maps: about 95 kB on the 17 GBR zones, up to several MB for uploads
#: near the caps) until its answer takes it; a person who never answers leaves two behind. 64 is two jobs for
#: each of 32 people thinking at once on one process; past that the oldest job is cancelled and its query,
#: if it is ever needed, computed on demand.
PREFETCH_CACHE_SIZE = 64

#: Bound of the rendered-maps cache, in characters of map HTML and script (:func:`maps_nbytes`): the maps of
#: a question are kept from when its query is stored (or first shown) so a reload draws nothing again. A
#: question's pair is 47 kB on the demo and 85 kB on the 17 GBR zones, up to several MB for uploads near the
#: caps: 16 MiB holds about 190 GBR questions, far more than the ones on screen in one process.
RENDERED_CACHE_BYTES = 16 * 2**20

#: Learned estimates kept, by count: one per (session, revision), a vector of 3 weights per region, at most
#: 12 kB (500 regions), so 1024 take at most about 12 MB. Result pages and exports read them repeatedly.
ESTIMATE_CACHE_SIZE = 1024

#: Same message for an unknown id and a wrong token (ids cannot be probed).
NOT_FOUND = "no such session for this token"


#: The files a session's tours are exported as, by format name, with their media types. The result page's
#: downloads and ``GET /api/v1/sessions/{id}/tours`` both come from :meth:`Service.tours_file`.
TOUR_MEDIA_TYPES: dict[str, str] = {"geojson": "application/geo+json", "gpx": "application/gpx+xml"}


class ServiceError(Exception):
    """An error with an HTTP status and a message for the person or script that caused it."""

    status = 400

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class BadInput(ServiceError):
    status = 422


class TooLarge(ServiceError):
    status = 413


class NotFound(ServiceError):
    status = 404


class Unauthorized(ServiceError):
    status = 401


class Conflict(ServiceError):
    status = 409


class AdminDisabled(ServiceError):
    status = 403


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


#: Compared against when the session id does not exist, so both cases cost the same.
_DUMMY_HASH = hash_token(secrets.token_urlsafe(24))


@dataclass(frozen=True)
class TourFile:
    """A session's tours as a file: its text, its media type and the name a download saves it under."""

    body: str
    media_type: str
    filename: str


@dataclass(frozen=True)
class CurrentQuery:
    """What the question page and ``GET /query`` show: the stored query row, or done."""

    session: SessionRow
    query: QueryRow | None

    @property
    def done(self) -> bool:
        return self.query is None


def maps_nbytes(parts: Mapping[str, maps.MapParts]) -> int:
    """Estimated memory of a question's rendered maps: their text (one byte a character: folium writes ASCII)."""
    return sum(len(m.html) + len(m.script) + 256 for m in parts.values())


class _Jobs(LRUCache):
    """Prefetch futures by key; a job pushed out by newer ones is cancelled (a queued job then never runs)."""

    def popitem(self) -> tuple[str, Future]:
        key, fut = super().popitem()
        fut.cancel()
        return key, fut


class Prefetch:
    """Next queries computed ahead, while the person looks at the current pair (a cache, not session state).

    When a question is shown, the two states its answers can lead to are known, and ``propose`` is a pure
    function of the state (core.queries), so both possible next queries are computed in one background
    process. The answer then finds its next pair ready; without a hit (another worker, a restart, a job not
    started yet) the query is computed on demand exactly as before. Keys are
    (session, query, answer): the state after an answer to a stored query is fixed, so a hit is the identical
    query that would have been computed on demand.
    """

    def __init__(self, enabled: bool, max_entries: int = PREFETCH_CACHE_SIZE, *, process: bool = True) -> None:
        self.enabled = enabled
        self.max_entries = max_entries
        self._pool: Executor | None = None
        if enabled:
            # A process of its own, so speculative work never holds this process's GIL while a request
            # waits for it (a thread did: answers got slower when nobody paused between questions).
            self._pool = (ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                              initializer=_watch_parent, initargs=(os.getpid(),))
                          if process else ThreadPoolExecutor(max_workers=1, thread_name_prefix="tourpref-prefetch"))
        self._futures: _Jobs = _Jobs(max_entries)  # not thread-safe: always under self._lock
        self._lock = threading.Lock()

    @staticmethod
    def key(session_id: str, query_id: str, took_new: bool) -> str:
        """The state after answering a stored query is fixed by (session, query, answer): a cheap exact key."""
        return f"{session_id}:{query_id}:{int(took_new)}"

    def schedule(self, key: str, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn(*args)`` (picklable: it may run in another process) unless ``key`` is known or busy."""
        if self._pool is None:
            return
        with self._lock:
            if key in self._futures:
                return
            # Under load (many sessions answering at once) speculation would only compete with real work:
            # at most one question's pair of next queries is pending per process.
            if sum(not f.done() for f in self._futures.values()) >= 2:
                return
            try:
                fut = self._pool.submit(fn, *args)
            except Exception:  # noqa: BLE001 - a broken pool only costs the speed-up: compute on demand
                log.warning("prefetch unavailable; next queries are computed on demand", exc_info=True)
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                self.enabled = False
                return
            self._futures[key] = fut  # past max_entries the oldest job is cancelled and dropped (_Jobs)

    def warm(self, timeout: float = 60.0) -> None:
        """Start the prefetch process now and wait until it has imported the app (about a second), so the
        first question's prefetch never waits behind the start-up."""
        if self._pool is None:
            return
        try:
            self._pool.submit(_warm).result(timeout=timeout)
        except Exception:  # noqa: BLE001 - no prefetch process: everything is computed on demand
            log.warning("prefetch process did not start; next queries are computed on demand", exc_info=True)
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
            self.enabled = False

    def take(self, key: str) -> "NextPair | None":
        """The prefetched query, waiting if it is being computed; None if absent or not started yet."""
        with self._lock:
            fut = self._futures.pop(key, None)
            # The other answer's next query is useless now: drop it before it takes a core (if not started).
            sibling = self._futures.pop(key[:-1] + ("0" if key.endswith("1") else "1"), None)
        if sibling is not None:
            sibling.cancel()
        if fut is None or fut.cancel():  # cancel() succeeds only for a job still queued: compute inline
            return None
        try:
            # A job handed to the process is "running" even while it waits there behind another one: wait a
            # bounded time for it, then compute inline rather than stall the person.
            return fut.result(timeout=TAKE_TIMEOUT_S)
        except Exception:  # a failed or late prefetch is recomputed on demand (errors surface there)
            return None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


class Service:
    """Sessions and scenarios on one database. One instance per app; holds no session state."""

    def __init__(self, settings: Settings, factory: sessionmaker[Session], catalog: Catalog | None = None) -> None:
        self.settings = settings
        self.factory = factory
        self.catalog = catalog or Catalog(load_geojson=self._scenario_geojson)
        self.prefetch = Prefetch(settings.prefetch)
        # cachetools LRUs are not thread-safe (a lookup reorders them): every access holds _cache_lock.
        self._rendered: LRUCache[str, dict[str, maps.MapParts]] = LRUCache(RENDERED_CACHE_BYTES, getsizeof=maps_nbytes)
        self._cache_lock = threading.Lock()
        # The default learner's estimate is a posterior mean (sequential Monte Carlo over its answers); a session's
        # state changes only with its revision, so (id, revision) identifies it for result pages and exports.
        self._estimates: LRUCache[tuple[str, int], np.ndarray] = LRUCache(ESTIMATE_CACHE_SIZE)

    # -- scenarios -------------------------------------------------------------------------------------------
    def ensure_builtins(self) -> None:
        """Insert a row for each available built-in scenario (idempotent; safe with several workers)."""
        for b in available_builtins():
            with self.factory() as db:
                if db.get(ScenarioRow, b.key) is not None:
                    continue
            scen = b.build(robots=1, seed=0)
            row = ScenarioRow(
                id=b.key, kind="builtin", builtin=b.key, name=b.title, geojson=None, depot=scen.start.tolist(),
                seed=0, n_regions=scen.n_regions, n_points=scen.n_points,
                attribution=scen.metadata.get("attribution"),
            )
            try:
                with transaction(self.factory) as db:
                    db.add(row)
            except IntegrityError:
                pass  # another worker inserted it first

    def _scenario_geojson(self, scenario_id: str) -> Any:
        with self.factory() as db:
            return db.scalar(select(ScenarioRow.geojson).where(ScenarioRow.id == scenario_id))

    def list_scenarios(self) -> list[ScenarioRow]:
        """Available built-ins first (GBR only while its data is present), then uploads, newest first."""
        live = {b.key for b in available_builtins()}
        with self.factory() as db:
            rows = db.scalars(select(ScenarioRow).order_by(ScenarioRow.created_at.desc())).all()
        builtins = sorted((r for r in rows if r.kind == "builtin" and r.builtin in live), key=lambda r: list(BUILTINS).index(r.builtin))
        return builtins + [r for r in rows if r.kind == "upload"]

    def scenario_row(self, scenario_id: str) -> ScenarioRow:
        if unstorable_text(scenario_id):  # no row can have this id: not found, like any other unknown id
            raise NotFound(f"no scenario with id {scenario_id!r}")
        with self.factory() as db:
            row = db.get(ScenarioRow, scenario_id)
        if row is None or (row.kind == "builtin" and not BUILTINS[row.builtin].available()):
            raise NotFound(f"no scenario with id {scenario_id!r}")
        return row

    def create_scenario(self, data: Any, depot: Any, *, name: str | None = None, seed: int | None = None) -> ScenarioRow:
        """Validate an upload and store it; nothing is stored when any check fails."""
        if not isinstance(data, Mapping):
            raise BadInput("expected a JSON object: a GeoJSON FeatureCollection with a 'depot' [lon, lat]")
        if name is not None and (not isinstance(name, str) or len(name) > 200):
            raise BadInput("name must be a text of at most 200 characters")
        if seed is None:
            seed = 0
        if isinstance(seed, bool) or not isinstance(seed, int) or not (0 <= seed < 2**31):
            raise BadInput("seed must be an integer in [0, 2^31)")
        geojson = {k: v for k, v in data.items() if k not in ("depot", "name", "seed")}
        label = (name or "").strip() or "Uploaded regions"
        try:
            scen = build_upload(geojson, depot, name=label, seed=seed, settings=self.settings)
        except UploadTooLarge as exc:
            raise TooLarge(str(exc)) from None
        except ScenarioError as exc:
            raise BadInput(str(exc)) from None
        row = ScenarioRow(
            id=new_scenario_id(), kind="upload", builtin=None, name=label, geojson=geojson,
            depot=scen.start.tolist(), seed=seed, n_regions=scen.n_regions, n_points=scen.n_points,
            attribution=None,
        )
        with transaction(self.factory) as db:
            db.add(row)
        return row

    def scenario_info(self, row: ScenarioRow, *, detail: bool = False) -> dict[str, Any]:
        base = self.catalog.base(row)
        out: dict[str, Any] = {
            "id": row.id, "name": row.name, "kind": row.kind, "regions": row.n_regions, "vertices": row.n_points,
            "depot": [float(x) for x in base.start], "default_budget_m": round(self.catalog.default_budget(row), 1),
            "attribution": row.attribution, "gammas": list(base.gammas),
        }
        if detail:
            out["region_names"] = base.region_names
            out["regions_geojson"] = self.catalog.display(row)
            out["points"] = [[float(x), float(y), int(r)] for (x, y), r in zip(base.points, base.point_region)]
            out["seed"] = row.seed
        return out

    # -- sessions --------------------------------------------------------------------------------------------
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
    ) -> tuple[SessionRow, str]:
        """A new session and its bearer token (returned once, stored only as a hash)."""
        s = self.settings
        if not (1 <= robots <= s.max_robots):
            raise BadInput(f"robots must be between 1 and {s.max_robots}, got {robots}")
        if not (1 <= questions <= s.max_questions):
            raise BadInput(f"questions must be between 1 and {s.max_questions}, got {questions}")
        if user_model not in USER_MODELS:
            raise BadInput(f"user_model must be one of {list(USER_MODELS)}, got {user_model!r}")
        method = method or METHOD_FOR_USER_MODEL[user_model]
        if method not in queries.GENERATORS:
            raise BadInput(f"unknown method {method!r}; choose one of {sorted(queries.GENERATORS)}")
        solver = solver or s.solver
        if solver not in planning.INTERACTIVE:
            raise BadInput(f"unknown solver {solver!r}; sessions plan with one of {sorted(planning.INTERACTIVE)}")
        if seed is None:
            seed = secrets.randbelow(2**31)
        row = self.scenario_row(scenario_id)
        if budgets is None or len(budgets) == 0:
            budgets = [self.catalog.default_budget(row)] * robots
        elif len(budgets) == 1:
            budgets = list(budgets) * robots
        if len(budgets) != robots:
            raise BadInput(f"{len(budgets)} budgets given for {robots} robots (give one, or one per robot)")
        if any(not np.isfinite(b) or b <= 0 for b in budgets):
            raise BadInput("every budget must be a positive number of metres")
        if any(b > MAX_BUDGET_M for b in budgets):
            raise BadInput(f"every budget must be at most {MAX_BUDGET_M:.0f} metres (twice round the Earth)")
        scen = self.catalog.for_fleet(row, robots, budgets)
        reach = scen.dist[scen.start_node, : scen.n_points] + scen.dist[: scen.n_points, scen.end_node]
        if float(reach.min()) > float(scen.budgets.max()) * (1 + planning.BUDGET_RTOL):
            raise BadInput(f"no robot can reach any observation point: the nearest one is {reach.min() / 1000:.1f} km "
                           f"there and back, the largest budget is {scen.budgets.max() / 1000:.1f} km")
        state = queries.start(scen, method=method, seed=seed, solver=solver).to_dict()
        token = secrets.token_urlsafe(24)
        sess = SessionRow(
            id=secrets.token_hex(8), token_hash=hash_token(token), scenario_id=row.id, label=label or None,
            robots=robots, budgets=[float(b) for b in budgets], questions=questions, user_model=user_model,
            method=method, solver=solver, seed=seed, status="active", revision=0, answered=0,
            state=state, initial_state=state,
        )
        with transaction(self.factory) as db:
            db.add(sess)
        return self.load(sess.id), token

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

    # -- the learning loop -----------------------------------------------------------------------------------
    def current(self, sess: SessionRow, *, browser: bool = False) -> CurrentQuery:
        """The question to show now, computing and storing it when the session has none at its revision.

        ``browser``: the question page asks (a person will look at the maps), so the next queries are computed
        ahead from the first question on; an API client gets that only once it has paused before answering.
        """
        for _ in range(5):  # a concurrent answer may move the revision on while we compute; then go again
            sess = self.load(sess.id)
            if sess.status != "active":
                return CurrentQuery(sess, None)
            with self.factory() as db:
                q = db.scalar(select(QueryRow).where(QueryRow.session_id == sess.id, QueryRow.revision == sess.revision))
            if q is not None:
                self._prefetch_next(sess, q, self._last_answer(sess) if self.prefetch.enabled and sess.answered else None,
                                    browser)
                return CurrentQuery(sess, q)
            scen = self.scenario_of(sess)
            last = self._last_answer(sess) if self.prefetch.enabled and sess.answered else None
            pair = None
            if last is not None:  # the state is the one this answer produced (also after an undo)
                pair = self.prefetch.take(Prefetch.key(sess.id, last[0].query_id, last[0].preferred == "new"))
            if pair is None:
                pair = build_pair(scen, sess.seed, queries.propose(scen, queries.LearnerState.from_dict(sess.state)))
            if pair.proposal.converged:
                # Nothing informative is left to ask (SPEC section 3): the session ends early.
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
                select(AnswerRow, QueryRow.created_at).join(QueryRow, QueryRow.id == AnswerRow.query_id)
                .where(AnswerRow.session_id == sess.id, AnswerRow.undone_at.is_(None))
                .order_by(AnswerRow.id.desc()).limit(1)
            ).first()
        return None if row is None else (row[0], row[1])

    def _prefetch_next(self, sess: SessionRow, q: QueryRow, last: tuple[AnswerRow, datetime] | None,
                       browser: bool = False) -> None:
        """Compute, in the background, the next query for each of the two answers ``q`` can get.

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
        scen = self.scenario_of(sess)
        for pick in (0, 1):
            self.prefetch.schedule(Prefetch.key(sess.id, q.id, bool(pick)), _next_pair, scen, sess.seed, sess.state,
                                   q.payload, pick, self.catalog.display(sess.scenario), self.settings.map_tiles)

    def _query_row(self, sess: SessionRow, pair: "NextPair") -> QueryRow:
        return QueryRow(
            id=secrets.token_hex(8), session_id=sess.id, k=sess.answered + 1, revision=sess.revision,
            incumbent_side=pair.incumbent, options=pair.options, payload=pair.proposal.to_dict(),
        )

    def question_maps(self, sess: SessionRow, q: QueryRow) -> dict[str, maps.MapParts]:
        """Both options' maps: rendered ahead by the prefetch process, or now (and kept for reloads)."""
        with self._cache_lock:
            hit = self._rendered.get(q.id)
        if hit is None:
            hit = render_maps(self.catalog.display(sess.scenario), q.options, self.scenario_of(sess).points.tolist(),
                              self.settings.map_tiles)
            self._remember_maps(q.id, hit)
        return hit

    def _remember_maps(self, query_id: str, parts: dict[str, maps.MapParts]) -> None:
        nbytes = maps_nbytes(parts)
        with self._cache_lock:
            if nbytes <= self._rendered.maxsize:  # maps larger than the whole cache are drawn again on a reload
                self._rendered[query_id] = parts

    def answer(self, sess: SessionRow, query_id: str, choice: str) -> SessionRow:
        """Record ``choice`` ("A" or "B") for ``query_id``: one transaction, or 409 and nothing recorded."""
        if choice not in ("A", "B"):
            raise BadInput(f"choice must be \"A\" or \"B\", got {choice!r}")
        with self.factory() as db:
            q = (db.get(QueryRow, query_id) if isinstance(query_id, str) and len(query_id) <= 40
                 and not unstorable_text(query_id) else None)
        sess = self.load(sess.id)
        if q is None or q.session_id != sess.id:
            raise Conflict(f"query_id {query_id!r} was not asked in this session; GET the current query")
        if q.revision != sess.revision:
            raise Conflict(f"query_id {query_id!r} is not the current question (already answered or undone)")
        if sess.status != "active":
            raise Conflict("this session is finished; no more answers are taken (undo the last answer to change it)")
        scen = self.scenario_of(sess)
        state = queries.LearnerState.from_dict(sess.state)
        pick = 0 if choice == q.incumbent_side else 1  # core: 0 keeps T_curr, 1 takes T_new
        new_state = queries.record(scen, state, queries.Query.from_dict(dict(q.payload)), pick).to_dict()
        answered = sess.answered + 1
        status = "done" if answered >= sess.questions else "active"
        try:
            with transaction(self.factory) as db:
                # The compare-and-set comes first: it takes the write lock and decides who wins a race.
                res = db.execute(
                    update(SessionRow)
                    .where(SessionRow.id == sess.id, SessionRow.revision == q.revision)
                    .values(revision=q.revision + 1, answered=answered, state=new_state, status=status,
                            updated_at=utcnow())
                )
                if res.rowcount != 1:
                    raise Conflict(f"query_id {query_id!r} is not the current question (already answered)")
                db.add(AnswerRow(session_id=sess.id, query_id=q.id, k=q.k, choice=choice,
                                 preferred="incumbent" if pick == 0 else "new", state_after=new_state))
        except IntegrityError:
            raise Conflict(f"query_id {query_id!r} was already answered") from None
        return self.load(sess.id)

    def undo(self, sess: SessionRow) -> SessionRow:
        """Take back the last answer: the session returns to the state before it (the answer row is kept)."""
        sess = self.load(sess.id)
        active = self.answers(sess)
        if not active:
            raise Conflict("there is no answer to undo")
        last = active[-1]
        previous = active[-2].state_after if len(active) > 1 else sess.initial_state
        with transaction(self.factory) as db:
            res = db.execute(
                update(SessionRow)
                .where(SessionRow.id == sess.id, SessionRow.revision == sess.revision)
                .values(revision=sess.revision + 1, answered=sess.answered - 1, state=previous, status="active",
                        updated_at=utcnow())
            )
            if res.rowcount != 1:
                raise Conflict("the session changed meanwhile; reload and undo again")
            db.execute(update(AnswerRow).where(AnswerRow.id == last.id).values(undone_at=utcnow()))
        return self.load(sess.id)

    def answers(self, sess: SessionRow, *, include_undone: bool = False) -> list[AnswerRow]:
        with self.factory() as db:
            stmt = select(AnswerRow).where(AnswerRow.session_id == sess.id)
            if not include_undone:
                stmt = stmt.where(AnswerRow.undone_at.is_(None))
            return list(db.scalars(stmt.order_by(AnswerRow.id)).all())

    # -- results ---------------------------------------------------------------------------------------------
    def weights(self, sess: SessionRow) -> np.ndarray:
        """The learned estimate (``core.queries.estimate``: the default learner's posterior mean, the paper's
        methods' Chebyshev centre), memoised per session revision."""
        key = (sess.id, int(sess.revision))
        with self._cache_lock:
            hit = self._estimates.get(key)
        if hit is None:
            hit = queries.estimate(self.scenario_of(sess), queries.LearnerState.from_dict(sess.state))
            with self._cache_lock:
                self._estimates[key] = hit
        return hit.copy()

    def result(self, sess: SessionRow) -> dict[str, Any]:
        scen = self.scenario_of(sess)
        state = queries.LearnerState.from_dict(sess.state)
        w = self.weights(sess)
        imp = geo.region_importance(scen, w)
        tours = state.tours()
        return {
            "id": sess.id,
            "status": sess.status,
            "scenario_id": sess.scenario_id,
            "method": sess.method,
            "user_model": sess.user_model,
            "answered": sess.answered,
            "questions": sess.questions,
            "weights": geo.weights_table(scen, w),
            "estimate": queries.estimate_kind(sess.method),
            "importance": [{"region": r.name, "importance": float(v)} for r, v in zip(scen.regions, imp)],
            "tours": geo.tours_geojson(scen, tours),
            "lengths_m": [round(float(x), 1) for x in tour_lengths(scen, tours)],
            "budgets_m": [round(float(b), 1) for b in scen.budgets],
            "visits": geo.visits_per_region(scen, tours),
            "features": geo.feature_list(scen, features(scen, tours)),
            "answers": [_answer_dict(a) for a in self.answers(sess)],
            "attribution": sess.scenario.attribution,
        }

    def tours_file(self, sess: SessionRow, fmt: str) -> TourFile:
        """The session's current best tours (T_curr, the ones its result shows) as a GeoJSON or GPX file.

        ``geojson``: :func:`app.geo.tours_geojson` (a ``LineString`` per robot from the depot and back, and
        the depot ``Point``), with the scenario's attribution when it has one. ``gpx``: GPX 1.1 from
        :func:`app.geo.tours_gpx` (a waypoint per visited vertex and one route per robot).
        """
        if fmt not in TOUR_MEDIA_TYPES:
            raise BadInput(f"format must be one of {sorted(TOUR_MEDIA_TYPES)}, got {fmt!r}")
        scen = self.scenario_of(sess)
        tours = queries.LearnerState.from_dict(sess.state).tours()
        if fmt == "geojson":
            fc = geo.tours_geojson(scen, tours)
            if sess.scenario.attribution:
                fc["attribution"] = sess.scenario.attribution
            body = json.dumps(fc, indent=2)
        else:
            body = geo.tours_gpx(scen, tours, f"TourPref session {sess.id}: {sess.scenario.name}")
        return TourFile(body, TOUR_MEDIA_TYPES[fmt], f"tourpref-{sess.id}-tours.{fmt}")

    # -- admin -----------------------------------------------------------------------------------------------
    def check_admin(self, token: str | None) -> None:
        expected = self.settings.admin_token
        if not expected:
            raise AdminDisabled("admin is disabled: no TOURPREF_ADMIN_TOKEN is configured on this server")
        if not token or not hmac.compare_digest(hash_token(token), hash_token(expected)):
            raise Unauthorized("admin routes need 'Authorization: Bearer <admin token>'")

    def all_sessions(self) -> list[SessionRow]:
        with self.factory() as db:
            return list(db.scalars(select(SessionRow).order_by(SessionRow.created_at)).all())

    def export(self) -> list[dict[str, Any]]:
        """Every session: settings, learned weights, answers with timestamps (undone ones marked)."""
        out = []
        for sess in self.all_sessions():
            scen = self.scenario_of(sess)
            out.append({
                "id": sess.id, "label": sess.label, "scenario_id": sess.scenario_id, "scenario": sess.scenario.name,
                "robots": sess.robots, "budgets_m": sess.budgets, "questions": sess.questions,
                "user_model": sess.user_model, "method": sess.method, "solver": sess.solver, "seed": sess.seed,
                "status": sess.status, "answered": sess.answered,
                "created_at": _iso(sess.created_at), "updated_at": _iso(sess.updated_at),
                "weights": geo.weights_table(scen, self.weights(sess)),
                "estimate": queries.estimate_kind(sess.method),
                "answers": [_answer_dict(a) for a in self.answers(sess, include_undone=True)],
            })
        return out

    def export_csv(self) -> str:
        """The export in long form: one row per answer and one per learned weight, tagged by ``record``.

        ``estimate`` (which point estimate the weights are, as in the JSON export) is the last column, so the
        columns before it keep the positions they had before it was added."""
        cols = ["session_id", "label", "scenario_id", "method", "user_model", "status", "session_created_at",
                "record", "question", "query_id", "choice", "preferred", "answered_at", "undone_at",
                "region", "gamma", "weight", "estimate"]
        buf = io.StringIO()
        out = csv.writer(buf, lineterminator="\n")
        out.writerow(cols)
        for s in self.export():
            head = [s["id"], s["label"] or "", s["scenario_id"], s["method"], s["user_model"], s["status"], s["created_at"]]
            for a in s["answers"]:
                out.writerow(head + ["answer", a["question"], a["query_id"], a["choice"], a["preferred"],
                                     a["answered_at"], a["undone_at"] or "", "", "", "", s["estimate"]])
            for w in s["weights"]:
                out.writerow(head + ["weight", "", "", "", "", "", "", w["region"], w["gamma"], f"{w['weight']:.10g}",
                                     s["estimate"]])
        return buf.getvalue()


def _iso(t: datetime | None) -> str | None:
    return None if t is None else t.isoformat().replace("+00:00", "Z")


def _answer_dict(a: AnswerRow) -> dict[str, Any]:
    return {"question": a.k, "query_id": a.query_id, "choice": a.choice, "preferred": a.preferred,
            "answered_at": _iso(a.created_at), "undone_at": _iso(a.undone_at)}


def _warm() -> None:
    """In the prefetch process: import the app and load the compiled kernels (compiled by the server first)."""
    import core

    core.one_blas_thread()
    core.warm_up()


def _watch_parent(parent: int) -> None:
    """In the prefetch process: exit when the server that started it is gone (even after a SIGKILL)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, name="tourpref-parent-watch", daemon=True).start()


@dataclass(frozen=True)
class NextPair:
    """A proposal with its two options as the API returns them, and (when rendered ahead) their maps."""

    proposal: queries.Query
    incumbent: str = "A"
    options: dict[str, Any] | None = None
    maps: dict[str, maps.MapParts] | None = None


def build_pair(scen: Scenario, seed: int, proposal: queries.Query) -> NextPair:
    """The options of a proposal; which side shows the incumbent is drawn from the session seed and the step,
    so a rebuilt session shows the same."""
    if proposal.converged:
        return NextPair(proposal)
    rng = np.random.default_rng([int(seed), int(proposal.step), 0x51DE])
    incumbent = "A" if rng.random() < 0.5 else "B"
    other = "B" if incumbent == "A" else "A"
    options = {incumbent: _option(scen, proposal.current, proposal.phi_current),
               other: _option(scen, proposal.new, proposal.phi_new)}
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


def render_maps(regions: dict[str, Any], options: Mapping[str, Any], points: list, tiles: str | None) -> dict[str, maps.MapParts]:
    """The question page's two maps, drawn from the options' GeoJSON."""
    return {side: maps.render(regions, options[side]["tours"], points=points, tiles=tiles) for side in ("A", "B")}


def _next_pair(scen: Scenario, seed: int, state: Mapping[str, Any], payload: Mapping[str, Any], pick: int,
               regions: dict[str, Any], tiles: str | None) -> NextPair:
    """In the prefetch process: the pair after answering ``payload`` with ``pick`` (the same record() call
    answer() makes, then propose), its options and their maps."""
    after = queries.record(scen, queries.LearnerState.from_dict(dict(state)), queries.Query.from_dict(dict(payload)), pick)
    pair = build_pair(scen, seed, queries.propose(scen, after))
    if pair.options is None:
        return pair
    return NextPair(pair.proposal, pair.incumbent, pair.options,
                    render_maps(regions, pair.options, scen.points.tolist(), tiles))


def session_summary(sess: SessionRow) -> dict[str, Any]:
    return {
        "id": sess.id, "scenario_id": sess.scenario_id, "label": sess.label, "robots": sess.robots,
        "budgets_m": sess.budgets, "questions": sess.questions, "user_model": sess.user_model,
        "method": sess.method, "solver": sess.solver, "seed": sess.seed, "status": sess.status,
        "answered": sess.answered, "created_at": _iso(sess.created_at), "updated_at": _iso(sess.updated_at),
    }

