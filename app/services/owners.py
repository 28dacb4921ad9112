"""Who sees which scenario: the rule the scenario list, a scenario's fetch and a session's start all apply.

A built-in is listed for everyone, and so is an upload the admin published (and every row stored before
uploads had owners: migration 0007 published them). Any other upload or drawing is its owner's, the browser or
API client whose owner token (:mod:`.tokens`) it was stored under, and the studies' that use it: a study's
participants start sessions on it without the token. To anyone else it does not exist (404, as an unknown id).
The admin sees every one.
"""

from __future__ import annotations

from sqlalchemy import ColumnElement, false, or_, true

from ..models import ScenarioRow
from .types import Access


def visible(row: ScenarioRow, access: Access) -> bool:
    """Whether a caller with ``access`` may list, fetch and start sessions on ``row``."""
    if access.everything or row.kind == "builtin" or row.published:
        return True
    return access.owner_hash is not None and row.owner_hash == access.owner_hash


def visible_clause(access: Access) -> ColumnElement[bool]:
    """:func:`visible` as a WHERE clause (the scenario list reads only the rows it shows)."""
    if access.everything:
        return true()
    own = ScenarioRow.owner_hash == access.owner_hash if access.owner_hash is not None else false()
    return or_(ScenarioRow.kind == "builtin", ScenarioRow.published.is_(True), own)
