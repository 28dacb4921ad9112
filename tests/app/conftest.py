"""Fixtures of the app tests: a real TourPref server (``tools.local_server``: uvicorn in a subprocess on a
free port, a temporary SQLite file) where real server behaviour is at stake, the same app in the test's
process (``tests.inprocess``: TestClient) where it is not, in-process services, the demo's dimensions, a
small upload, and Debian's headless Chromium (through Playwright) with a page that records script errors and
axe-core's check of a page.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from core.io import geojson as G
from tests.inprocess import InProcessServer
from tools.local_server import Server

if TYPE_CHECKING:
    from app.services import Services

ADMIN_TOKEN = "test-admin-token-7f3a"

#: The built-in demo scenario the tests' sessions run on: its regions (one importance bar each) and its
#: features (one weight per region and decay), read from the scenario rather than written down.
_DEMO = G.demo()
DEMO_REGIONS = _DEMO.n_regions
DEMO_FEATURES = _DEMO.n_features


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One real server per test process (each xdist worker), admin enabled, shared by every module that needs a
    real server but not a fresh one (the browser's pages, clients over HTTP): each test makes the sessions,
    studies and uploads it looks at, and finds them by their ids."""
    srv = Server(tmp_path_factory.mktemp("tourpref"), {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


@pytest.fixture
def fresh_server(tmp_path: Path) -> Iterator[Server]:
    """A server of its own (for restarts and for counting everything stored)."""
    srv = Server(tmp_path, {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


@pytest.fixture
def app_server(tmp_path: Path) -> Iterator[InProcessServer]:
    """The app in this process on a fresh SQLite file, admin enabled (validation, 4xx, what is stored)."""
    srv = InProcessServer(tmp_path / "app", {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def module_app_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[InProcessServer]:
    """Like ``app_server``, one per test module."""
    srv = InProcessServer(tmp_path_factory.mktemp("app"), {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


def admin_export(srv: Server | InProcessServer) -> dict:
    r = srv.client(ADMIN_TOKEN).get("/api/v1/admin/export")
    assert r.status_code == 200, r.text
    return r.json()


def small_upload(name: str = "Test reef", depot=(146.0, -18.0), **extra) -> dict:
    """Three square regions near (146, -18) and a point region, planned in straight lines (travel 'air': some of
    them lie on land near Ingham; the water routes' tests place their own regions at sea)."""

    def square(x: float, y: float, d: float = 0.05) -> dict:
        return {"type": "Polygon", "coordinates": [[[x, y], [x + d, y], [x + d, y + d], [x, y + d], [x, y]]]}

    feats = [
        {
            "type": "Feature",
            "properties": {"name": f"{name} {i}"},
            "geometry": square(146.0 + 0.1 * i, -18.1 + 0.05 * i),
        }
        for i in range(3)
    ]
    feats.append(
        {
            "type": "Feature",
            "properties": {"name": "Buoy"},
            "geometry": {"type": "Point", "coordinates": [146.2, -17.9]},
        }
    )
    return {"type": "FeatureCollection", "features": feats, "depot": list(depot), "travel": "air", **extra}


def sea_upload(name: str = "Green Island reefs") -> dict:
    """Three square regions by Green Island off Cairns (one half on the island), a point region at sea and the
    demo's depot in Cairns harbour, planned by water."""

    def square(x: float, y: float, d: float = 0.04) -> dict:
        return {"type": "Polygon", "coordinates": [[[x, y], [x + d, y], [x + d, y + d], [x, y + d], [x, y]]]}

    feats = [
        {"type": "Feature", "properties": {"name": f"{name} {i}"}, "geometry": square(145.95 + 0.06 * i, -16.78)}
        for i in range(3)
    ]
    feats.append(
        {
            "type": "Feature",
            "properties": {"name": "Buoy"},
            "geometry": {"type": "Point", "coordinates": [146.05, -16.9]},
        }
    )
    return {"type": "FeatureCollection", "features": feats, "depot": [145.7806, -16.9211], "travel": "water"}


@pytest.fixture
def make_services(tmp_path: Path) -> Iterator[Callable[..., Services]]:
    """``make_services(data_dir=tmp_path, **env)`` -> the app's services in process on a migrated SQLite file,
    with the built-ins inserted; their prefetch pool and database engine are closed at the end of the test."""
    from app.config import Settings
    from app.db import make_engine, make_sessionmaker
    from app.main import migrate
    from app.services import Services

    made: list[tuple[Services, object]] = []

    def make(data_dir: Path | None = None, **env: str) -> Services:
        settings = Settings.from_env({"TOURPREF_DATA_DIR": str(data_dir or tmp_path), **env})
        migrate(settings)
        engine = make_engine(settings.database_url)
        svc = Services(settings, make_sessionmaker(engine))
        made.append((svc, engine))
        svc.scenarios.ensure_builtins()
        return svc

    yield make
    for svc, engine in made:
        svc.prefetch.close()
        engine.dispose()


@pytest.fixture
def page(chromium):
    """A desktop-sized tab; ``page.problems`` collects script errors, console errors and dialogs."""
    ctx = chromium.new_context(viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    problems: list[str] = []
    pg.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    pg.on("console", lambda m: problems.append(f"console: {m.text}") if m.type == "error" else None)
    pg.on("dialog", lambda d: (problems.append(f"dialog: {d.message}"), d.dismiss()))
    pg.problems = problems
    yield pg
    ctx.close()


#: axe-core impacts that fail a page (minor and moderate findings are reported by axe but do not fail it).
AXE_FAILING = ("serious", "critical")


def axe_problems(page) -> list[str]:
    """axe-core's serious and critical violations on the page as it is now, one line each (empty: none)."""
    from axe_playwright_python.sync_playwright import Axe

    results = Axe().run(page)
    return [
        f"{v['id']} ({v['impact']}): {v['help']} at {[n['target'] for n in v['nodes']][:3]}"
        for v in results.response["violations"]
        if v["impact"] in AXE_FAILING
    ]
