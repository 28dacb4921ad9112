"""Shared test fixtures. Tests that need ../shared/data skip with a reason when it is absent."""

from __future__ import annotations

import pytest

from core import scenario as S

needs_gbr = pytest.mark.skipif(not S.GBR_17.is_file(), reason=f"shared GBR data not found at {S.GBR_17}")
GREEN_ZONES = S.SHARED_DATA / "gbr" / "green_zones.geojson"
needs_green_zones = pytest.mark.skipif(not GREEN_ZONES.is_file(), reason=f"shared GBR data not found at {GREEN_ZONES}")


@pytest.fixture(scope="session")
def postgres():
    """A real PostgreSQL server for the session (skips with a reason when none can be had)."""
    import os

    from .postgres import ExternalPostgres, PostgresServer, find_bin_dir

    url = os.environ.get("TOURPREF_TEST_POSTGRES_URL")
    if url:
        server = ExternalPostgres(url)
    else:
        bin_dir = find_bin_dir()
        if bin_dir is None:
            pytest.skip("PostgreSQL server binaries not found (scripts/test installs Debian's postgresql as root)")
        server = PostgresServer(bin_dir).start()
    yield server
    server.stop()
