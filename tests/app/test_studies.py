"""Studies over REST against a real server: creating (admin), joining through the link, the study's view with
the consensus (the documented mean of the participants' normalised weights) and the fair plan, the downloads,
closing, the admin export's ``study_id``, and the pages (join, QR code, dashboard)."""

from __future__ import annotations

import csv
import io
import json

import gpxpy
import httpx
import numpy as np
import pytest

from tools.local_server import Server

from .conftest import ADMIN_TOKEN, DEMO_FEATURES, DEMO_REGIONS

STUDY = {"scenario_id": "demo", "robots": 2, "questions": 2, "user_model": "noisy", "label": "Reef priorities"}


def create(srv: Server, **over) -> dict:
    r = srv.client(ADMIN_TOKEN).post("/api/v1/studies", json={**STUDY, **over})
    assert r.status_code == 201, r.text
    return r.json()


def join(srv: Server, study_id: str, body: dict | None = None) -> httpx.Response:
    return httpx.post(f"{srv.url}/api/v1/studies/{study_id}/sessions", json=body, timeout=60)


def answer_all(srv: Server, created: dict, choices: str) -> None:
    """Answer the session's questions with ``choices`` (one of "A"/"B" per question) through the API."""
    with srv.client(created["token"]) as c:
        for choice in choices:
            q = c.get(f"/api/v1/sessions/{created['id']}/query").json()
            if q["done"]:
                return
            r = c.post(f"/api/v1/sessions/{created['id']}/answers", json={"query_id": q["query_id"], "choice": choice})
            assert r.status_code == 201, r.text


def study(srv: Server, study_id: str) -> dict:
    r = srv.client(ADMIN_TOKEN).get(f"/api/v1/studies/{study_id}")
    assert r.status_code == 200, r.text
    return r.json()


@pytest.fixture(scope="module")
def answered(server: Server) -> tuple[dict, list[dict]]:
    """A study joined by three people who answered differently, and a fourth who has not answered yet."""
    s = create(server)
    people = []
    for i, choices in enumerate(("AA", "BB", "AB")):
        r = join(server, s["id"], {"label": f"person {i}"})
        assert r.status_code == 201, r.text
        answer_all(server, r.json(), choices)
        people.append(r.json())
    people.append(join(server, s["id"]).json())
    return s, people


@pytest.mark.slow
def test_creating_needs_the_admin_token_and_valid_settings(server: Server) -> None:
    r = httpx.post(server.url + "/api/v1/studies", json=STUDY)
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    assert server.client("wrong").post("/api/v1/studies", json=STUDY).status_code == 401
    admin = server.client(ADMIN_TOKEN)
    r = admin.post("/api/v1/studies", json={**STUDY, "scenario_id": "nope"})
    assert r.status_code == 404 and "nope" in r.json()["detail"]
    for bad, field in (({"robots": 0}, "robots"), ({"label": ""}, "label"), ({"seed": 3}, "seed")):
        r = admin.post("/api/v1/studies", json={**STUDY, **bad})
        assert r.status_code == 422 and field in r.json()["detail"], r.text
    r = admin.post("/api/v1/studies", json={**STUDY, "budgets": [1.0]})
    assert r.status_code == 422 and "no robot can reach" in r.json()["detail"]
    body = {k: v for k, v in STUDY.items() if k != "label"}
    assert admin.post("/api/v1/studies", json=body).status_code == 422
    s = create(server, budgets=[90_000.0], method="max-regret")
    assert s["join_url"] == f"{server.url}/join/{s['id']}" and s["qr_url"] == s["join_url"] + "/qr.png"
    assert (s["budgets_m"], s["method"], s["status"], s["participants"]) == (
        [90_000.0, 90_000.0],
        "max-regret",
        "open",
        0,
    )


def test_joining_needs_only_the_link_and_gives_an_ordinary_session(server: Server) -> None:
    s = create(server, questions=3, user_model="deterministic")
    assert join(server, "0123456789abcdef").status_code == 404
    assert join(server, s["id"], {"name": "x"}).status_code == 422
    r = join(server, s["id"])  # no body at all, as {} is
    assert r.status_code == 201, r.text
    created = r.json()
    assert created["study_id"] == s["id"] and created["questions"] == 3
    assert created["method"] == "max-regret-deterministic" and created["label"] is None
    with server.client(created["token"]) as c:
        got = c.get(f"/api/v1/sessions/{created['id']}").json()
        assert got["study_id"] == s["id"]
        assert c.get(f"/api/v1/sessions/{created['id']}/query").json()["of"] == 3
    second = join(server, s["id"], {}).json()
    assert second["id"] != created["id"] and second["study_id"] == s["id"]
    assert study(server, s["id"])["participants"] == 2


