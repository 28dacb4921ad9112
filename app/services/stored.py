"""The catalog on the database: what a scenario row keeps in columns of its own is read when the scenario is
first built in this process, and what a first build makes (a built-in's routes by water, its clipped land) is
stored for every other worker and restart.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from .. import land
from ..catalog import Catalog
from ..db import transaction
from ..models import ScenarioRow


def stored_geojson(factory: sessionmaker[Session], scenario_id: str) -> Any:
    """An upload's GeoJSON as stored (the column is deferred: rows arrive without it)."""
    with factory() as db:
        return db.scalar(select(ScenarioRow.geojson).where(ScenarioRow.id == scenario_id))


def stored_catalog(factory: sessionmaker[Session]) -> Catalog:
    """A catalog that reads what the scenario rows behind ``factory`` hold apart (an upload's GeoJSON, the land,
    the placement and routes by water) and stores what it builds first (a built-in's routes and land)."""

    def load_water(row: ScenarioRow) -> bytes | None:
        with factory() as db:
            return db.scalar(select(ScenarioRow.water).where(ScenarioRow.id == row.id))

    def keep_water(row: ScenarioRow, record: bytes) -> None:
        """Store the placement and routes of a scenario first built here (a built-in stored before they were)."""
        with transaction(factory) as db:
            db.execute(
                update(ScenarioRow).where(ScenarioRow.id == row.id, ScenarioRow.water.is_(None)).values(water=record)
            )

    def load_land(row: ScenarioRow) -> dict[str, Any]:
        """The land stored with ``row``; a built-in, or a row stored before land was kept, gets it now (clipped
        once, then stored)."""
        with factory() as db:
            stored = db.scalar(select(ScenarioRow.land).where(ScenarioRow.id == row.id))
        if stored is None:
            stored = land.land_of(catalog.base(row))
            with transaction(factory) as db:
                db.execute(update(ScenarioRow).where(ScenarioRow.id == row.id).values(land=stored))
        return stored

    catalog = Catalog(
        load_geojson=lambda scenario_id: stored_geojson(factory, scenario_id),
        load_land=load_land,
        load_water=load_water,
        keep_water=keep_water,
    )
    return catalog
