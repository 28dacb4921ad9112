"""Hostile input at every endpoint, property-based with hypothesis, on SQLite and PostgreSQL.

Malformed JSON, wrong types, NaN and infinities, coordinates out of range, empty and huge collections, NUL
characters and lone surrogates, thrown at the REST API and at the page forms of one app per
backend. Every example must get a 4xx with a message, never a 5xx, and store nothing: the rows of all four
tables are counted in the database before and after each request. The app runs in the test's process
(``tests.inprocess``, TestClient): what is at stake is the app's validation, not a server's.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any
from urllib.parse import quote

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.app.conftest import ADMIN_TOKEN
from tests.inprocess import InProcessServer

from .conftest import Backend, app_on
from .hostile import FILE_DEFECTS, JSON, NOT_A_NUMBER, NUMBERS, TEXT, bad_sessions, bad_uploads, dumps, valid_session

SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)


# -- fixtures --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hostile_server(
    module_backend: Backend, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[InProcessServer, Backend, dict]]:
    """One server per backend, with one session whose first question has been asked (for the answer routes)."""
    # Rate limits off: hypothesis sends far more uploads a minute than the default allows from one address,
    # and every one of them must reach the checks under test, not the limiter (tests/app/test_ratelimit.py).
    srv = app_on(
        module_backend, tmp_path_factory.mktemp("hostile"), TOURPREF_RATE_SESSIONS="off", TOURPREF_RATE_SCENARIOS="off"
    ).start()
    created = srv.post("/api/v1/sessions", json=valid_session()).json()
    q = srv.get(
        f"/api/v1/sessions/{created['id']}/query", headers={"Authorization": f"Bearer {created['token']}"}
    ).json()
    created["query_id"] = q["query_id"]
    yield srv, module_backend, created
    srv.stop()


def refused(srv: InProcessServer, backend: Backend, method: str, path: str, **kw: Any) -> httpx.Response:
    """Send one hostile request; it must get a 4xx with a message and leave the database as it was."""
    before = backend.counts()
    r = srv.request(method, path, **kw)
    assert 400 <= r.status_code < 500, (method, path, r.status_code, r.text[:500])
    if r.headers.get("content-type", "").startswith("application/json"):
        detail = r.json()["detail"]
        assert detail and (isinstance(detail, str) or all(d.get("msg") for d in detail))
    else:
        assert r.text.strip()
    assert backend.counts() == before, (method, path, r.status_code)
    return r


JSON_HEADERS = {"Content-Type": "application/json"}


# -- the API ---------------------------------------------------------------------------------------------------
@SETTINGS
@given(body=bad_uploads())
def test_bad_scenario_uploads(hostile_server, body: bytes) -> None:
    srv, backend, _ = hostile_server
    refused(srv, backend, "POST", "/api/v1/scenarios", content=body, headers=JSON_HEADERS)


@SETTINGS
@given(body=bad_sessions())
def test_bad_session_bodies(hostile_server, body: Any) -> None:
    srv, backend, _ = hostile_server
    refused(srv, backend, "POST", "/api/v1/sessions", content=dumps(body), headers=JSON_HEADERS)


@SETTINGS
@given(
    body=st.one_of(
        JSON,
        st.fixed_dictionaries({"query_id": st.one_of(TEXT, NOT_A_NUMBER), "choice": st.one_of(TEXT, NOT_A_NUMBER)}),
        st.fixed_dictionaries(
            {
                "query_id": st.just("current"),
                "choice": st.one_of(TEXT.filter(lambda t: t not in "AB" or t == ""), NOT_A_NUMBER),
            }
        ),
        st.binary(max_size=50).map(lambda b: {"raw": b.hex()}),
    )
)
def test_bad_answers(hostile_server, body: Any) -> None:
    srv, backend, created = hostile_server
    if isinstance(body, dict) and body.get("query_id") == "current":
        body = {**body, "query_id": created["query_id"]}  # the right question, a wrong choice
    refused(
        srv,
        backend,
        "POST",
        f"/api/v1/sessions/{created['id']}/answers",
        content=dumps(body),
        headers={**JSON_HEADERS, "Authorization": f"Bearer {created['token']}"},
    )
    answered = srv.get(
        f"/api/v1/sessions/{created['id']}", headers={"Authorization": f"Bearer {created['token']}"}
    ).json()["answered"]
    assert answered == 0


ID = st.one_of(
    TEXT.filter(lambda t: t not in ("demo", "gbr17")),
    st.text(alphabet="0123456789abcdef", min_size=16, max_size=16),
    st.just("x" * 5000),
).map(lambda t: quote(t.encode("utf-8", "surrogatepass"), safe="") or "%20")
TOKEN = st.one_of(st.none(), st.text(alphabet=st.characters(min_codepoint=33, max_codepoint=126), max_size=60))


@SETTINGS
@given(
    sid=ID,
    token=TOKEN,
    route=st.sampled_from(
        [
            ("GET", "/api/v1/sessions/{}"),
            ("GET", "/api/v1/sessions/{}/query"),
            ("GET", "/api/v1/sessions/{}/result"),
            ("POST", "/api/v1/sessions/{}/undo"),
            ("POST", "/api/v1/sessions/{}/answers"),
            ("GET", "/api/v1/scenarios/{}"),
            ("GET", "/s/{}"),
            ("GET", "/s/{}/result"),
            ("POST", "/s/{}/undo"),
            ("GET", "/s/{}/download/weights.json"),
            ("GET", "/s/{}/download/{}"),
        ]
    ),
)
def test_unknown_ids_and_tokens(hostile_server, sid: str, token: str | None, route: tuple[str, str]) -> None:
    srv, backend, created = hostile_server
    method, path = route
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    cookies = {"tourpref_session": token} if token else {}
    body = {"query_id": created["query_id"], "choice": "A"} if path.endswith("answers") else None
    r = refused(srv, backend, method, path.format(sid, sid), headers=headers, cookies=cookies, json=body)
    assert r.status_code in (401, 404, 422), r.status_code


# -- the pages ---------------------------------------------------------------------------------------------------
def browser_text(s: str) -> str:
    """What a browser can send in a form: UTF-8, so no lone surrogates."""
    return s.encode("utf-8", "replace").decode("utf-8")


FORM_VALUE = st.one_of(TEXT, NUMBERS.map(str), st.just("")).map(browser_text)


@SETTINGS
@given(
    form=st.fixed_dictionaries(
        {},
        optional={
            "scenario_id": st.one_of(
                TEXT.map(browser_text).filter(lambda t: t.strip() not in ("demo", "gbr17")), st.just("demo")
            ),
            "robots": FORM_VALUE,
            "questions": FORM_VALUE,
            "budget_km": FORM_VALUE,
            "user_model": FORM_VALUE,
            "method": FORM_VALUE,
            "solver": FORM_VALUE,
            "label": FORM_VALUE,
        },
    ),
    broken=st.sampled_from(
        ["scenario_id", "robots", "questions", "budget_km", "user_model", "method", "solver", "label"]
    ),
)
def test_bad_start_forms(hostile_server, form: dict[str, str], broken: str) -> None:
    srv, backend, _ = hostile_server
    bad = {
        "scenario_id": "no-such-scenario",
        "robots": "0",
        "questions": "1e9",
        "budget_km": "nan",
        "user_model": "psychic",
        "method": "oracle",
        "solver": "magic",
        "label": "x" * 201,
    }
    form = {**form, broken: bad[broken]}  # at least one field is certainly wrong
    refused(srv, backend, "POST", "/start", data=form)


@SETTINGS
@given(
    body=bad_uploads(FILE_DEFECTS),
    lon=st.one_of(st.just("146"), FORM_VALUE),
    lat=st.one_of(st.just("-18"), FORM_VALUE),
    name=st.one_of(st.just(""), TEXT),
    filename=st.sampled_from(["regions.geojson", "../../x.geojson", "<script>.json", "a b.json", "/etc/passwd"]),
)
def test_bad_upload_forms(hostile_server, body: bytes, lon: str, lat: str, name: str, filename: str) -> None:
    srv, backend, _ = hostile_server
    data = {"depot_lon": lon, "depot_lat": lat, "name": name}
    files = {"file": (filename, body)}
    refused(
        srv,
        backend,
        "POST",
        "/upload",
        data={k: v.encode("utf-8", "replace").decode("utf-8") for k, v in data.items()},
        files=files,
    )


@SETTINGS
@given(
    query_id=st.one_of(TEXT, st.just("current")),
    choice=st.one_of(FORM_VALUE, st.sampled_from(["A", "B"])),
    key=st.one_of(TEXT, st.just("")),
    token=TEXT,
)
def test_bad_page_forms(hostile_server, query_id: str, choice: str, key: str, token: str) -> None:
    srv, backend, created = hostile_server
    sid = created["id"]
    clean = lambda s: s.encode("utf-8", "replace").decode("utf-8")  # noqa: E731 (what a browser can send)
    if query_id == "current":
        choice = choice if choice not in ("A", "B") else "C"  # the right question, a wrong choice
        query_id = created["query_id"]
    r = (
        refused(
            srv,
            backend,
            "POST",
            f"/s/{sid}/answer",
            data={"query_id": clean(query_id), "choice": clean(choice)},
            cookies={"tourpref_session": created["token"]},
        )
        if query_id == created["query_id"]
        else None
    )
    if r is None:  # a wrong question id gets the stale notice (a redirect, nothing recorded)
        before = backend.counts()
        r = srv.post(
            f"/s/{sid}/answer",
            data={"query_id": clean(query_id), "choice": clean(choice)},
            cookies={"tourpref_session": created["token"]},
        )
        assert r.status_code in (303, 422), r.status_code
        assert backend.counts() == before
    refused(srv, backend, "POST", f"/s/{sid}/resume", data={"key": clean(key)})
    if clean(token).strip() != ADMIN_TOKEN:
        refused(srv, backend, "POST", "/admin/login", data={"token": clean(token)})
    refused(srv, backend, "GET", "/api/v1/admin/export", params={"format": clean(token)})
