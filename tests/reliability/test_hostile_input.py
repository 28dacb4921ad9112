"""Hostile input at every endpoint, property-based with hypothesis, on SQLite and PostgreSQL.

Malformed JSON, wrong types, NaN and infinities, coordinates out of range, empty and huge collections, NUL
characters and lone surrogates, thrown at the REST API and at the page forms of one real uvicorn server per
backend. Every example must get a 4xx with a message, never a 5xx, and store nothing: the rows of all four
tables are counted in the database before and after each request.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from typing import Any
from urllib.parse import quote

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.config import MAX_REGIONS
from app.local_server import Server
from tests.app.conftest import ADMIN_TOKEN, small_upload

from .conftest import Backend, server_on

SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)

# -- strategies ------------------------------------------------------------------------------------------------
NASTY_TEXT = st.sampled_from(
    [
        "",
        " ",
        "\x00",
        "a\x00b",
        "\ud800",
        "x\udfffy",
        "<script>alert(1)</script>",
        "../../etc/passwd",
        "%00",
        "😀" * 50,
        "a" * 300,
        "NaN",
        "Infinity",
        "null",
        "{}",
        "[]",
        "\\",
        "'; DROP TABLE sessions; --",
    ]
)
TEXT = st.one_of(NASTY_TEXT, st.text(max_size=20))
NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0, 2**63, -(2**63) - 1]),
)
SCALARS = st.one_of(st.none(), st.booleans(), NUMBERS, TEXT)
JSON = st.recursive(
    SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(TEXT, inner, max_size=4), max_leaves=12
)
NOT_A_NUMBER = st.one_of(
    st.none(), st.booleans(), TEXT, st.lists(SCALARS, max_size=3), st.dictionaries(TEXT, SCALARS, max_size=2)
)
BAD_COORD = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf]),
    st.floats(min_value=180.0001, max_value=1e300),
    st.floats(max_value=-180.0001, min_value=-1e300),
    NOT_A_NUMBER,
)
BAD_LAT = st.one_of(
    st.floats(min_value=90.0001, max_value=1e300), st.floats(max_value=-90.0001, min_value=-1e300), BAD_COORD
)


def dumps(value: Any) -> bytes:
    """JSON as an attacker writes it: NaN/Infinity literals allowed, lone surrogates escaped."""
    return json.dumps(value, allow_nan=True).encode()


UPLOAD_DEFECTS = (
    "json",
    "bytes",
    "depot",
    "depot-lat",
    "coord",
    "lat",
    "type",
    "features",
    "empty",
    "geometry",
    "feature",
    "name",
    "seed",
    "many",
    "ring",
)
#: The upload form takes the depot, name and seed from its own fields, not from the file.
FILE_DEFECTS = tuple(d for d in UPLOAD_DEFECTS if d not in ("depot", "depot-lat", "name", "seed"))


def a_position(v: Any) -> bool:
    """Could ``v`` be a valid GeoJSON position (two or three finite numbers in range)?"""
    return (
        isinstance(v, list)
        and len(v) in (2, 3)
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    )


@st.composite
def bad_uploads(draw, defects: tuple[str, ...] = UPLOAD_DEFECTS) -> bytes:
    """A scenario upload with at least one thing wrong with it (never a valid one by accident)."""
    data = small_upload()
    feats = data["features"]
    kind = draw(st.sampled_from(defects))
    if kind == "json":  # any JSON that is not an object with a FeatureCollection
        value = draw(JSON.filter(lambda v: not (isinstance(v, dict) and v.get("type") == "FeatureCollection")))
        return dumps(value)
    if kind == "bytes":  # not JSON at all, or cut short
        raw = draw(st.one_of(st.binary(min_size=1, max_size=200), st.just(dumps(data)[: draw(st.integers(1, 200))])))
        try:
            json.loads(raw)
            return b"\xff" + raw  # it happened to parse: make sure it does not
        except (ValueError, UnicodeDecodeError):
            return raw
    if kind == "depot":
        data["depot"] = draw(
            st.one_of(
                NOT_A_NUMBER,
                st.lists(NUMBERS, max_size=1),
                st.lists(NUMBERS, min_size=3, max_size=5),
                st.tuples(BAD_COORD, st.floats(-89, 89)).map(list),
            )
        )
    elif kind == "depot-lat":
        data["depot"] = [146.0, draw(BAD_LAT)]
    elif kind == "coord":  # one vertex of one region replaced
        i = draw(st.integers(0, 2))
        ring = feats[i]["geometry"]["coordinates"][0]
        j = draw(st.integers(0, len(ring) - 2))
        ring[j] = [draw(BAD_COORD), ring[j][1]]
        if j == 0:
            ring[-1] = ring[0]
    elif kind == "lat":
        feats[3]["geometry"]["coordinates"] = [146.2, draw(BAD_LAT)]
    elif kind == "type":
        data["type"] = draw(
            st.one_of(
                TEXT.filter(lambda t: t != "FeatureCollection"),
                NOT_A_NUMBER.filter(lambda v: isinstance(v, (list, dict, bool)) or v is None),
            )
        )
    elif kind == "features":
        data["features"] = draw(st.one_of(st.just([]), SCALARS, st.dictionaries(TEXT, SCALARS, max_size=3)))
    elif kind == "empty":
        data["features"] = [
            {
                "type": "Feature",
                "properties": {},
                "geometry": {"type": "Polygon", "coordinates": draw(st.sampled_from([[], [[]], [[[]]]]))},
            }
        ]
    elif kind == "geometry":
        feats[draw(st.integers(0, 3))]["geometry"] = draw(
            st.one_of(
                SCALARS,
                st.just({}),
                st.fixed_dictionaries(
                    {
                        "type": st.sampled_from(
                            ["LineString", "Polygon", "Point", "MultiPolygon", "GeometryCollection", "Nope"]
                        ),
                        "coordinates": JSON.filter(
                            lambda v: (
                                not a_position(v)
                                and (not isinstance(v, list) or not v or not all(isinstance(x, list) for x in v))
                            )
                        ),
                    }
                ),
            )
        )
    elif kind == "feature":
        feats[draw(st.integers(0, 3))] = draw(st.one_of(SCALARS, st.lists(SCALARS, max_size=2)))
    elif kind == "name":
        data["name"] = draw(
            st.one_of(
                NASTY_TEXT.filter(lambda t: "\x00" in t or any(0xD800 <= ord(c) <= 0xDFFF for c in t) or len(t) > 200),
                NOT_A_NUMBER.filter(lambda v: not isinstance(v, str) and v is not None),
            )
        )
    elif kind == "seed":
        data["seed"] = draw(
            st.one_of(
                st.integers(max_value=-1),
                st.integers(min_value=2**31),
                st.floats(allow_nan=True).filter(lambda f: f != int(f) if math.isfinite(f) else True),
                TEXT,
                st.booleans(),
                st.lists(SCALARS, max_size=2),
            )
        )
    elif kind == "many":  # huge collections: more regions than allowed
        n = draw(st.integers(MAX_REGIONS + 1, MAX_REGIONS + 100))
        data["features"] = [feats[3]] * n
    elif kind == "ring":  # a region that is not a polygon (too few or collinear vertices)
        feats[0]["geometry"]["coordinates"] = [
            draw(st.sampled_from([[[146, -18], [146, -18]], [[146, -18], [146.1, -18], [146.2, -18], [146, -18]]]))
        ]
    return dumps(data)


def valid_session() -> dict[str, Any]:
    return {"scenario_id": "demo", "robots": 1, "questions": 2, "user_model": "deterministic", "seed": 1}


@st.composite
def bad_sessions(draw) -> Any:
    """A POST /sessions body with at least one field wrong."""
    body = valid_session()
    field = draw(
        st.sampled_from(
            [
                "robots",
                "questions",
                "seed",
                "user_model",
                "method",
                "solver",
                "budgets",
                "scenario_id",
                "label",
                "extra",
                "whole",
            ]
        )
    )
    if field == "whole":
        return draw(JSON.filter(lambda v: not isinstance(v, dict)))
    if field in ("robots", "questions"):
        body[field] = draw(
            st.one_of(
                st.integers(max_value=0),
                st.integers(min_value=101),
                NOT_A_NUMBER,
                st.floats(allow_nan=True, allow_infinity=True),
            )
        )
    elif field == "seed":
        body[field] = draw(
            st.one_of(
                st.integers(max_value=-1),
                st.integers(min_value=2**31),
                st.booleans(),
                TEXT,
                st.floats(allow_nan=True, allow_infinity=True),
            )
        )
    elif field == "user_model":
        body[field] = draw(
            st.one_of(
                TEXT.filter(lambda t: t not in ("deterministic", "noisy")),
                NOT_A_NUMBER.filter(lambda v: not isinstance(v, str)),
            )
        )
    elif field in ("method", "solver"):
        from core import learning, planning

        known = set(learning.GENERATORS) | set(planning.SOLVERS)
        body[field] = draw(
            st.one_of(TEXT.filter(lambda t: t not in known and t != ""), st.integers(), st.lists(SCALARS, max_size=2))
        )
    elif field == "budgets":
        bad_number = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e300]), NOT_A_NUMBER)
        body[field] = draw(
            st.one_of(
                st.lists(bad_number, min_size=1, max_size=3),  # a bad value
                st.lists(st.floats(1000, 1e6), min_size=2, max_size=5),  # more budgets than robots (1)
                st.just([1000.0] * 10_000),  # huge
                st.one_of(TEXT, st.dictionaries(TEXT, SCALARS, max_size=2), st.booleans(), NUMBERS),
            )
        )
    elif field == "scenario_id":
        body[field] = draw(
            st.one_of(
                TEXT.filter(lambda t: t not in ("demo", "gbr17")), NOT_A_NUMBER.filter(lambda v: not isinstance(v, str))
            )
        )
    elif field == "label":
        body[field] = draw(
            st.one_of(
                NASTY_TEXT.filter(lambda t: "\x00" in t or any(0xD800 <= ord(c) <= 0xDFFF for c in t) or len(t) > 200),
                st.integers(),
                st.lists(SCALARS, max_size=2),
                st.booleans(),
            )
        )
    else:
        body[draw(TEXT.filter(lambda t: t not in body))] = draw(SCALARS)
    return body


# -- fixtures --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hostile_server(
    module_backend: Backend, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[Server, Backend, dict]]:
    """One server per backend, with one session whose first question has been asked (for the answer routes)."""
    # Rate limits off: hypothesis sends far more uploads a minute than the default allows from one address,
    # and every one of them must reach the checks under test, not the limiter (tests/app/test_ratelimit.py).
    srv = server_on(
        module_backend, tmp_path_factory.mktemp("hostile"), TOURPREF_RATE_SESSIONS="off", TOURPREF_RATE_SCENARIOS="off"
    ).start()
    created = httpx.post(srv.url + "/api/v1/sessions", json=valid_session()).json()
    q = httpx.get(
        srv.url + f"/api/v1/sessions/{created['id']}/query", headers={"Authorization": f"Bearer {created['token']}"}
    ).json()
    created["query_id"] = q["query_id"]
    yield srv, module_backend, created
    srv.stop()


def refused(srv: Server, backend: Backend, method: str, path: str, **kw: Any) -> httpx.Response:
    """Send one hostile request; it must get a 4xx with a message and leave the database as it was."""
    before = backend.counts()
    r = httpx.request(method, srv.url + path, timeout=60, **kw)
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
    answered = httpx.get(
        srv.url + f"/api/v1/sessions/{created['id']}", headers={"Authorization": f"Bearer {created['token']}"}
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
        r = httpx.post(
            srv.url + f"/s/{sid}/answer",
            data={"query_id": clean(query_id), "choice": clean(choice)},
            cookies={"tourpref_session": created["token"]},
        )
        assert r.status_code in (303, 422), r.status_code
        assert backend.counts() == before
    refused(srv, backend, "POST", f"/s/{sid}/resume", data={"key": clean(key)})
    if clean(token).strip() != ADMIN_TOKEN:
        refused(srv, backend, "POST", "/admin/login", data={"token": clean(token)})
    refused(srv, backend, "GET", "/api/v1/admin/export", params={"format": clean(token)})
