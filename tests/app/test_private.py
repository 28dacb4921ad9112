"""Private scenarios (app/services/owners.py): an upload or drawing is listed and opened only for the browser
or API client whose owner token it was stored under, and run by the studies that use it, until the admin
publishes it; built-ins and published ones are everyone's. In process (TestClient on a real SQLite file)."""

from __future__ import annotations

import json
import re

import pytest

from app.services.tokens import OWNER_COOKIE, OWNER_HEADER, hash_token
from tests.inprocess import InProcessServer

from .conftest import ADMIN_TOKEN, small_upload

STUDY = {"label": "Private reef", "robots": 1, "questions": 2, "user_model": "noisy"}


def upload(srv: InProcessServer, owner: str | None = None, name: str = "Lab A sites") -> dict:
    headers = {OWNER_HEADER: owner} if owner else {}
    r = srv.post("/api/v1/scenarios", json=small_upload(name=name), headers=headers)
    assert r.status_code == 201, r.text
    return r.json()


def listed(srv: InProcessServer, owner: str | None = None, token: str | None = None) -> set[str]:
    headers = {OWNER_HEADER: owner} if owner else {}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    r = srv.get("/api/v1/scenarios", headers=headers)
    assert r.status_code == 200, r.text
    return {s["id"] for s in r.json()}


def form_upload(browser, name: str) -> str:
    r = browser.post(
        "/upload",
        data={"depot_lon": "146.0", "depot_lat": "-18.0", "name": name},
        files={"file": ("r.geojson", json.dumps(small_upload(name=name)), "application/geo+json")},
    )
    assert r.status_code == 303, r.text
    return r.headers["location"].split("scenario=")[1]


def start_page_ids(browser) -> set[str]:
    return set(re.findall(r'name="scenario_id" value="([^"]+)"', browser.get("/").text))


def test_an_upload_is_its_owners_until_published(app_server: InProcessServer) -> None:
    mine = upload(app_server)
    token, sid = mine["owner_token"], mine["id"]
    assert not mine["published"] and len(token) >= 40
    # The database keeps the token's hash only.
    svc = app_server._main.app.state.services  # type: ignore[union-attr]
    row = svc.scenarios.scenario_row(sid)
    assert row.owner_hash == hash_token(token) and token not in json.dumps(svc.scenarios.scenario_info(row))

    assert sid in listed(app_server, token) and "demo" in listed(app_server, token)
    assert sid not in listed(app_server) and "demo" in listed(app_server)
    for path in (f"/api/v1/scenarios/{sid}", f"/api/v1/scenarios/{sid}/geojson"):
        assert app_server.get(path, headers={OWNER_HEADER: token}).status_code == 200
        other, unknown = app_server.get(path), app_server.get(path.replace(sid, "u-000000000000"))
        assert other.status_code == unknown.status_code == 404  # the same answer as for an id that does not exist
        assert json.dumps(other.json()).replace(sid, "X") == json.dumps(unknown.json()).replace("u-000000000000", "X")
    # The cookie is accepted instead of the header.
    assert app_server.get(f"/api/v1/scenarios/{sid}", cookies={OWNER_COOKIE: token}).status_code == 200

    session = {"scenario_id": sid, "robots": 1, "questions": 2, "user_model": "noisy"}
    assert app_server.post("/api/v1/sessions", json=session).status_code == 404
    assert app_server.post("/api/v1/sessions", json=session, headers={OWNER_HEADER: token}).status_code == 201

    # A second upload sent with the token stays under it; a new client's upload gets a token of its own.
    again = upload(app_server, token, name="Lab A more")
    assert again["owner_token"] == token and {sid, again["id"]} <= listed(app_server, token)
    theirs = upload(app_server, name="Lab B sites")
    assert theirs["owner_token"] != token
    assert theirs["id"] not in listed(app_server, token) and sid not in listed(app_server, theirs["owner_token"])

    # The admin sees all; publishing lists it for everyone, unpublishing takes it back.
    admin = app_server.client(ADMIN_TOKEN)
    everything = {s["id"]: s for s in admin.get("/api/v1/admin/scenarios").json()}
    assert {sid, again["id"], theirs["id"], "demo"} <= set(everything) and not everything[sid]["published"]
    assert {sid, theirs["id"]} <= listed(app_server, token=ADMIN_TOKEN)
    assert admin.get(f"/api/v1/scenarios/{theirs['id']}").status_code == 200
    r = admin.put(f"/api/v1/admin/scenarios/{sid}/published", json={"published": True})
    assert r.status_code == 200 and r.json()["published"] is True
    assert sid in listed(app_server) and app_server.get(f"/api/v1/scenarios/{sid}").status_code == 200
    assert app_server.post("/api/v1/sessions", json=session).status_code == 201
    r = admin.put(f"/api/v1/admin/scenarios/{sid}/published", json={"published": False})
    assert r.status_code == 200 and r.json()["published"] is False
    assert sid not in listed(app_server) and sid in listed(app_server, token)


