"""Security: session tokens, admin token, escaping in a real browser, no file-system paths.

Over one real server per database (``tourpref serve`` with its access log on, SQLite and PostgreSQL), shared
by the module's server tests, the last of which reads the log the others wrote as well; except the in-process
checks of how tokens are made and compared (they watch the real ``secrets`` and ``hmac`` functions being
called, on a real SQLite file) and of which token reads which session (the app's logic).
"""

from __future__ import annotations

import hmac
import re
import secrets
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import quote

import httpx
import pytest

from app.config import ROOT, Settings
from app.main import create_app
from tests.app.conftest import ADMIN_TOKEN, small_upload
from tests.inprocess import InProcessServer
from tools.local_server import Server

from .conftest import Backend

HOSTILE_ID = '<img src=x onerror="window.__pwned=4">'  # no slash: it must still match /s/{id}
HOSTILE = '<script>window.__pwned=1</script><img src=x onerror="window.__pwned=2">${window.__pwned=3}`'


@pytest.fixture(scope="module")
def served(module_backend: Backend, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """``tourpref serve`` on the module's database (access log on, admin token set), for the server tests."""
    srv = Server(
        tmp_path_factory.mktemp("serve"),
        {"TOURPREF_DATABASE_URL": module_backend.url, "TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN},
        command="serve",
    ).start(timeout=300)
    yield srv
    srv.stop()


def new_session(srv: Server | InProcessServer, owner: str | None = None, **body) -> dict:
    body = {"scenario_id": "demo", "robots": 1, "questions": 3, "user_model": "deterministic", "seed": 1, **body}
    r = srv.client().post("/api/v1/sessions", json=body, headers={"X-TourPref-Owner": owner} if owner else None)
    assert r.status_code == 201, r.text
    return r.json()


def test_tokens_come_from_secrets_and_are_compared_in_constant_time(tmp_path: Path, monkeypatch) -> None:
    """Watch the real functions: every token is ``secrets.token_urlsafe`` output (192 bits), only its hash is
    stored, and every check (right token, wrong token, unknown id) goes through ``hmac.compare_digest``."""
    import app.services.sessions as sessions
    from app.errors import NotFound, Unauthorized

    made: list[str] = []
    compared: list[tuple[str, str]] = []
    real_token, real_compare = secrets.token_urlsafe, hmac.compare_digest

    def token_urlsafe(n: int | None = None) -> str:
        t = real_token(n)
        made.append(t)
        return t

    def compare_digest(a, b) -> bool:  # noqa: ANN001
        compared.append((a, b))
        return real_compare(a, b)

    monkeypatch.setattr(sessions.secrets, "token_urlsafe", token_urlsafe)
    monkeypatch.setattr(sessions.hmac, "compare_digest", compare_digest)
    # No prefetch process: tokens are made and checked in the request's process.
    settings = Settings.from_env(
        {"TOURPREF_DATA_DIR": str(tmp_path), "TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN, "TOURPREF_PREFETCH": "0"}
    )
    app = create_app(settings)
    svc = app.state.services
    try:
        a, token_a = svc.sessions.create_session("demo", robots=1, questions=2, user_model="noisy", seed=1)
        b, token_b = svc.sessions.create_session("demo", robots=1, questions=2, user_model="noisy", seed=1)
        assert made[-2:] == [token_a, token_b] and token_a != token_b
        assert len(token_a) >= 32  # 24 random bytes, URL-safe base64
        raw = (tmp_path / "tourpref.sqlite3").read_bytes() + b"".join(p.read_bytes() for p in tmp_path.glob("*-wal"))
        assert token_a.encode() not in raw and sessions.hash_token(token_a).encode() in raw

        compared.clear()
        assert svc.sessions.authenticate(a.id, token_a).id == a.id
        for sid, tok in ((a.id, token_b), ("0" * 16, token_a), (a.id, token_a[:-1])):
            with pytest.raises(NotFound) as exc:
                svc.sessions.authenticate(sid, tok)
            assert exc.value.message == sessions.NOT_FOUND  # the same answer for a missing id and a wrong token
        assert len(compared) == 4  # once per check, including the unknown id (against a dummy hash)
        assert all(len(x) == len(y) == 64 for x, y in compared)
        compared.clear()
        with pytest.raises(Unauthorized):
            svc.admin.check_admin("not the admin token")
        svc.admin.check_admin(ADMIN_TOKEN)
        assert len(compared) == 2
    finally:
        svc.prefetch.close()  # no lifespan runs here to close the service
        app.state.engine.dispose()


def test_one_sessions_token_cannot_read_answer_or_export_another(backend: Backend, make_app) -> None:
    """In process: which token reads which session is the app's logic, not the server's."""
    srv = make_app(backend)
    a, b = new_session(srv), new_session(srv)
    as_a, as_b = srv.client(a["token"]), srv.client(b["token"])
    qb = as_b.get(f"/api/v1/sessions/{b['id']}/query").json()
    before = backend.counts()
    missing = "0123456789abcdef"
    api = [
        ("GET", "/api/v1/sessions/{}", None),
        ("GET", "/api/v1/sessions/{}/query", None),
        ("GET", "/api/v1/sessions/{}/result", None),
        ("POST", "/api/v1/sessions/{}/undo", None),
        ("POST", "/api/v1/sessions/{}/answers", {"query_id": qb["query_id"], "choice": "A"}),
    ]
    for method, path, body in api:
        wrong = as_a.request(method, path.format(b["id"]), json=body)
        absent = as_a.request(method, path.format(missing), json=body)
        assert wrong.status_code == absent.status_code == 404
        assert wrong.json() == absent.json()  # ids cannot be probed
        # Without any token: 401 for both, with the same body.
        bare, bare_absent = (srv.request(method, path.format(x), json=body) for x in (b["id"], missing))
        assert bare.status_code == bare_absent.status_code == 401 and bare.json() == bare_absent.json()
    # The pages, with A's cookie on B's URLs: the same page as for an id that does not exist.
    cookie_a = {"tourpref_session": a["token"]}
    pages = [
        ("GET", "/s/{}", None),
        ("GET", "/s/{}/result", None),
        ("POST", "/s/{}/undo", None),
        ("POST", "/s/{}/answer", {"query_id": qb["query_id"], "choice": "A"}),
        ("GET", "/s/{}/download/weights.json", None),
        ("GET", "/s/{}/download/tours.gpx", None),
    ]
    for method, path, form in pages:  # a browser with A's cookie
        wrong = srv.request(method, path.format(b["id"]), data=form, cookies=cookie_a)
        absent = srv.request(method, path.format(missing), data=form, cookies=cookie_a)
        assert wrong.status_code == absent.status_code == 404
        assert wrong.text.replace(b["id"], "ID") == absent.text.replace(missing, "ID")
        assert b["token"] not in wrong.text
        bare, bare_absent = (srv.request(method, path.format(x), data=form) for x in (b["id"], missing))
        assert bare.status_code == bare_absent.status_code == 401
        assert bare.text.replace(b["id"], "ID") == bare_absent.text.replace(missing, "ID")
    # A session token is not an admin token.
    assert as_a.get("/api/v1/admin/export").status_code == 401
    assert as_a.get("/api/v1/admin/export?format=csv").status_code == 401
    assert backend.counts() == before  # nothing answered, undone or even asked on B's behalf
    assert as_b.get(f"/api/v1/sessions/{b['id']}/query").json()["query_id"] == qb["query_id"]


@pytest.mark.slow
def test_no_path_from_user_input_reaches_the_file_system(served: Server) -> None:
    srv = served
    secret_text = (ROOT / "app" / "config.py").read_text().splitlines()[0]
    before = sorted(p.name for p in srv.data_dir.iterdir())
    for path in (
        "/static/..%2F..%2Fapp%2Fconfig.py",
        "/static/../app/config.py",
        "/vendor/leaflet/..%2F..%2F..%2Fetc%2Fpasswd",
        "/s/x/download/..%2F..%2Fapp%2Fconfig.py",
        "/s/..%2F..%2Fapp/result",
        "/admin/export.%2E%2E%2Fconfig",
        "/api/v1/scenarios/..%2F..%2Fapp%2Fconfig.py",
        "/static/%2e%2e/%2e%2e/app/config.py",
    ):
        r = httpx.get(srv.url + path)
        assert r.status_code in (401, 404), (path, r.status_code)
        assert secret_text not in r.text and "root:x:0:0" not in r.text
    evil = "../../../evil-" + secrets.token_hex(4)
    r = httpx.post(srv.url + "/api/v1/scenarios", json={**small_upload(name=evil), "name": evil})
    assert r.status_code == 201 and r.json()["name"] == evil  # a name is only text
    r = httpx.post(
        srv.url + "/upload",
        files={"file": (evil + ".geojson", b'{"type": "FeatureCollection", "features": []}')},
        data={"depot_lon": "146", "depot_lat": "-18", "name": ""},
    )
    assert r.status_code == 422
    assert sorted(p.name for p in srv.data_dir.iterdir()) == before
    for base in (srv.data_dir, ROOT, Path.cwd()):
        for suffix in ("", ".geojson"):
            assert not (base / (evil + suffix)).resolve().exists()


@pytest.mark.slow
def test_hostile_names_render_as_text_in_the_browser(served: Server, chromium) -> None:
    """Region, scenario and session texts (and a hostile session id in the URL) on the question, result,
    resume and admin pages: shown literally, never run (complements tests/app/test_browser.py)."""
    srv = served
    up = httpx.post(srv.url + "/api/v1/scenarios", json={**small_upload(name=HOSTILE), "name": HOSTILE})
    assert up.status_code == 201, up.text
    created = new_session(srv, up.json()["owner_token"], scenario_id=up.json()["id"], questions=1, label=HOSTILE)
    context = chromium.new_context()
    try:
        page = context.new_page()
        problems: list[str] = []
        page.on("dialog", lambda d: (problems.append(d.message), d.dismiss()))
        page.on("pageerror", lambda e: problems.append(str(e)))
        # Resume with the key (the session URL in a new browser), then the question page.
        page.goto(f"{srv.url}/s/{created['id']}")
        page.fill("input[name=key]", created["token"])
        page.click("button[type=submit]")
        page.wait_for_selector("[data-testid=progress]")
        body = page.inner_text("body")
        assert f"{HOSTILE} 0" in body and HOSTILE in body  # region and scenario names and the label, as text
        page.locator(".folium-map").first.locator(".leaflet-overlay-pane path").first.hover(force=True)
        page.keyboard.press("a")
        page.wait_for_selector("[data-testid=result-title]")
        assert f"{HOSTILE} 0" in page.inner_text("body")
        # A hostile session id in the URL: the resume page shows it back as text.
        page.goto(f"{srv.url}/s/{quote(HOSTILE_ID, safe='')}")
        page.wait_for_selector("form[action*=resume]")
        assert page.evaluate("() => window.__pwned") is None
        # The admin page lists the session's label and scenario name.
        page.goto(srv.url + "/admin")
        page.fill("input[name=token]", ADMIN_TOKEN)
        page.click("button[type=submit]")
        page.wait_for_selector("[data-testid=admin-sessions]")
        assert page.inner_text("[data-testid=admin-sessions]").count(HOSTILE) == 2
        assert page.evaluate("() => window.__pwned") is None
        assert problems == []
    finally:
        context.close()
    assert re.search(r"<script>window\.__pwned", httpx.get(srv.url + "/").text) is None


@pytest.mark.slow
def test_admin_token_is_never_logged_or_rendered_and_required(served: Server) -> None:
    """``tourpref serve`` with access logs on: sign in, use every admin route; the token appears nowhere. Last
    of the module's server tests: its log holds theirs too (the browser's admin sign-in among them)."""
    srv = served
    url = srv.url
    created = new_session(srv, label="admin check")
    seen: list[str] = []
    # Without the token (or with a wrong one, or a session's): 401 on every admin route.
    for headers in (
        {},
        {"Authorization": "Bearer wrong"},
        {"Authorization": f"Bearer {created['token']}"},
        {"Authorization": f"Basic {ADMIN_TOKEN}"},
        {"Authorization": "Bearer"},
    ):
        for path in (
            "/api/v1/admin/export",
            "/api/v1/admin/export?format=csv",
            f"/api/v1/admin/export?token={ADMIN_TOKEN}",
        ):
            r = httpx.get(url + path, headers=headers)
            assert r.status_code == 401, (path, headers, r.status_code)
            seen.append(r.text)
    for path in ("/admin", "/admin/export.json", "/admin/export.csv"):
        r = httpx.get(url + path, cookies={"tourpref_admin": "wrong"})
        assert r.status_code == 401
        seen.append(r.text)
    # With it: everything works, and the token is in no response.
    with httpx.Client(base_url=url, timeout=60) as browser:
        r = browser.post("/admin/login", data={"token": ADMIN_TOKEN}, follow_redirects=True)
        assert r.status_code == 200 and "admin check" in r.text
        seen.append(r.text)
        for path in (
            "/admin",
            "/admin/export.json",
            "/admin/export.csv",
            "/",
            f"/s/{created['id']}",
            "/docs",
            "/openapi.json",
        ):
            r = browser.get(path)
            assert r.status_code in (200, 401), path  # /s/<id> without its cookie: the resume page
            seen.append(r.text)
    for fmt in ("json", "csv"):
        r = httpx.get(url + f"/api/v1/admin/export?format={fmt}", headers={"Authorization": f"Bearer {ADMIN_TOKEN}"})
        assert r.status_code == 200
        seen.append(r.text)
    # uvicorn's log handlers flush every line, and a request's access line is written before its response.
    text = srv.log.read_text()
    assert "GET /api/v1/admin/export" in text  # access logging was on
    assert "admin_token=set" in text  # the settings line says whether, never what
    for t in seen:
        assert ADMIN_TOKEN not in t
    # The one place it may occur is the query string the test itself sent (a token in a URL is not accepted).
    assert ADMIN_TOKEN not in text.replace(f"token={ADMIN_TOKEN}", "token=...")