def test_reading_a_study_needs_the_admin_token(server: Server, answered) -> None:
    s, _ = answered
    assert httpx.get(f"{server.url}/api/v1/studies/{s['id']}").status_code == 401
    assert server.client("wrong").get(f"/api/v1/studies/{s['id']}").status_code == 401
    assert server.client(ADMIN_TOKEN).get("/api/v1/studies/0123456789abcdef").status_code == 404


def test_consensus_weights_are_the_mean_of_the_participants_normalised_weights(server: Server, answered) -> None:
    s, people = answered
    got = study(server, s["id"])
    assert [p["id"] for p in got["sessions"]] == [p["id"] for p in people]
    assert len(got["regions"]) == DEMO_REGIONS
    # Each participant's weights are their session's result, as the session's own token reads it.
    W = []
    for p, row in zip(people[:3], got["sessions"][:3], strict=True):
        result = server.client(p["token"]).get(f"/api/v1/sessions/{p['id']}/result").json()
        assert [w["weight"] for w in row["weights"]] == [w["weight"] for w in result["weights"]]
        assert row["answered"] == 2 and row["status"] == "done" and row["label"] == p["label"]
        W.append([w["weight"] for w in result["weights"]])
    W = np.array(W)
    expected = (W / W.sum(axis=1, keepdims=True)).mean(axis=0)
    c = got["consensus"]
    assert c["participants"] == 3 and c["method"] == "mean"
    np.testing.assert_allclose([w["weight"] for w in c["weights"]], expected, rtol=1e-12)
    assert len(c["weights"]) == DEMO_FEATURES
    # The fourth person has not answered: listed, not counted.
    assert got["sessions"][3]["answered"] == 0 and got["sessions"][3]["share"] is None
    shares = [p["share"] for p in got["sessions"][:3]]
    assert c["share_min"] == pytest.approx(min(shares)) and all(x > 0 for x in shares)


def test_the_fair_plan_serves_the_worst_off_at_least_as_well(server: Server, answered) -> None:
    s, _ = answered
    got = study(server, s["id"])
    fair, mean = got["fair"], got["consensus"]
    # The consensus is one of the plans the fair search starts from, so its worst share is a floor.
    assert fair["share_min"] >= mean["share_min"] - 1e-9
    assert fair["share_min"] == pytest.approx(min(p["fair_share"] for p in got["sessions"][:3]))
    assert fair["method"] in ("exact", "heuristic") and fair["weights"] is None
    for plan in (fair, mean):
        lines = [f for f in plan["tours"]["features"] if f["geometry"]["type"] == "LineString"]
        assert len(lines) == STUDY["robots"]


def test_repeated_views_are_the_same_until_someone_answers(server: Server) -> None:
    s = create(server, questions=3)
    assert study(server, s["id"])["consensus"] is None
    p = join(server, s["id"]).json()
    answer_all(server, p, "A")
    first = study(server, s["id"])
    assert first == study(server, s["id"])
    answer_all(server, p, "B")
    after = study(server, s["id"])
    assert after["sessions"][0]["answered"] == 2 and after["sessions"][0]["weights"] != first["sessions"][0]["weights"]


