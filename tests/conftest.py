"""Shared test fixtures. Tests that need ../shared/data skip with a reason when it is absent."""

from __future__ import annotations

import pytest

from core import scenario as S

needs_gbr = pytest.mark.skipif(not S.GBR_17.is_file(), reason=f"shared GBR data not found at {S.GBR_17}")
GREEN_ZONES = S.SHARED_DATA / "gbr" / "green_zones.geojson"
needs_green_zones = pytest.mark.skipif(not GREEN_ZONES.is_file(), reason=f"shared GBR data not found at {GREEN_ZONES}")
