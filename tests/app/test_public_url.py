"""``TOURPREF_PUBLIC_URL``: the base of a study's join link and QR code; without it, the admin pages warn when
the admin opened the app at an address participants' phones cannot reach (localhost, a loopback address)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
import segno

from app.config import Settings, SettingsError
from app.routes.pages import ADMIN_COOKIE
from app.routes.public import is_local
from tests.inprocess import InProcessServer

from .conftest import ADMIN_TOKEN

PUBLIC = "https://tourpref.example.org/survey"
STUDY = {"scenario_id": "demo", "robots": 1, "questions": 2, "user_model": "noisy", "label": "Field day"}


def start(tmp_path: Path, **env: str) -> InProcessServer:
    return InProcessServer(tmp_path / "app", {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN, **env}).start()


def qr_of(url: str) -> bytes:
    """The QR code PNG the app makes of ``url`` (the same segno call), to compare with what it serves."""
    buf = io.BytesIO()
    segno.make(url, error="m").save(buf, kind="png", scale=8, border=2)
    return buf.getvalue()


def signed_in(srv: InProcessServer, path: str, host: str) -> str:
    """The admin page at ``path`` as a browser signed in as admin sees it at ``host``."""
    c = srv.new_client()
    c.cookies.set(ADMIN_COOKIE, ADMIN_TOKEN)
    r = c.get(path, headers={"host": host})
    assert r.status_code == 200, r.text
    return r.text


def dashboard(srv: InProcessServer, study_id: str, host: str) -> str:
    return signed_in(srv, f"/admin/studies/{study_id}", host)


def admin_page(srv: InProcessServer, host: str) -> str:
    return signed_in(srv, "/admin", host)


def test_the_setting_is_an_absolute_http_url_without_its_trailing_slash() -> None:
    assert Settings.from_env({"TOURPREF_PUBLIC_URL": PUBLIC + "/"}).public_url == PUBLIC
    assert Settings.from_env({}).public_url is None
    for bad in ("tourpref.example.org", "ftp://example.org", "https://", "https://example.org/?a=1"):
        with pytest.raises(SettingsError, match="TOURPREF_PUBLIC_URL must be an absolute http"):
            Settings.from_env({"TOURPREF_PUBLIC_URL": bad})
    assert "public_url" in repr(Settings.from_env({"TOURPREF_PUBLIC_URL": PUBLIC}))


def test_join_links_and_qr_codes_use_the_public_url(tmp_path: Path) -> None:
    srv = start(tmp_path, TOURPREF_PUBLIC_URL=PUBLIC)
    try:
        r = srv.client(ADMIN_TOKEN).post("/api/v1/studies", json=STUDY)
        assert r.status_code == 201, r.text
        s = r.json()
        # Whatever address the admin used: the links are the public one's.
        assert s["join_url"] == f"{PUBLIC}/join/{s['id']}" and s["qr_url"] == f"{PUBLIC}/join/{s['id']}/qr.png"
        local = srv.new_client().get(
            f"/api/v1/studies/{s['id']}", headers={"host": "127.0.0.1:8000", "authorization": f"Bearer {ADMIN_TOKEN}"}
        )
        assert local.json()["join_url"] == s["join_url"]
        png = srv.get(f"/join/{s['id']}/qr.png", headers={"host": "127.0.0.1:8000"})
        assert png.status_code == 200 and png.content == qr_of(s["join_url"])
        page = dashboard(srv, s["id"], "127.0.0.1:8000")
        assert f'href="{PUBLIC}/join/{s["id"]}"' in page and f'src="{PUBLIC}/join/{s["id"]}/qr.png"' in page
        assert 'data-testid="unreachable"' not in page  # the public URL is set: no warning even at localhost
        assert 'data-testid="unreachable"' not in admin_page(srv, "localhost:8000")
    finally:
        srv.stop()


def test_without_it_a_local_address_is_warned_about(tmp_path: Path) -> None:
    srv = start(tmp_path)
    try:
        s = srv.client(ADMIN_TOKEN).post("/api/v1/studies", json=STUDY).json()
        for host in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000"):
            page = dashboard(srv, s["id"], host)
            assert 'data-testid="unreachable"' in page and "TOURPREF_PUBLIC_URL" in page, host
            assert f'href="http://{host}/join/{s["id"]}"' in page  # the link is still the request's address
            assert 'data-testid="unreachable"' in admin_page(srv, host)
        for host in ("tourpref.example.org", "192.0.2.10:8000"):  # an address others can reach: no warning
            page = dashboard(srv, s["id"], host)
            assert 'data-testid="unreachable"' not in page and f'href="http://{host}/join/{s["id"]}"' in page
            assert 'data-testid="unreachable"' not in admin_page(srv, host)
    finally:
        srv.stop()


@pytest.mark.parametrize(
    ("host", "local"),
    [
        ("127.0.0.1", True),
        ("127.8.0.1", True),
        ("::1", True),
        ("[::1]", True),
        ("localhost", True),
        ("app.localhost", True),
        ("LOCALHOST.", True),
        ("10.0.0.5", False),
        ("example.org", False),
        ("", False),
        (None, False),
    ],
)
def test_local_hosts(host, local) -> None:
    assert is_local(host) is local