@pytest.mark.parametrize("token", ["", "nope", "x" * 43, "ünïcode", "a" * 5000])
def test_an_unknown_or_malformed_owner_token_owns_nothing(module_app_server: InProcessServer, token: str) -> None:
    private = upload(module_app_server)["id"]
    headers = {OWNER_HEADER: token.encode("latin-1", "replace")}  # as sent, byte for byte
    r = module_app_server.get("/api/v1/scenarios", headers=headers)
    assert r.status_code == 200 and "demo" in {s["id"] for s in r.json()} and private not in r.text
    assert module_app_server.get(f"/api/v1/scenarios/{private}", headers=headers).status_code == 404
    page = module_app_server.get("/", cookies={OWNER_COOKIE: token} if token.isascii() else None)
    assert page.status_code == 200 and private not in page.text


def test_a_malformed_publish_request_is_refused_and_changes_nothing(app_server: InProcessServer) -> None:
    sid = upload(app_server)["id"]
    admin = app_server.client(ADMIN_TOKEN)
    url = f"/api/v1/admin/scenarios/{sid}/published"
    for body, says in (
        ({"published": "yes"}, "published"),
        ({}, "published"),
        ({"published": True, "public": True}, "public"),
        ([True], "body"),
    ):
        r = admin.put(url, json=body)
        assert r.status_code == 422, (body, r.text)
        assert says in r.json()["detail"], r.text
    r = admin.put("/api/v1/admin/scenarios/demo/published", json={"published": False})
    assert r.status_code == 422 and "built-in" in r.json()["detail"]
    r = admin.put("/api/v1/admin/scenarios/u-000000000000/published", json={"published": True})
    assert r.status_code == 404
    # Without the admin token: 401, with any body.
    assert app_server.request("PUT", url, json={"published": True}).status_code == 401
    assert app_server.request("PUT", url, json={"published": "yes"}).status_code == 401
    assert sid not in listed(app_server) and not admin.get(f"/api/v1/scenarios/{sid}").json()["published"]
    assert "demo" in listed(app_server)


