"""app/ratelimit.py: creations per client address are limited, on the API and on the page forms.

One real server with small limits (3 sessions and 2 scenarios a minute); every test speaks from a loopback
address of its own (127.0.0.x: Linux routes all of 127/8 to the loopback interface), so the tests' counts
never mix and each one sees a fresh budget.
"""

from __future__ import annotations

import json
import re
import sqlite3
from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace

import httpx
import pytest
from starlette.requests import Request

from app.config import Settings, parse_rate
from app.ratelimit import RateLimited, RateLimiter, rate_limit
from tools.local_server import Server

from .conftest import small_upload

ADMIN = "limited-admin-token"
SESSION = {"scenario_id": "demo", "robots": 1, "questions": 2, "user_model": "deterministic", "seed": 3}
START_FORM = {
    "scenario_id": "demo",
    "robots": "1",
    "questions": "2",
    "user_model": "deterministic",
    "budget_km": "",
    "label": "reef walk 7",
}


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = Server(
        tmp_path_factory.mktemp("limited"),
        {"TOURPREF_RATE_SESSIONS": "3/minute", "TOURPREF_RATE_SCENARIOS": "2/minute", "TOURPREF_ADMIN_TOKEN": ADMIN},
    ).start()
    yield srv
    srv.stop()


def client_from(srv: Server, address: str, **kw) -> httpx.Client:
    """An HTTP client whose connections leave from ``address`` (what the server sees as request.client)."""
    return httpx.Client(base_url=srv.url, timeout=60, transport=httpx.HTTPTransport(local_address=address), **kw)


def rows(srv: Server, table: str) -> int:
    db = sqlite3.connect(srv.data_dir / "tourpref.sqlite3")
    try:
        return db.execute(f"select count(*) from {table}").fetchone()[0]
    finally:
        db.close()


def retry_after(r: httpx.Response) -> int:
    """The Retry-After header: whole seconds, at least 1, at most the window of a minute."""
    value = r.headers["retry-after"]
    assert value.isdigit() and 1 <= int(value) <= 60, value
    return int(value)


@pytest.mark.slow
def test_the_fourth_session_from_one_address_is_refused_and_creates_nothing(limited: Server) -> None:
    with client_from(limited, "127.0.0.2") as c:
        for _ in range(3):
            assert c.post("/api/v1/sessions", json=SESSION).status_code == 201
        before = rows(limited, "sessions")
        r = c.post("/api/v1/sessions", json=SESSION)
        assert r.status_code == 429 and r.headers["content-type"].startswith("application/json")
        wait = retry_after(r)
        assert r.json() == {
            "detail": f"too many new sessions from your address: at most 3 per minute are "
            f"accepted; try again in {wait} s",
            "errors": [],
        }
        # The start form shares the budget: the start page again, with the message and what was typed.
        page = c.post("/start", data=START_FORM)
        assert page.status_code == 429 and page.headers["content-type"].startswith("text/html")
        assert retry_after(page) >= 1  # the form's 429 says when to retry, like the API's
        assert "too many new sessions from your address: at most 3 per minute" in page.text
        assert 'value="reef walk 7"' in page.text and 'data-testid="error"' in page.text
        assert rows(limited, "sessions") == before
    with client_from(limited, "127.0.0.3") as other:  # another address has its own budget
        assert other.post("/api/v1/sessions", json=SESSION).status_code == 201
        assert other.post("/start", data=START_FORM).status_code == 303
    assert rows(limited, "sessions") == before + 2


def test_the_start_form_counts_like_the_api(limited: Server) -> None:
    with client_from(limited, "127.0.0.4") as c:
        for _ in range(3):
            r = c.post("/start", data=START_FORM)
            assert r.status_code == 303 and r.headers["location"].startswith("/s/")
        before = rows(limited, "sessions")
        assert c.post("/start", data=START_FORM).status_code == 429
        r = c.post("/api/v1/sessions", json=SESSION)
        assert r.status_code == 429 and "try again in" in r.json()["detail"]
        assert rows(limited, "sessions") == before


