"""Every in-process cache of the app has a size bound (cachetools LRUs) and evicted entries are rebuilt.

The main test drives the real app in process (FastAPI's TestClient, a real SQLite file) through the REST API,
so the caches can be read afterwards: 300 sessions with distinct budgets, one fleet scenario each.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app import catalog
from app.config import Settings
from app.main import create_app
from app.maps import MapParts
from app.routes.pages import SESSION_COOKIE
from app.services.loop import RENDERED_CACHE_BYTES
from app.services.pairs import maps_nbytes
from app.services.prefetch import PREFETCH_CACHE_SIZE, Prefetch
from app.services.results import ESTIMATE_CACHE_SIZE

SESSIONS = 300
#: Point regions of the upload: 402 nodes with the depots, so one fleet's distance matrix is 1.3 MB and
#: 300 distinct fleets are about one and a half times FLEET_CACHE_BYTES (the bound is reached, not just
#: respected: about 200 fit, so the first hundred are evicted). The work is the distance matrices, about the
#: same per byte whatever the number of points; the sessions' own work (rows, first tours) is per session.
POINTS = 400


def point_upload(n: int, seed: int) -> dict:
    """``n`` point regions scattered in a 0.1 degree square (about 11 km) around the depot."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform([146.0, -18.1], [146.1, -18.0], (n, 2))
    return {
        "type": "FeatureCollection",
        "depot": [146.05, -18.05],
        "name": f"{n} buoys",
        "travel": "air",  # the square reaches the shore near Ingham; the caches do not depend on travel
        "features": [
            {
                "type": "Feature",
                "properties": {"name": f"Buoy {i}"},
                "geometry": {"type": "Point", "coordinates": p.tolist()},
            }
            for i, p in enumerate(pts)
        ],
    }


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[FastAPI, TestClient]]:
    # Rate limits off: 300 sessions from one address in a minute is the point here, not an attack.
    settings = Settings.from_env(
        {
            "TOURPREF_DATA_DIR": str(tmp_path_factory.mktemp("caches")),
            "TOURPREF_PREFETCH": "0",
            "TOURPREF_RATE_SESSIONS": "off",
        }
    )
    application = create_app(settings)
    with TestClient(application) as client:
        yield application, client