def test_the_start_page_lists_a_browsers_own_uploads(app_server: InProcessServer) -> None:
    lab_a, lab_b = app_server.new_client(), app_server.new_client()
    first = form_upload(lab_a, "Lab A reef")
    cookie = lab_a.cookies.get(OWNER_COOKIE)
    assert cookie
    second = form_upload(lab_a, "Lab A lagoon")
    assert lab_a.cookies.get(OWNER_COOKIE) == cookie  # reused for the browser's later uploads
    assert {first, second, "demo"} <= start_page_ids(lab_a)
    assert "Lab A reef" in lab_a.get("/").text
    page_b = lab_b.get("/").text
    assert "demo" in start_page_ids(lab_b) and first not in page_b and "Lab A reef" not in page_b
    assert lab_b.get(f"/?scenario={first}").status_code == 200 and 'data-testid="placed"' not in page_b
    assert lab_b.get(f"/api/v1/scenarios/{first}").status_code == 404
    assert lab_a.get(f"/api/v1/scenarios/{first}").status_code == 200  # the browser's cookie on the API
    # Lab B's browser cannot start a session on it either (the start page comes back, 404).
    r = lab_b.post("/start", data={"scenario_id": first, "robots": "1", "questions": "2"})
    assert r.status_code == 404 and 'data-testid="error"' in r.text
    assert lab_a.post("/start", data={"scenario_id": first, "robots": "1", "questions": "2"}).status_code == 303

    # The admin page lists it and its button publishes it for everyone.
    admin = app_server.new_client()
    assert admin.post("/admin/login", data={"token": ADMIN_TOKEN}).status_code == 303
    page = admin.get("/admin").text
    assert f'data-testid="publish-{first}"' in page and "Lab A reef" in page
    assert admin.post(f"/admin/scenarios/{first}/publish", data={"published": "maybe"}).status_code == 422
    assert first not in start_page_ids(lab_b)
    assert lab_b.post(f"/admin/scenarios/{first}/publish", data={"published": "true"}).status_code == 401
    assert first not in start_page_ids(lab_b)
    assert admin.post(f"/admin/scenarios/{first}/publish", data={"published": "true"}).status_code == 303
    assert first in start_page_ids(lab_b) and second not in start_page_ids(lab_b)


def test_the_owner_cookie(app_server: InProcessServer) -> None:
    browser = app_server.new_client()
    r = browser.post(
        "/upload",
        data={"depot_lon": "146.0", "depot_lat": "-18.0", "name": "x"},
        files={"file": ("r.geojson", json.dumps(small_upload()), "application/geo+json")},
    )
    header = next(h for h in r.headers.get_list("set-cookie") if h.startswith(OWNER_COOKIE))
    lowered = header.lower()
    assert "httponly" in lowered and "samesite=lax" in lowered and "path=/" in lowered and "max-age=31536000" in lowered


def test_a_study_runs_a_private_scenario_for_participants_without_the_token(app_server: InProcessServer) -> None:
    sid = upload(app_server)["id"]
    admin = app_server.client(ADMIN_TOKEN)
    r = admin.post("/api/v1/studies", json={**STUDY, "scenario_id": sid})
    assert r.status_code == 201, r.text
    study_id = r.json()["id"]
    # A participant (no owner token) joins through the API and answers every question.
    r = app_server.post(f"/api/v1/studies/{study_id}/sessions", json={"label": "p1"})
    assert r.status_code == 201, r.text
    joined = r.json()
    assert joined["scenario_id"] == sid
    participant = app_server.client(joined["token"])
    for _ in range(STUDY["questions"]):
        q = participant.get(f"/api/v1/sessions/{joined['id']}/query").json()
        assert not q["done"], q
        r = participant.post(
            f"/api/v1/sessions/{joined['id']}/answers", json={"query_id": q["query_id"], "choice": "A"}
        )
        assert r.status_code == 201, r.text
    assert participant.get(f"/api/v1/sessions/{joined['id']}/query").json()["done"]
    assert participant.get(f"/api/v1/sessions/{joined['id']}/result").status_code == 200
    # ...and through the join page, in a browser of their own, up to the question page.
    browser = app_server.new_client()
    r = browser.post(f"/join/{study_id}", data={"label": "p2"})
    assert r.status_code == 303, r.text
    assert browser.get(r.headers["location"]).status_code == 200
    # The scenario itself stays private to them.
    assert sid not in listed(app_server) and app_server.get(f"/api/v1/scenarios/{sid}").status_code == 404


def test_the_benchmarks_owner_names_are_the_apps() -> None:
    from app.services.tokens import owner_token
    from benchmarks import app_latency

    assert (app_latency.OWNER_HEADER, app_latency.OWNER_COOKIE) == (OWNER_HEADER, OWNER_COOKIE)
    assert owner_token(app_latency.OWNER) == app_latency.OWNER  # reused, not replaced