def test_joining_a_study_counts_as_starting_a_session(limited: Server) -> None:
    """The join link (API and page) shares the sessions budget: a study starts a session per person."""
    with client_from(limited, "127.0.0.21") as c:
        made = c.post(
            "/api/v1/studies",
            json={**{k: v for k, v in SESSION.items() if k != "seed"}, "label": "limited"},
            headers={"Authorization": f"Bearer {ADMIN}"},
        )
        assert made.status_code == 201, made.text  # creating a study (admin) is not limited
        study_id = made.json()["id"]
        assert c.post("/api/v1/sessions", json=SESSION).status_code == 201
        assert c.post(f"/api/v1/studies/{study_id}/sessions", json={}).status_code == 201
        assert c.post(f"/join/{study_id}", data={"label": "x"}).status_code == 303
        before = rows(limited, "sessions")
        r = c.post(f"/api/v1/studies/{study_id}/sessions", json={})
        assert r.status_code == 429 and "too many new sessions" in r.json()["detail"]
        assert retry_after(r) >= 1  # the API says when to retry too
        page = c.post(f"/join/{study_id}", data={"label": "x"})
        assert page.status_code == 429 and retry_after(page) >= 1 and "too many new sessions" in page.text
        assert rows(limited, "sessions") == before


def test_refused_attempts_count_too(limited: Server) -> None:
    """Every attempt counts (a bad one costs the server its checks as well); the limit then refuses first."""
    with client_from(limited, "127.0.0.5") as c:
        for _ in range(3):
            assert c.post("/api/v1/sessions", json={**SESSION, "robots": 1000}).status_code == 422
        assert c.post("/api/v1/sessions", json=SESSION).status_code == 429
        assert c.post("/api/v1/sessions", json={"not": "a session"}).status_code == 429


def test_scenario_uploads_are_limited_on_the_api_and_the_upload_form(limited: Server) -> None:
    with client_from(limited, "127.0.0.6") as c:
        for i in range(2):
            assert c.post("/api/v1/scenarios", json=small_upload(name=f"Lagoon {i}")).status_code == 201
        before = rows(limited, "scenarios")
        r = c.post("/api/v1/scenarios", json=small_upload(name="One too many"))
        assert r.status_code == 429
        assert r.json()["detail"] == (
            f"too many new scenarios from your address: at most 2 per minute are accepted; "
            f"try again in {retry_after(r)} s"
        )
        body = json.dumps(small_upload(name="Form upload")).encode()
        page = c.post(
            "/upload",
            data={"depot_lon": "146.0", "depot_lat": "-18.0", "name": "Form upload"},
            files={"file": ("reef.geojson", body, "application/geo+json")},
        )
        assert page.status_code == 429 and page.headers["content-type"].startswith("text/html")
        assert retry_after(page) >= 1  # the form's 429 says when to retry, like the API's
        assert 'data-testid="upload-error"' in page.text and "at most 2 per minute" in page.text
        assert rows(limited, "scenarios") == before
        # Sessions have a budget of their own.
        assert c.post("/api/v1/sessions", json=SESSION).status_code == 201
    with client_from(limited, "127.0.0.7") as other:
        assert other.post("/api/v1/scenarios", json=small_upload(name="Elsewhere")).status_code == 201
    assert rows(limited, "scenarios") == before + 1


def test_reading_is_never_limited(limited: Server) -> None:
    with client_from(limited, "127.0.0.8") as c:
        created = [c.post("/api/v1/sessions", json=SESSION).json() for _ in range(3)]
        assert c.post("/api/v1/sessions", json=SESSION).status_code == 429
        sid, token = created[0]["id"], created[0]["token"]
        auth = {"Authorization": f"Bearer {token}"}
        for _ in range(5):  # each more often than either limit allows creations
            for path, headers in (
                ("/api/v1/scenarios", {}),
                ("/api/v1/scenarios/demo", {}),
                ("/", {}),
                (f"/api/v1/sessions/{sid}", auth),
                (f"/api/v1/sessions/{sid}/query", auth),
                (f"/api/v1/sessions/{sid}/result", auth),
                ("/openapi.json", {}),
            ):
                r = c.get(path, headers=headers)
                assert r.status_code == 200, (path, r.status_code, r.text[:200])
        # Answering an existing session is not creating one.
        q = c.get(f"/api/v1/sessions/{sid}/query", headers=auth).json()
        r = c.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "A"}, headers=auth)
        assert r.status_code == 201


def test_the_address_is_the_one_uvicorn_decides(limited: Server) -> None:
    """uvicorn takes X-Forwarded-For from a trusted proxy only (127.0.0.1 by default): a proxy on this host
    passes each client's own budget through; anyone else cannot pick an address to dodge the limit."""
    with client_from(limited, "127.0.0.1") as proxy:
        for client in ("203.0.113.7", "203.0.113.8"):
            codes = [
                proxy.post("/api/v1/sessions", json=SESSION, headers={"X-Forwarded-For": client}).status_code
                for _ in range(4)
            ]
            assert codes == [201, 201, 201, 429], client
    with client_from(limited, "127.0.0.9") as c:
        codes = [
            c.post("/api/v1/sessions", json=SESSION, headers={"X-Forwarded-For": f"198.51.100.{i}"}).status_code
            for i in range(4)
        ]
        assert codes == [201, 201, 201, 429]  # the header of an untrusted client is ignored


