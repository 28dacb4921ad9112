"""Next queries computed ahead, in a process of their own, while the person looks at the current pair.

When a question is shown, the two states its answers can lead to are known, and ``propose`` is a pure
function of the state (core.learning), so both possible next queries (and their maps) are computed in one
background process. This is a cache, not session state: without a hit (another worker, a restart, a job not
started yet) the query is computed on demand exactly as it would have been.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Hashable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from cachetools import LRUCache

from core import learning
from core.scenario import Scenario

from ..maps import Basemap
from .pairs import NextPair, build_pair, render_maps

log = logging.getLogger("tourpref")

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

#: Fleets (scenario, robots, budgets, method) remembered as planned ahead, per process (learning.prepare).
PREPARED_FLEETS = 256


class _Jobs(LRUCache):
    """Prefetch futures by key; a job pushed out by newer ones is cancelled (a queued job then never runs)."""

    def popitem(self) -> tuple[str, Future]:
        key, fut = super().popitem()
        fut.cancel()
        return key, fut


class Prefetch:
    """The background process and its jobs, keyed by (session, query, answer).

    The state after an answer to a stored query is fixed by those three, so a hit is the identical query that
    would have been computed on demand.
    """

    def __init__(self, enabled: bool, max_entries: int = PREFETCH_CACHE_SIZE, *, process: bool = True) -> None:
        self.enabled = enabled
        self.max_entries = max_entries
        self._pool: Executor | None = None
        if enabled:
            # A process of its own, so speculative work never holds this process's GIL while a request
            # waits for it (a thread did: answers got slower when nobody paused between questions).
            self._pool = (
                ProcessPoolExecutor(
                    max_workers=1,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=_watch_parent,
                    initargs=(os.getpid(),),
                )
                if process
                else ThreadPoolExecutor(max_workers=1, thread_name_prefix="tourpref-prefetch")
            )
        self._futures: _Jobs = _Jobs(max_entries)  # not thread-safe: always under self._lock
        self._lock = threading.Lock()
        # Once-per-scenario work of a new session (learning.prepare) in this process: one thread, off the
        # request path; the planners release the GIL, so requests go on meanwhile.
        self._prepare = ThreadPoolExecutor(max_workers=1, thread_name_prefix="tourpref-prepare")
        # Fleets already planned ahead: a study's sessions share one, and handing its library (megabytes near
        # the upload caps) to the prefetch process again for every session would be work done twice.
        self._prepared: LRUCache = LRUCache(PREPARED_FLEETS)  # under self._lock

    @staticmethod
    def key(session_id: str, query_id: str, pick: int, marks: Sequence[Sequence[Any]] = ()) -> str:
        """The state after answering a stored query is fixed by (session, query, answer) and the marks made since
        (a mark changes nothing else): a cheap exact key (``pick`` as core records it: 0 keeps T_curr, 1 takes
        T_new, ``learning.SAME``; ``marks`` as the stored state holds them, ``[region, mark]`` pairs in the
        order made, which the learner reads too), so a question prepared before a mark is never served after
        it. ``pick`` comes last (:meth:`take`)."""
        signs = ",".join(f"{int(r)}{'+' if m == learning.MATTERS else '-'}" for r, m in marks)
        return f"{session_id}:{query_id}:{signs}:{int(pick)}"

    def drop(self, session_id: str) -> None:
        """Cancel and forget every job of ``session_id`` (its question was replaced: a mark, an undo)."""
        prefix = f"{session_id}:"
        with self._lock:
            keys = [k for k in self._futures if k.startswith(prefix)]
            futures = [self._futures.pop(k) for k in keys]
        for fut in futures:
            fut.cancel()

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

    def prepare(self, key: Hashable, scen: Scenario, method: str) -> None:
        """Start the once-per-scenario work ``method``'s questions need (the default learner's plan library)
        in this process, then hand what it built to the prefetch process, so that neither the session's first
        question nor its first prefetched one plans it again; once per ``key`` (the scenario, fleet and method)
        among the recent ones. Only a head start: a question asked meanwhile waits for the build in its own
        process instead of repeating it, and asks what it would have asked anyway."""
        with self._lock:
            if key in self._prepared:
                return
            self._prepared[key] = True
        self._prepare.submit(self._plan_ahead, scen, method)

    def _plan_ahead(self, scen: Scenario, method: str) -> None:
        # Built here, on every core (the planners release the GIL), and sent as a result: building it in both
        # processes at once took twice the CPU, and the first question waited for the slower of the two.
        built = _prepare(scen, method)
        pool = self._pool
        if built is None or pool is None:
            return
        try:
            pool.submit(learning.adopt, built)
        except Exception:  # noqa: BLE001 - a broken pool: the next schedule() reports and drops it
            pass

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

    def take(self, key: str) -> NextPair | None:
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
        self._prepare.shutdown(wait=False, cancel_futures=True)
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


def next_pair(
    scen: Scenario,
    seed: int,
    state: Mapping[str, Any],
    payload: Mapping[str, Any],
    pick: int,
    base: Basemap,
) -> NextPair:
    """In the prefetch process: the pair after answering ``payload`` with ``pick`` (the same record() call
    an answer makes, then propose), its options and their maps."""
    after = learning.record(
        scen, learning.LearnerState.from_dict(dict(state)), learning.Query.from_dict(dict(payload)), pick
    )
    pair = build_pair(scen, seed, learning.propose(scen, after))
    if pair.options is None:
        return pair
    return NextPair(pair.proposal, pair.incumbent, pair.options, render_maps(base, pair.options, scen.points.tolist()))


def _prepare(scen: Scenario, method: str) -> learning.Library | None:
    """:func:`core.learning.prepare`; a failure only costs the head start (the question computes the same work
    on demand, and reports any error there)."""
    try:
        return learning.prepare(scen, method)
    except Exception:  # noqa: BLE001
        log.warning("planning ahead failed; the first question that needs it does it", exc_info=True)
        return None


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