def test_downloads_of_the_consensus_plan(server: Server, answered) -> None:
    s, people = answered
    base = f"/api/v1/studies/{s['id']}/consensus"
    assert httpx.get(server.url + base).status_code == 401
    admin = server.client(ADMIN_TOKEN)
    assert admin.get(base, params={"format": "pdf"}).status_code == 422
    assert admin.get(base, params={"plan": "best"}).status_code == 422
    got = study(server, s["id"])
    r = admin.get(base, params={"format": "geojson"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/geo+json")
    fc = r.json()
    assert fc["study_id"] == s["id"] and fc["plan"] == "consensus"
    assert fc["features"] == got["consensus"]["tours"]["features"]
    fair = admin.get(base, params={"format": "geojson", "plan": "fair"}).json()
    assert fair["features"] == got["fair"]["tours"]["features"]
    gpx = gpxpy.parse(admin.get(base, params={"format": "gpx"}).text)
    assert len(gpx.routes) == STUDY["robots"]
    table = list(csv.DictReader(io.StringIO(admin.get(base, params={"format": "csv"}).text)))
    assert {r["session_id"] for r in table if r["record"] == "participant"} == {p["id"] for p in people}
    assert sum(r["record"] == "consensus" for r in table) == DEMO_FEATURES
    whole = json.loads(admin.get(base, params={"format": "json"}).text)
    assert whole["consensus"] == got["consensus"] and whole["id"] == s["id"]
    empty = create(server)
    r = admin.get(f"/api/v1/studies/{empty['id']}/consensus", params={"format": "gpx"})
    assert r.status_code == 409 and "no participant" in r.json()["detail"]


def test_each_robots_mission_of_a_plan(server: Server, answered, tmp_path) -> None:
    """format=mavlink / qgc-plan with robot=K: the plan's robot K as its autopilot loads it (pymavlink's loader),
    the same points as the plan's GPX route; a missing or out-of-range robot is a 422 naming it."""
    from pymavlink import mavwp

    s, _ = answered
    base = f"/api/v1/studies/{s['id']}/consensus"
    admin = server.client(ADMIN_TOKEN)
    for plan in ("consensus", "fair"):
        gpx = gpxpy.parse(admin.get(base, params={"format": "gpx", "plan": plan}).text)
        for k, route in enumerate(gpx.routes, start=1):
            r = admin.get(base, params={"format": "mavlink", "plan": plan, "robot": k})
            assert r.status_code == 200 and r.headers["content-type"] == "text/plain; charset=utf-8"
            assert f'filename="tourpref-study-{s["id"]}-{plan}-robot-{k}.waypoints"' in r.headers["content-disposition"]
            path = tmp_path / f"{plan}-{k}.waypoints"
            path.write_bytes(r.content)
            loader = mavwp.MAVWPLoader()
            assert loader.load(str(path)) == len(route.points)
            for i, p in enumerate(route.points):
                assert (loader.wp(i).x, loader.wp(i).y) == (
                    pytest.approx(p.latitude, abs=1e-7),
                    pytest.approx(p.longitude, abs=1e-7),
                )
            qgc = admin.get(base, params={"format": "qgc-plan", "plan": plan, "robot": k})
            assert qgc.status_code == 200 and qgc.headers["content-type"] == "application/json"
            items = qgc.json()["mission"]["items"]
            assert [i["params"][4] for i in items] == [pytest.approx(p.latitude, abs=1e-7) for p in route.points[1:]]
    for params, said in (
        ({"format": "mavlink"}, "robot is missing"),
        ({"format": "qgc-plan", "robot": STUDY["robots"] + 1}, f"robot must be 1..{STUDY['robots']}"),
        ({"format": "csv", "robot": 1}, "robot applies only to the missions"),
    ):
        r = admin.get(base, params=params)
        assert r.status_code == 422 and said in r.json()["detail"], r.text


def test_closing_refuses_new_participants_and_keeps_the_sessions(server: Server) -> None:
    s = create(server)
    p = join(server, s["id"]).json()
    assert httpx.post(f"{server.url}/api/v1/studies/{s['id']}/close").status_code == 401
    r = server.client(ADMIN_TOKEN).post(f"/api/v1/studies/{s['id']}/close")
    assert r.status_code == 200 and r.json()["status"] == "closed" and r.json()["participants"] == 1
    r = join(server, s["id"])
    assert r.status_code == 409 and "closed" in r.json()["detail"]
    assert study(server, s["id"])["participants"] == 1
    answer_all(server, p, "A")  # a session already started goes on
    page = httpx.get(f"{server.url}/join/{s['id']}")
    assert page.status_code == 409 and "closed" in page.text
    assert server.client(ADMIN_TOKEN).post("/api/v1/studies/0123456789abcdef/close").status_code == 404


def test_admin_export_carries_the_study(server: Server, answered) -> None:
    s, people = answered
    admin = server.client(ADMIN_TOKEN)
    by_id = {x["id"]: x for x in admin.get("/api/v1/admin/export").json()["sessions"]}
    assert all(by_id[p["id"]]["study_id"] == s["id"] for p in people)
    rows = list(csv.DictReader(io.StringIO(admin.get("/api/v1/admin/export", params={"format": "csv"}).text)))
    assert {r["study_id"] for r in rows if r["session_id"] == people[0]["id"]} == {s["id"]}


def test_join_page_and_qr_code(server: Server, answered) -> None:
    s, _ = answered
    page = httpx.get(f"{server.url}/join/{s['id']}")
    assert page.status_code == 200 and "Reef priorities" in page.text
    assert httpx.get(f"{server.url}/join/0123456789abcdef").status_code == 404
    r = httpx.post(f"{server.url}/join/{s['id']}", data={"label": "at the workshop"})
    assert r.status_code == 303 and r.headers["location"].startswith("/s/")
    assert r.cookies.get("tourpref_session")
    png = httpx.get(s["qr_url"])
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert png.content.startswith(b"\x89PNG\r\n\x1a\n")


def test_dashboard_needs_the_admin_sign_in(server: Server, answered) -> None:
    s, people = answered
    r = httpx.get(f"{server.url}/admin/studies/{s['id']}")
    assert r.status_code == 303 and r.headers["location"] == "/admin"
    with httpx.Client(base_url=server.url, timeout=60) as c:
        assert c.post("/admin/login", data={"token": ADMIN_TOKEN}).status_code == 303
        page = c.get(f"/admin/studies/{s['id']}")
        assert page.status_code == 200
        assert page.text.count('data-testid="participant"') >= 4
        assert 'data-testid="plan-consensus"' in page.text and 'data-testid="plan-fair"' in page.text
        assert c.get("/admin").text.count(f"/admin/studies/{s['id']}") == 1
        assert (
            c.get(f"/admin/studies/{s['id']}/consensus.gpx").headers["content-type"].startswith("application/gpx+xml")
        )
        for plan in ("consensus", "fair"):
            link = f"/admin/studies/{s['id']}/consensus.mavlink?plan={plan}&amp;robot=2"
            assert f'href="{link}"' in page.text and f'href="{link.replace("mavlink", "qgc-plan")}"' in page.text
        mission = c.get(f"/admin/studies/{s['id']}/consensus.mavlink", params={"plan": "fair", "robot": "2"})
        assert mission.status_code == 200 and mission.text.startswith("QGC WPL 110\n")
        assert c.get(f"/admin/studies/{s['id']}/consensus.mavlink", params={"robot": "two"}).status_code == 422
        r = c.post("/admin/studies", data={"scenario_id": "demo", "label": "From the form", "robots": "9"})
        assert r.status_code == 422 and "robots" in r.text
        r = c.post("/admin/studies", data={"scenario_id": "demo", "label": "From the form", "questions": "3"})
        assert r.status_code == 303 and r.headers["location"].startswith("/admin/studies/")


def test_bench_study_prints_its_figures(server: Server, capsys) -> None:
    from app.cli import main

    argv = ["bench", "study", "--url", server.url, "--admin-token", ADMIN_TOKEN, "--participants", "3"]
    assert main([*argv, "--views", "2", "--changes", "1", "--threads", "2"]) == 0
    printed = capsys.readouterr().out
    assert "3 participants joined and answered 2 each" in printed
    assert "study of 5 participants on demo" in printed  # 3, and one more before each timed view after a change
    for needle in ("repeated", "after one more answer", "median", "p95"):
        assert needle in printed
    assert main(["bench", "study", "--url", server.url]) == 2  # reading a study needs the admin token


def test_openapi_documents_the_study_routes_their_errors_and_links(server: Server) -> None:
    spec = server.client().get("/openapi.json").json()
    paths = spec["paths"]
    expected = {
        ("/api/v1/studies", "post"): {"201", "401", "403", "404", "422"},
        ("/api/v1/studies/{study_id}", "get"): {"200", "401", "403", "404"},
        ("/api/v1/studies/{study_id}/sessions", "post"): {"201", "404", "409", "422", "429"},
        ("/api/v1/studies/{study_id}/close", "post"): {"200", "401", "403", "404"},
        ("/api/v1/studies/{study_id}/consensus", "get"): {"200", "401", "403", "404", "409", "422"},
    }
    for (path, method), codes in expected.items():
        assert codes <= set(paths[path][method]["responses"]), (path, method)
    created = paths["/api/v1/studies"]["post"]["responses"]["201"]["links"]
    assert {link["operationId"] for link in created.values()} == {
        "get_study",
        "join_study",
        "close_study",
        "get_study_file",
    }
    joined = paths["/api/v1/studies/{study_id}/sessions"]["post"]["responses"]["201"]["links"]
    assert joined["GetQuery"]["parameters"]["session_id"] == "$response.body#/id"
    assert not any(p.startswith(("/join", "/admin/studies")) for p in paths)  # pages stay out of the API docs


def test_the_view_is_computed_once_per_change(make_services) -> None:
    svc = make_services(TOURPREF_PREFETCH="0")
    st = svc.studies.create_study("demo", label="cache", robots=2, questions=3, user_model="noisy")
    sess, _ = svc.studies.join_study(st.id)
    cur = svc.loop.current(sess)
    svc.loop.answer(cur.session, cur.query.id, "A")
    first = svc.studies.study_computed(st)
    assert svc.studies.study_computed(svc.studies.study_row(st.id)) is first  # a view reads the cache
    assert svc.views.study_view(st) is svc.views.study_view(st)  # the dashboard's layout too
    cur = svc.loop.current(svc.sessions.load(sess.id))
    svc.loop.answer(cur.session, cur.query.id, "B")
    second = svc.studies.study_computed(st)
    assert second is not first and second.body["sessions"][0]["answered"] == 2
    # The person's own best plan was planned again for their new weights; nobody else's was kept stale.
    assert set(second.best) == {(sess.id, 2)}
    svc.studies.close_study(st.id)
    # The study's status is part of the key.
    assert svc.studies.study_computed(svc.studies.study_row(st.id)) is not second