def test_openapi_documents_429_with_retry_after_on_the_limited_routes(limited: Server) -> None:
    spec = httpx.get(limited.url + "/openapi.json").json()
    limited_routes = ("/api/v1/sessions", "/api/v1/scenarios", "/api/v1/studies/{study_id}/sessions")
    for path in limited_routes:
        answer = spec["paths"][path]["post"]["responses"]["429"]
        assert answer["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/Error"}
        assert answer["headers"]["Retry-After"]["schema"] == {"type": "integer", "minimum": 1}
        assert "429" not in spec["paths"][path].get("get", {}).get("responses", {})
    others = [
        op for p, ops in spec["paths"].items() for m, op in ops.items() if not (p in limited_routes and m == "post")
    ]
    assert len(others) >= 10 and all("429" not in op["responses"] for op in others)


# -- the limiter and its settings, in this process --------------------------------------------------------------
def refusals(attempt: Callable[[], object], hits: int) -> int:
    """How many of ``hits`` calls of ``attempt`` are refused with :class:`RateLimited`."""
    count = 0
    for _ in range(hits):
        try:
            attempt()
        except RateLimited:
            count += 1
    return count


def refused(limiter: RateLimiter, kind: str, rate, address: str, hits: int) -> int:
    """How many of ``hits`` attempts of ``kind`` from ``address`` the limiter refuses."""
    return refusals(lambda: limiter.hit(kind, rate, address), hits)


def test_the_defaults_let_a_workshop_behind_one_address_start_twice_over() -> None:
    """50 people behind one NAT address starting within a minute (and again: a second tab, a retry) pass,
    as do the load benchmark's 50 users starting at once; a script in a loop is stopped at 120."""
    settings = Settings(data_dir=Path("/srv/tourpref"))
    limiter = RateLimiter()
    assert refused(limiter, "sessions", settings.rate_sessions, "192.0.2.1", 120) == 0
    with pytest.raises(RateLimited) as exc:
        limiter.hit("sessions", settings.rate_sessions, "192.0.2.1")
    assert exc.value.status == 429 and 1 <= exc.value.retry_after <= 60
    assert exc.value.headers == {"Retry-After": str(exc.value.retry_after)}
    assert refused(limiter, "scenarios", settings.rate_scenarios, "192.0.2.1", 60) == 0  # one upload each
    with pytest.raises(RateLimited):
        limiter.hit("scenarios", settings.rate_scenarios, "192.0.2.1")


def test_off_means_no_limit_and_rates_are_per_kind() -> None:
    limiter = RateLimiter()
    assert parse_rate("off") is None
    assert refused(limiter, "sessions", parse_rate("off"), "192.0.2.2", 1000) == 0
    two = parse_rate("2 per 5 minutes")
    # The 1000 unlimited hits were not counted: the first two under a real limit still pass.
    assert refused(limiter, "sessions", two, "192.0.2.2", 2) == 0
    assert refused(limiter, "scenarios", two, "192.0.2.2", 1) == 0  # another kind, another count
    with pytest.raises(RateLimited, match=r"at most 2 per 5 minutes are accepted; try again in \d+ s") as exc:
        limiter.hit("sessions", two, "192.0.2.2")
    assert 1 <= exc.value.retry_after <= 300


def test_a_limit_needs_its_setting() -> None:
    """The dependency is made for any kind with a ``rate_<kind>`` setting and counts the request's address
    against it; a kind without a setting is an error when the route module is imported, not a limit that
    silently never applies."""
    state = SimpleNamespace(
        rate_limiter=RateLimiter(),
        settings=Settings(data_dir=Path("/srv/tourpref"), rate_sessions=parse_rate("2/minute")),
    )

    def request(host: str) -> Request:
        return Request({"type": "http", "app": SimpleNamespace(state=state), "client": (host, 4000), "headers": []})

    check = rate_limit("sessions")
    assert refusals(lambda: check(request("192.0.2.3")), 2) == 0
    with pytest.raises(RateLimited, match="at most 2 per minute are accepted"):
        check(request("192.0.2.3"))
    assert refusals(lambda: check(request("192.0.2.4")), 1) == 0  # the count is per address
    with pytest.raises(ValueError, match=re.escape("TOURPREF_RATE_STUDIES")):
        rate_limit("studies")
