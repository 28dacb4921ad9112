"""A scenario's plan library: tours planned once for draws of the default learner's prior, offered as
candidate questions next to the plans for the current posterior.

Why: the candidates planned for the posterior (its mean and a few of its samples) only go where the posterior
already puts value. A person whose value sits in regions no answer has touched yet is then never asked about
them: the posterior spreads a small share over every untested region, so its mean and its samples plan tours
through the regions it has found. Draws of the prior are people of every kind the prior allows, focused on a
few regions anywhere on the map included, and their well-planned tours are questions a posterior-only pool
does not hold. It is the pool of the clairvoyant reference (:mod:`benchmarks.query_tree_bound`, which plans
``T*`` for a population of people) with the learner's prior as the population.

The library depends only on the scenario and its size, not on a person: it is planned once per scenario and
process (a cache keyed on the scenario's content) and shared by every session. Another process that needs the
same library (the app's prefetch process) can be handed it (:func:`adopt`) instead of planning it again.
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass

import numpy as np
from cachetools import LRUCache

from .. import planning
from ..scenario import Scenario
from .posterior import prior_particles

#: Iterations of the iterated local search each library plan gets after the fast planner (0: none; the learner
#: polishes the candidates it ranks best anyway, library plans among them).
POLISH_ITERATIONS = 0
#: The library's random stream: one fixed library per scenario and size, whoever asks.
LIBRARY_SEED = 20220401


@dataclass(frozen=True)
class Library:
    """Plans for ``len(weights)`` prior draws: their weights (rows, one per feature), tours and features, and
    the cache key they were planned for (the scenario's digest and the size)."""

    key: tuple[bytes, int]
    weights: np.ndarray
    tours: tuple[tuple[np.ndarray, ...], ...]
    phis: np.ndarray


#: Libraries of recent scenarios (a few MB each at the upload cap of 500 regions: weights and features of every
#: plan); an evicted one is planned again on its next use, identically.
_CACHE: LRUCache = LRUCache(maxsize=8)
_LOCK = threading.Lock()
_BUILDING: dict[tuple[bytes, int], threading.Lock] = {}  # one build per key: other callers wait for it


def scenario_key(scenario: Scenario) -> bytes:
    """A digest of everything a plan depends on: locations, regions, depots, budgets, access and decays."""
    h = hashlib.sha256()
    for arr in (scenario.points, scenario.point_region, scenario.starts, scenario.ends, scenario.budgets):
        h.update(np.ascontiguousarray(arr).tobytes())
    h.update(np.packbits(scenario.access).tobytes())
    h.update(repr((scenario.gammas, scenario.geographic, scenario.access.shape)).encode())
    return h.digest()


def plan_library(scenario: Scenario, size: int, *, threads: int | None = None) -> Library:
    """The scenario's library of ``size`` plans (cached): :func:`prior_draws` (one decay per region, decay
    shares shared by a person, the concentration of the region weights log-uniform), planned by the fast
    planner (:func:`build`: a new session's first question waits for it) and, when :data:`POLISH_ITERATIONS` is
    positive, polished with that many iterations of the iterated local search. ``threads``: as in :func:`build`
    (a library is the same on any number, so the cache ignores it)."""
    key = (scenario_key(scenario), int(size))
    with _LOCK:
        hit: Library | None = _CACHE.get(key)
        if hit is not None:
            return hit
        building = _BUILDING.setdefault(key, threading.Lock())
    with building:  # a second caller waits here for the first one's library
        with _LOCK:
            hit = _CACHE.get(key)
        if hit is None:
            hit = build(scenario, int(size), threads=threads)
            with _LOCK:
                _CACHE[key] = hit
                _BUILDING.pop(key, None)
    return hit


def adopt(lib: Library) -> None:
    """Keep ``lib``, planned by another process or thread for the same scenario and size, as this process's
    library for them: the next :func:`plan_library` call for that key returns it instead of planning it."""
    with _LOCK:
        _CACHE[lib.key] = lib


def prior_draws(scenario: Scenario, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` people drawn from the shipped learner's prior as shipped: feature weights (rows), one decay per
    region with a person's decay shares shared, the region weights' concentration and beta from their priors."""
    G = len(scenario.gammas)
    return prior_particles("decay", scenario.n_regions, G, n, rng, shared=1.0, beta=None, concentration=None).weights(G)


def build(scenario: Scenario, size: int, *, threads: int | None = None) -> Library:
    """Plan the library of :func:`plan_library` without its cache, on ``threads`` threads (default
    every core; the same library on any number)."""
    W = prior_draws(scenario, size, np.random.default_rng(LIBRARY_SEED))
    n = planning.CORES if threads is None else max(1, int(threads))
    plans = planning.solve_many(scenario, list(W), "local", seed=0, threads=n)
    if POLISH_ITERATIONS:
        plans = [
            planning.solve(scenario, w, solver="ils", seed=0, start=p.tours, iterations=POLISH_ITERATIONS)
            for w, p in zip(W, plans, strict=True)
        ]
    phis = np.array([p.features(scenario) for p in plans])
    return Library((scenario_key(scenario), size), W, tuple(p.tours for p in plans), phis)
