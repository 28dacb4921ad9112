"""Shared test fixtures. Tests that need ../shared/data skip with a reason when it is absent.

Tools the test command installs (Debian's chromium and postgresql, the test extra's packages) are different:
on a developer's machine a missing one skips its tests with a reason, but under ``CI=true`` it fails them, so
a CI run that could not install something is red instead of green without having tested it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest

from core.io import geojson as G

#: True under CI (``CI=true``, as CI services set it): a missing installed tool is then a failure.
IN_CI = os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile every kernel once, before any test: on a fresh clone the on-disk cache is empty, and the first
    test servers (and their prefetch processes) would otherwise compile it side by side inside their start-up
    timeout. With the cache in place this takes about a second."""
    import core

    core.warm_up(core.warm_processes())


#: The modules that took longest in a whole run here (``scripts/test``, wall time summed per module; a module
#: that is first on its process to use the shared app server or PostgreSQL also pays for starting it),
#: longest first: started first so that none of them is what the last process is still running.
LONGEST_MODULES = (
    "tests/reliability/test_load.py",
    "tests/reliability/test_faults.py",
    "tests/reliability/test_workers.py",
    "tests/app/test_browser.py",
    "tests/contract/test_contract.py",
    "tests/learning/test_posterior.py",
    "tests/reliability/test_security.py",
    "tests/app/test_accessibility.py",
    "tests/app/test_layout_browser.py",
    "tests/test_benchmarks.py",
    "tests/app/test_services.py",
    "tests/reliability/test_postgres.py",
    "tests/reliability/test_outage.py",
    "tests/reliability/test_backup.py",
    "tests/app/test_api.py",
    "tests/learning/test_bayes.py",
    "tests/test_query_tree_bound.py",
    "tests/app/test_serve.py",
    "tests/app/test_studies_browser.py",
    "tests/experiments/test_runner.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark what needs a tool the fast loop goes without (pyproject.toml registers the markers): ``browser``
    for every test that drives Chromium (the ``chromium`` fixture, directly or through ``page``), ``postgres``
    for every test on a PostgreSQL server (the ``postgres`` fixture, or a backend parametrised to
    ``postgresql``). ``slow`` is written on the tests themselves.

    The longest modules run first, :data:`LONGEST_MODULES` in that order and then those with the most slow
    tests (a stable sort, so a module's tests stay together and in order): under ``--dist loadfile`` a long
    module that starts last keeps one process busy while the others wait. xdist hands the modules out in this
    order only with ``--no-loadscope-reorder`` (scripts/test passes it); by default it re-sorts them by their
    number of tests, which puts the slow modules (a few tests each) last. The order changes no result."""
    slow_in: dict[str, int] = {}
    for item in items:
        if item.get_closest_marker("slow") is not None:
            slow_in[item.nodeid.split("::")[0]] = slow_in.get(item.nodeid.split("::")[0], 0) + 1

    def key(item: pytest.Item) -> tuple[int, int]:
        module = item.nodeid.split("::")[0]
        first = LONGEST_MODULES.index(module) if module in LONGEST_MODULES else len(LONGEST_MODULES)
        return first, -slow_in.get(module, 0)

    items.sort(key=key)
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        params = getattr(getattr(item, "callspec", None), "params", {})
        if "chromium" in names:
            item.add_marker(pytest.mark.browser)
        if "postgres" in names or "postgresql" in params.values():
            item.add_marker(pytest.mark.postgres)


def require_tool(available: bool, reason: str) -> None:
    """Skip (on a developer's machine) or fail (under CI) the calling test when a tool is missing."""
    if available:
        return
    if IN_CI:
        pytest.fail(f"{reason}; under CI=true this is a failure, not a skip (the test command installs it)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def chromium() -> Iterator[Any]:
    """A headless Debian Chromium (the app's screenshot browser and flags) for the module's browser tests
    (skipped, or under CI failed, when missing). Module scope: playwright's sync API runs its own event loop,
    which must not outlive the module's tests."""
    from playwright.sync_api import sync_playwright

    from tools.screenshots import CHROMIUM, CHROMIUM_ARGS

    require_tool(CHROMIUM.is_file(), f"Debian's chromium is not installed at {CHROMIUM}")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


GREEN_ZONES = G.SHARED_DATA / "gbr" / "green_zones.geojson"
needs_green_zones = pytest.mark.skipif(not GREEN_ZONES.is_file(), reason=f"shared GBR data not found at {GREEN_ZONES}")


@pytest.fixture(scope="session")
def postgres():
    """A real PostgreSQL server for the session (skips with a reason when none can be had)."""
    import os

    from tools.local_postgres import ExternalPostgres, PostgresServer, find_bin_dir

    url = os.environ.get("TOURPREF_TEST_POSTGRES_URL")
    if url:
        server = ExternalPostgres(url)
    else:
        bin_dir = find_bin_dir()
        if bin_dir is None:
            require_tool(
                False, "PostgreSQL server binaries not found (scripts/test installs Debian's postgresql as root)"
            )
        server = PostgresServer(bin_dir).start()
    yield server
    server.stop()


@pytest.fixture
def registry():
    """The registries of query generators (with their estimators) and of GTOP solvers, as they are now,
    restored when the test ends: a test registers its own strategies inside, and no other test sees them."""
    from core import learning, planning

    tables = (learning.GENERATORS, learning.ESTIMATORS, learning.OPTIONS, learning.PREPARERS, planning.SOLVERS)
    saved = [dict(t) for t in tables]
    yield
    for table, before in zip(tables, saved, strict=True):
        table.clear()
        table.update(before)
