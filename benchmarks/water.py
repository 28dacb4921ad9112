"""Water routes on the reef: what building them costs and what they change.

For the bundled 17 GBR zones (2 robots) and the Green Zones nearest Townsville (4 robots x 1500 km; read from
the shared data by path, skipped without it), each built by air and by water:

- the build by air and by water, medians of ``--repeat`` runs each, interleaved, in one process (the kernels
  are loaded and the shoreline's index is read once per process, before the first run; the index read is
  reported apart). By water: reading the regions, growing the land and placing the points ("shore"), then
  routing; by air, reading the regions and measuring straight legs (what water adds is the difference);
- the straight legs between nodes that land blocks, and water / straight over those legs;
- a plan for uniform weights by each travel mode, its legs tested against the GSHHG full-resolution land (not
  grown): how many cross it, and the length of those legs over land.

With ``--sessions N`` it also times the default learner's questions on ``--question-map`` (the 17 zones, or N
Green Zones) by air and by water: N
Boltzmann users of the paper's design, each answering ``--answers`` questions in a session by air and one by
water, the two interleaved (their order alternating user by user), medians per question.

    tourpref bench water --sizes 17,40,161 --repeat 3
    tourpref bench water --sizes 17 --repeat 1 --sessions 16 --answers 10
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import LineString

from core import learning, planning
from core.geography import sea, shoreline, water
from core.geography.shore import box_of
from core.io import geojson as G
from core.scenario import Scenario, haversine
from core.users import USER_TYPES, BoltzmannUser, design_weights

from .common import BenchError


def build(size: int, travel: str) -> Scenario:
    if size == 17:
        return G.gbr17(robots=2, travel=travel)
    return G.green_zones(size, robots=4, budget_km=1500.0, travel=travel)


def over_land(scen: Scenario, tours: Sequence[np.ndarray]) -> tuple[int, int, float]:
    """Legs of the tours (as drawn: through their turn points) that cross the full-resolution land, of all, and
    the kilometres of those legs that lie over land."""
    place = sea.placement(scen.nodes)
    assert isinstance(place, sea.Placement)
    proj = place.shore.proj
    parts = shoreline.pieces(box_of(scen.nodes))
    land = shapely.union_all([shapely.transform(p, proj.forward) for lv in (1, 3) for p in parts[lv]])
    shapely.prepare(land)
    crossing = total = 0
    km = 0.0
    for k, t in enumerate(tours):
        nodes = [int(scen.start_nodes[k]), *map(int, t), int(scen.end_nodes[k])]
        for a, b in zip(nodes[:-1], nodes[1:], strict=True):
            leg = LineString(proj.forward(scen.path([a, b])))
            total += 1
            if land.intersects(leg):
                crossing += 1
                km += leg.intersection(land).length / 1000
    return crossing, total, km


def question_times(size: int, sessions: int, answers: int, seed: int = 0) -> None:
    """Median time of a default-learner question on a map by air and by water, interleaved."""
    scens = {"air": build(size, "air"), "water": build(size, "water")}
    types = list(USER_TYPES.values())
    times: dict[str, list[float]] = {"air": [], "water": []}
    for i in range(sessions):
        order = ("air", "water") if i % 2 == 0 else ("water", "air")
        for travel in order:
            scen = scens[travel]
            ut = types[i % len(types)]
            w = design_weights(scen, ut.sigma, ut.p, np.random.default_rng([seed, i]))
            state = learning.start(scen, "default", seed=seed + i)
            user = BoltzmannUser(w, seed=[seed, i])
            for _ in range(answers):
                t0 = time.perf_counter()
                q = learning.propose(scen, state)
                times[travel].append(1e3 * (time.perf_counter() - t0))
                if q.converged or q.phi_new is None:
                    break
                state = learning.record(scen, state, q, user.choose(q.phi_current, q.phi_new))
    air, wat = statistics.median(times["air"]), statistics.median(times["water"])
    print(
        f"default learner, {size} zones, {sessions} users x {answers} answers: median question {air:.1f} ms by air, "
        f"{wat:.1f} ms by water ({len(times['air'])} and {len(times['water'])} questions); water / air {wat / air:.2f}"
    )


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """``tourpref bench water``."""
    p = sub.add_parser("water", help="water routes: build time, blocked legs, a plan's legs over land")
    p.add_argument("--sizes", default="17,40,161", help="comma list: 17 (the bundled zones) or N Green Zones")
    p.add_argument("--repeat", type=int, default=3, help="builds per size (median reported)")
    p.add_argument("--sessions", type=int, default=0, help="time questions by air and by water (on --question-map)")
    p.add_argument("--question-map", type=int, default=17, help="the map of --sessions: 17 or N Green Zones")
    p.add_argument("--answers", type=int, default=10, help="answers per session of --sessions")
    return p


def run(args: argparse.Namespace) -> int:
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        raise BenchError(f"--sizes must be whole numbers separated by commas, got {args.sizes!r}") from None
    water.warm_up()  # the kernels are loaded from numba's cache (or compiled) before any timing
    t = time.perf_counter()
    shoreline._index()
    print(f"shoreline index read once per process: {time.perf_counter() - t:.2f} s")
    print(
        f"{'zones':>5} {'nodes':>5} {'air s':>6} {'build s':>8} {'shore s':>8} {'route s':>8} {'blocked':>14} "
        f"{'water/straight':>15} {'graph':>6} {'air: legs over land':>20} {'water':>10}"
    )
    for size in sizes:
        try:
            air = build(size, "air")
        except FileNotFoundError as exc:
            print(f"{size:>5} skipped: {exc}")
            continue
        times, route, by_air = [], [], []
        for _ in range(max(1, args.repeat)):
            t = time.perf_counter()
            air = build(size, "air")
            by_air.append(time.perf_counter() - t)
            t = time.perf_counter()
            scen = build(size, "water")
            times.append(time.perf_counter() - t)
            assert scen.routes is not None
            route.append(scen.routes.stats["seconds"])
        r = scen.routes
        assert r is not None
        straight = haversine(r.nodes[:, None], r.nodes[None])
        iu = np.triu_indices(len(r.nodes), 1)
        blocked = r.dist[iu] > straight[iu] * (1 + 1e-9)
        ratio = r.dist[iu][blocked] / straight[iu][blocked]
        w = np.ones(scen.n_features)
        a_cross, a_total, a_km = over_land(air, planning.solve(air, w, "default").tours)
        w_cross, w_total, _ = over_land(scen, planning.solve(scen, w, "default").tours)
        build_s, route_s = statistics.median(times), statistics.median(route)
        print(
            f"{size:>5} {len(r.nodes):>5} {statistics.median(by_air):>6.2f} {build_s:>8.2f} {build_s - route_s:>8.2f} "
            f"{route_s:>8.2f} "
            f"{f'{blocked.sum()} ({blocked.mean():.0%})':>14} "
            f"{f'{ratio.mean():.3f} / {ratio.max():.2f}':>15} {int(r.stats['graph']):>6} "
            f"{f'{a_cross} of {a_total}, {a_km:.0f} km':>20} {f'{w_cross} of {w_total}':>10}"
        )
    if args.sessions > 0:
        question_times(args.question_map, args.sessions, args.answers)
    return 0