@pytest.mark.slow
def test_every_cache_stays_within_its_bound_over_300_sessions(app) -> None:
    application, client = app
    svc = application.state.services
    cat = svc.catalog
    up = client.post("/api/v1/scenarios", json=point_upload(POINTS, seed=0))
    assert up.status_code == 201, up.text
    scenario_id, owner = up.json()["id"], {"X-TourPref-Owner": up.json()["owner_token"]}
    created = []
    for i in range(SESSIONS):
        r = client.post(
            "/api/v1/sessions",
            json={
                "scenario_id": scenario_id,
                "robots": 1,
                "questions": 2,
                "user_model": "deterministic",
                "budgets": [9000.0 + i],
                "seed": i,
            },
            headers=owner,
        )  # distinct budgets: a fleet scenario of its own each
        assert r.status_code == 201, r.text
        created.append(r.json())
    # The other caches get entries too: results (estimates), the scenario's regions, a question page's maps.
    for c in created[-30:]:
        assert client.get(f"/api/v1/sessions/{c['id']}/result", headers=auth(c)).status_code == 200
    assert client.get(f"/api/v1/scenarios/{scenario_id}", headers=owner).status_code == 200
    last = created[-1]
    page = client.get(f"/s/{last['id']}", headers={"Cookie": f"{SESSION_COOKIE}={last['token']}"})
    assert page.status_code == 200 and 'class="folium-map"' in page.text

    caches = {
        "Catalog._base": (cat._base, catalog.BASE_CACHE_BYTES),
        "Catalog._fleet": (cat._fleet, catalog.FLEET_CACHE_BYTES),
        "Catalog._display": (cat._display, catalog.DISPLAY_CACHE_BYTES),
        "Loop._rendered": (svc.loop._rendered, RENDERED_CACHE_BYTES),
        "Results._estimates": (svc.results._estimates, ESTIMATE_CACHE_SIZE),
        "Prefetch._futures": (svc.prefetch._futures, PREFETCH_CACHE_SIZE),
    }
    for name, (cache, bound) in caches.items():
        assert cache.maxsize == bound, name
        assert len(cache) <= cache.currsize <= bound, name  # currsize is the count or the estimated bytes
    assert scenario_id in cat._base and scenario_id in cat._display and len(svc.loop._rendered) == 1
    assert len(svc.results._estimates) == 30

    # The fleet bound was reached: fleets were evicted and the cache is full to within one fleet's size.
    fleet = max(e.nbytes for e in cat._fleet.values())
    assert fleet == catalog.fleet_nbytes(svc.sessions.scenario_of(svc.sessions.load(last["id"]))) > 1_200_000
    assert len(cat._fleet) < SESSIONS and cat._fleet.currsize > cat._fleet.maxsize - fleet
    print(
        f"\nfleet cache: {len(cat._fleet)} of {SESSIONS} fleets, {cat._fleet.currsize / 2**20:.1f} MiB "
        f"of {cat._fleet.maxsize / 2**20:.0f} MiB, {fleet} bytes each"
    )

    # A session whose fleet was evicted works as before: its scenario is rebuilt on the next request.
    first = created[0]
    key = (scenario_id, 1, (9000.0,))
    assert key not in cat._fleet
    q = client.get(f"/api/v1/sessions/{first['id']}/query", headers=auth(first)).json()
    assert q["done"] is False and q["question"] == 1 and set(q["options"]) == {"A", "B"}
    r = client.post(
        f"/api/v1/sessions/{first['id']}/answers", json={"query_id": q["query_id"], "choice": "A"}, headers=auth(first)
    )
    assert r.status_code == 201 and r.json()["answered"] == 1
    assert key in cat._fleet and cat._fleet.currsize <= cat._fleet.maxsize


def auth(created: dict) -> dict[str, str]:
    return {"Authorization": f"Bearer {created['token']}"}


def test_prefetch_keeps_at_most_its_bound_of_jobs() -> None:
    pf = Prefetch(enabled=True, process=False)
    try:
        keys = [f"s{i}:q:0" for i in range(3 * PREFETCH_CACHE_SIZE)]
        for k in keys:
            pf.schedule(k, int, 1)  # one at a time: each job finishes before the next is scheduled
            with pf._lock:
                fut = pf._futures[k]
            assert fut.result(timeout=10) == 1
        assert list(pf._futures) == keys[-PREFETCH_CACHE_SIZE:]  # the newest kept, the oldest dropped
        assert pf.take(keys[-1]) == 1 and pf.take(keys[0]) is None
    finally:
        pf.close()


def test_rendered_maps_are_bounded_in_bytes(make_services) -> None:
    svc = make_services(TOURPREF_PREFETCH="0")
    pair = {"A": MapParts("<div>" + "a" * 2**20, "b" * 1000), "B": MapParts("<div>" + "c" * 2**20, "")}  # 2 MiB
    size = maps_nbytes(pair)
    for i in range(64):
        svc.loop._remember_maps(f"q{i}", pair)
    assert svc.loop._rendered.currsize <= RENDERED_CACHE_BYTES
    assert len(svc.loop._rendered) == RENDERED_CACHE_BYTES // size
    assert "q63" in svc.loop._rendered and "q0" not in svc.loop._rendered  # the newest kept, the oldest evicted
    # Maps larger than the whole cache are not kept (and evict nothing); the page draws them again.
    huge = {"A": MapParts("x" * RENDERED_CACHE_BYTES, ""), "B": MapParts("", "")}
    svc.loop._remember_maps("huge", huge)
    assert "huge" not in svc.loop._rendered and "q63" in svc.loop._rendered
