"""Bearer tokens stored as hashes: a session's token and a scenario owner's token.

A token is a random secret handed out once (the API's answer, a browser's HttpOnly cookie); the database keeps
only its SHA-256, so a copy of the database opens nothing. Both kinds are made and hashed here.

An owner token says which uploads and drawings are the caller's own (:mod:`.scenarios`): one per browser (the
``tourpref_owner`` cookie) or per API client (``X-TourPref-Owner``), reused for each of its later uploads.
"""

from __future__ import annotations

import hashlib
import re
import secrets

from .types import Access

#: The owner token's header on the API (the cookie is accepted too).
OWNER_HEADER = "X-TourPref-Owner"
#: The browser's owner cookie: HttpOnly, SameSite=Lax, a year long, set by the first upload or drawing.
OWNER_COOKIE = "tourpref_owner"
OWNER_COOKIE_MAX_AGE_S = 60 * 60 * 24 * 365

#: What :func:`new_owner_token` makes (``secrets.token_urlsafe(32)``: 43 characters of the URL-safe alphabet).
_OWNER_TOKEN = re.compile(r"[A-Za-z0-9_-]{43}")


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


def new_owner_token() -> str:
    return secrets.token_urlsafe(32)


def owner_token(presented: str | None) -> str:
    """The owner token a new upload is stored under: the one the caller presented when it has the form of one
    this server hands out (so a browser's uploads share its cookie), else a new one."""
    if presented is not None and _OWNER_TOKEN.fullmatch(presented.strip()):
        return presented.strip()
    return new_owner_token()


def access_of(token: str | None, *, admin: bool = False) -> Access:
    """What a caller presenting owner ``token`` (None, or any text: an unknown or malformed token simply owns
    nothing) may see; the admin sees everything."""
    token = (token or "").strip()
    return Access(owner_hash=hash_token(token) if token else None, everything=admin)
