"""The REST API (app/routes/api.py) on a temporary SQLite file: a restart on a real uvicorn server; a whole
session replayed against core, two answers at once, the admin export, validation, 4xx answers, tokens and
what is stored in process (``tests.inprocess``: TestClient), where no server behaviour is at stake. (That the
admin token never reaches a real server's log is tests/reliability/test_security.py's, with access logs on.)"""

from __future__ import annotations

import json
import math
import sqlite3
import threading

import numpy as np
import pytest

from app.config import MAX_COORDINATES, MAX_REGIONS, MAX_UPLOAD_BYTES
from app.services.tokens import OWNER_HEADER
from app.simulate import scenario_from_api
from core import learning
from core.features import features, tour_length
from tests.inprocess import InProcessServer
from tests.threads import run_in_threads
from tools.local_server import Server

from .conftest import ADMIN_TOKEN, DEMO_FEATURES, admin_export, small_upload


def new_session(srv: Server | InProcessServer, owner: str | None = None, **body) -> tuple[dict, object]:
    """A session (on a private upload: ``owner``, its owner token)."""
    body = {"scenario_id": "demo", "robots": 2, "questions": 3, "user_model": "deterministic", "seed": 5, **body}
    r = srv.client().post("/api/v1/sessions", json=body, headers={OWNER_HEADER: owner} if owner else None)
    assert r.status_code == 201, r.text
    created = r.json()
    return created, srv.client(created["token"])


def local_scenario(srv: Server | InProcessServer, created: dict):
    detail = srv.client().get(f"/api/v1/scenarios/{created['scenario_id']}").json()
    return scenario_from_api(detail, created["budgets_m"])


def answer_all(client, sid: str, pick=lambda q: "A") -> list[dict]:
    shown = []
    while True:
        q = client.get(f"/api/v1/sessions/{sid}/query").json()
        if q["done"]:
            return shown
        r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": pick(q)})
        assert r.status_code == 201, r.text
        shown.append(q)


def test_full_session_matches_core_replay(module_app_server: InProcessServer) -> None:
    server = module_app_server
    created, client = new_session(server, questions=4, user_model="deterministic")
    sid = created["id"]
    scen = local_scenario(server, created)
    assert created["method"] == "max-regret-deterministic" and created["robots"] == 2

    # Replay the same session through core alone, step by step, and compare every question with the server's.
    state = learning.start(scen, method=created["method"], seed=created["seed"], solver=created["solver"])
    rng = np.random.default_rng(1)
    sent = []
    for k in range(1, 5):
        q = client.get(f"/api/v1/sessions/{sid}/query").json()
        assert q["done"] is False and q["question"] == k and q["of"] == 4
        assert client.get(f"/api/v1/sessions/{sid}/query").json()["query_id"] == q["query_id"]  # stable until answered
        expect = learning.propose(scen, state)
        inc, new = q["incumbent"], "B" if q["incumbent"] == "A" else "A"
        for side, tours_expected in ((inc, expect.current), (new, expect.new)):
            opt = q["options"][side]
            lines = [f for f in opt["tours"]["features"] if f["properties"]["kind"] == "tour"]
            tours = [f["properties"]["vertices"] for f in lines]
            assert tours == [list(map(int, t)) for t in tours_expected]
            for robot, (f, t, budget) in enumerate(zip(lines, tours, opt["budgets_m"], strict=True)):
                coords = f["geometry"]["coordinates"]
                stops = [coords[i] for i in f["properties"]["stops"]]
                assert np.allclose(stops[0], scen.starts[0]) and np.allclose(stops[-1], scen.starts[0])  # closed
                assert np.allclose(stops[1:-1], scen.points[t], atol=1e-6)
                length = tour_length(scen, np.array(t, dtype=int), robot)
                assert f["properties"]["length_m"] == pytest.approx(length, abs=0.1)
                assert f["properties"]["length_m"] <= budget + 0.1
            phi = [x["value"] for x in opt["features"]]
            assert phi == pytest.approx(features(scen, [np.array(t, dtype=int) for t in tours]).tolist())
            assert [(x["region"], x["gamma"]) for x in opt["features"]] == scen.feature_labels()
        choice = "A" if rng.random() < 0.5 else "B"
        r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": choice})
        assert r.status_code == 201 and r.json()["answered"] == k
        state = learning.record(scen, state, expect, 0 if choice == inc else 1)
        sent.append((q["query_id"], choice))

    assert client.get(f"/api/v1/sessions/{sid}/query").json() == {"done": True, "status": "done", "answered": 4}
    res = client.get(f"/api/v1/sessions/{sid}/result").json()
    assert [(a["query_id"], a["choice"]) for a in res["answers"]] == sent
    assert [w["weight"] for w in res["weights"]] == pytest.approx(learning.estimate(scen, state).tolist(), abs=1e-9)
    assert res["estimate"] == "chebyshev-centre"  # the paper's deterministic method shows the polytope's centre
    assert sum(w["weight"] for w in res["weights"]) == pytest.approx(1.0)
    final = [f["properties"]["vertices"] for f in res["tours"]["features"] if f["properties"]["kind"] == "tour"]
    assert final == state.current
    # A repeated (already answered) query_id after the end: 409, nothing recorded.
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": sent[-1][0], "choice": "B"})
    assert r.status_code == 409 and "query_id" in r.json()["detail"]
    assert len(client.get(f"/api/v1/sessions/{sid}/result").json()["answers"]) == 4


def test_stale_query_id_gets_409_and_records_nothing(module_app_server: InProcessServer) -> None:
    created, client = new_session(module_app_server, questions=5)
    sid = created["id"]
    q1 = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert (
        client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q1["query_id"], "choice": "A"}).status_code
        == 201
    )
    for qid in (q1["query_id"], "0000000000000000"):  # repeated, and never asked
        r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": qid, "choice": "B"})
        assert r.status_code == 409, r.text
    assert client.get(f"/api/v1/sessions/{sid}").json()["answered"] == 1
    # Undo goes back one question; the undone question's id is stale now, the re-asked one is new.
    q2 = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert client.post(f"/api/v1/sessions/{sid}/undo").json()["answered"] == 0
    again = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert again["question"] == 1 and again["query_id"] not in (q1["query_id"], q2["query_id"])
    assert again["options"] == q1["options"]  # the same pair: propose is a pure function of the state
    assert (
        client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q2["query_id"], "choice": "A"}).status_code
        == 409
    )
    res = client.get(f"/api/v1/sessions/{sid}/result").json()
    assert res["answers"] == [] and res["answered"] == 0
    assert client.post(f"/api/v1/sessions/{sid}/undo").status_code == 409  # nothing left to undo


def test_concurrent_double_submit_stores_one_answer(module_app_server: InProcessServer) -> None:
    """Four requests at once, each from a client of its own (its own event loop thread, so the app serves them
    side by side); on real servers and both databases in tests/reliability/test_faults.py."""
    server = module_app_server
    created, client = new_session(server, questions=3)
    sid = created["id"]
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    barrier = threading.Barrier(4, timeout=60)
    auth = {"Authorization": f"Bearer {created['token']}"}

    def submit() -> int:
        barrier.wait()
        return server.post(
            f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "B"}, headers=auth
        ).status_code

    codes = run_in_threads(submit, [()] * 4)
    assert sorted(codes) == [201, 409, 409, 409]
    assert len(client.get(f"/api/v1/sessions/{sid}/result").json()["answers"]) == 1


@pytest.mark.slow
def test_session_continues_after_server_restart(fresh_server: Server) -> None:
    srv = fresh_server
    up = srv.client().post("/api/v1/scenarios", json=small_upload(seed=11))
    assert up.status_code == 201, up.text
    scenario_id, owner = up.json()["id"], {OWNER_HEADER: up.json()["owner_token"]}
    before = srv.client().get(f"/api/v1/scenarios/{scenario_id}", headers=owner).json()
    created, client = new_session(
        srv, owner[OWNER_HEADER], scenario_id=scenario_id, questions=4, user_model="noisy", robots=1
    )
    sid, token = created["id"], created["token"]
    for _ in range(2):
        q = client.get(f"/api/v1/sessions/{sid}/query").json()
        assert (
            client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "B"}).status_code
            == 201
        )
    # A mark after the answers: the question pending at the restart is the one asked in its light.
    r = client.put(f"/api/v1/sessions/{sid}/marks/1", json={"mark": "not-of-interest"})
    assert r.status_code == 200, r.text
    marks_before = r.json()["marks"]
    pending = client.get(f"/api/v1/sessions/{sid}/query").json()
    answers_before = client.get(f"/api/v1/sessions/{sid}/result").json()["answers"]

    srv.restart()  # SIGKILL, then a new process on the same SQLite file
    client = srv.client(token)
    assert srv.client().get(f"/api/v1/scenarios/{scenario_id}", headers=owner).json() == before  # rebuilt exactly
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert q["question"] == 3 and q["query_id"] == pending["query_id"] and q["options"] == pending["options"]
    assert client.get(f"/api/v1/sessions/{sid}/result").json()["answers"] == answers_before
    assert (
        client.get(f"/api/v1/sessions/{sid}").json()["marks"]
        == marks_before
        == [{"region": 1, "name": before["region_names"][1], "mark": "not-of-interest"}]
    )
    shown = answer_all(client, sid, pick=lambda q: "A")
    assert [s["question"] for s in shown] == [3, 4]
    res = client.get(f"/api/v1/sessions/{sid}/result").json()
    assert [a["question"] for a in res["answers"]] == [1, 2, 3, 4] and res["status"] == "done"


def test_tokens_are_isolated_between_sessions(module_app_server: InProcessServer) -> None:
    server = module_app_server
    a, client_a = new_session(server)
    b, client_b = new_session(server)
    qb = client_b.get(f"/api/v1/sessions/{b['id']}/query").json()
    unknown = "f" * 16
    wrong = []
    for method, path, body in (
        ("GET", f"/api/v1/sessions/{b['id']}", None),
        ("GET", f"/api/v1/sessions/{b['id']}/query", None),
        ("POST", f"/api/v1/sessions/{b['id']}/answers", {"query_id": qb["query_id"], "choice": "A"}),
        ("POST", f"/api/v1/sessions/{b['id']}/undo", None),
        ("GET", f"/api/v1/sessions/{b['id']}/result", None),
        ("GET", f"/api/v1/sessions/{b['id']}/tours?format=gpx", None),
    ):
        r = client_a.request(method, path, json=body)
        r_unknown = client_a.request(method, path.replace(b["id"], unknown), json=body)
        assert r.status_code == 404 and (r.status_code, r.json()) == (r_unknown.status_code, r_unknown.json())
        r_none = server.client().request(method, path, json=body)
        assert r_none.status_code == 401 and r_none.headers["www-authenticate"] == "Bearer"
        wrong.append(r.json()["detail"])
    assert (
        server.client().get(f"/api/v1/sessions/{b['id']}", headers={"Authorization": f"Basic {b['token']}"}).status_code
        == 401
    )
    assert client_a.get("/api/v1/admin/export").status_code == 401  # a session token is not an admin token
    # b is untouched and still answers to its own token.
    assert client_b.get(f"/api/v1/sessions/{b['id']}").json()["answered"] == 0
    assert client_b.get(f"/api/v1/sessions/{b['id']}/query").json()["query_id"] == qb["query_id"]
    assert client_a.get(f"/api/v1/sessions/{a['id']}").status_code == 200


def test_admin_export_json_and_csv(module_app_server: InProcessServer) -> None:
    srv = module_app_server
    created, client = new_session(srv, questions=2, label="Dr. <Reef> & co")
    answer_all(client, created["id"], pick=lambda q: "B")
    assert srv.client().get("/api/v1/admin/export").status_code == 401
    assert srv.client("not-the-token").get("/api/v1/admin/export?format=csv").status_code == 401
    data = admin_export(srv)
    (s,) = [x for x in data["sessions"] if x["id"] == created["id"]]
    assert s["label"] == "Dr. <Reef> & co" and s["status"] == "done" and s["answered"] == 2
    assert [a["choice"] for a in s["answers"]] == ["B", "B"] and all(
        a["answered_at"].endswith("Z") for a in s["answers"]
    )
    assert sum(w["weight"] for w in s["weights"]) == pytest.approx(1.0) and len(s["weights"]) == DEMO_FEATURES
    assert s["method"] == "max-regret-deterministic" and s["estimate"] == "chebyshev-centre"  # says which estimate
    r = srv.client(ADMIN_TOKEN).get("/api/v1/admin/export", params={"format": "csv"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    import csv
    import io

    rows = [row for row in csv.DictReader(io.StringIO(r.text)) if row["session_id"] == created["id"]]
    assert [row["choice"] for row in rows if row["record"] == "answer"] == ["B", "B"]
    weights = [float(row["weight"]) for row in rows if row["record"] == "weight"]
    assert weights == pytest.approx([w["weight"] for w in s["weights"]])
    assert {row["estimate"] for row in rows} == {"chebyshev-centre"}
    # appended: earlier columns keep their places
    assert next(csv.reader(io.StringIO(r.text)))[-4:] == ["estimate", "study_id", "mark", "marked_at"]
    assert {row["study_id"] for row in rows} == {""}  # not in a study
    assert srv.client(ADMIN_TOKEN).get("/api/v1/admin/export", params={"format": "xml"}).status_code == 422


def test_admin_disabled_without_token(tmp_path) -> None:
    srv = InProcessServer(tmp_path).start()
    try:
        r = srv.client("anything").get("/api/v1/admin/export")
        assert r.status_code == 403 and "TOURPREF_ADMIN_TOKEN" in r.json()["detail"]
        # The study routes that need the admin token say so too (before looking for the study).
        c = srv.client("anything")
        study = {"scenario_id": "demo", "label": "x"}
        for r in (
            c.post("/api/v1/studies", json=study),
            c.get("/api/v1/studies/0123456789abcdef"),
            c.post("/api/v1/studies/0123456789abcdef/close"),
            c.get("/api/v1/studies/0123456789abcdef/consensus"),
        ):
            assert r.status_code == 403 and "TOURPREF_ADMIN_TOKEN" in r.json()["detail"], r.request.url
    finally:
        srv.stop()


BAD_SESSIONS = [
    ({}, "scenario_id"),
    ({"scenario_id": "demo", "robots": "two"}, "robots"),
    ({"scenario_id": "demo", "robots": 0}, "robots"),
    ({"scenario_id": "demo", "robots": 99}, "robots"),
    ({"scenario_id": "demo", "questions": 0}, "questions"),
    ({"scenario_id": "demo", "questions": 10_000}, "questions"),
    ({"scenario_id": "demo", "user_model": "psychic"}, "user_model"),
    ({"scenario_id": "demo", "method": "oracle"}, "method"),
    ({"scenario_id": "demo", "solver": "magic"}, "solver"),
    ({"scenario_id": "demo", "robots": 2, "budgets": [1000, 2000, 3000]}, "budgets"),
    ({"scenario_id": "demo", "budgets": [-5]}, "budget"),
    ({"scenario_id": "demo", "budgets": [10.0]}, "no robot can reach"),
    ({"scenario_id": "demo", "seed": -1}, "seed"),
    ({"scenario_id": "demo", "colour": "red"}, "colour"),
    ({"scenario_id": "nope"}, "scenario"),
]


@pytest.mark.parametrize("body,named", BAD_SESSIONS)
def test_bad_session_bodies_are_4xx_with_a_message(
    fresh_server_module: InProcessServer, body: dict, named: str
) -> None:
    srv = fresh_server_module
    before = len(admin_export(srv)["sessions"])
    r = srv.client().post("/api/v1/sessions", json=body)
    assert r.status_code in (404, 422), r.text
    assert named in json.dumps(r.json()["detail"])
    assert len(admin_export(srv)["sessions"]) == before


def test_bad_answer_bodies(fresh_server_module: InProcessServer) -> None:
    srv = fresh_server_module
    created, client = new_session(srv)
    sid = created["id"]
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    for body, named in (
        ({"query_id": q["query_id"], "choice": "C"}, "choice"),
        ({"choice": "A"}, "query_id"),
        ({"query_id": q["query_id"], "choice": "A", "extra": 1}, "extra"),
    ):
        r = client.post(f"/api/v1/sessions/{sid}/answers", json=body)
        assert r.status_code == 422 and named in json.dumps(r.json()["detail"])
    r = client.post(
        f"/api/v1/sessions/{sid}/answers", content=b"{not json", headers={"Content-Type": "application/json"}
    )
    assert r.status_code == 422
    assert client.get(f"/api/v1/sessions/{sid}").json()["answered"] == 0
    assert client.get(f"/api/v1/sessions/{sid}/query").json()["query_id"] == q["query_id"]


def _square(x: float, y: float) -> dict:
    return {"type": "Polygon", "coordinates": [[[x, y], [x + 0.1, y], [x + 0.1, y + 0.1], [x, y + 0.1], [x, y]]]}


def _fc(*geoms: dict, **extra) -> dict:
    return {
        "type": "FeatureCollection",
        "depot": [146.0, -18.0],
        **extra,
        "features": [{"type": "Feature", "properties": {"name": f"r{i}"}, "geometry": g} for i, g in enumerate(geoms)],
    }


BAD_UPLOADS = [
    (b"", 422, "empty"),
    (b'{"type": ', 422, "not valid JSON"),
    (b"[1, 2]", 422, "JSON object"),
    (json.dumps({"type": "Feature", "depot": [146, -18]}).encode(), 422, "FeatureCollection"),
    (json.dumps({k: v for k, v in _fc(_square(146, -18)).items() if k != "depot"}).encode(), 422, "depot"),
    (json.dumps(_fc(_square(146, -18), depot=[146.0])).encode(), 422, "depot"),
    (json.dumps(_fc(_square(146, -18), depot=[400.0, -18.0])).encode(), 422, "longitude"),
    (json.dumps(_fc(_square(146, -18), depot=["east", -18.0])).encode(), 422, "depot"),
    (json.dumps(_fc()).encode(), 422, "no features"),
    (json.dumps(_fc({"type": "LineString", "coordinates": [[146, -18], [146.1, -18]]})).encode(), 422, "LineString"),
    (
        json.dumps(
            _fc({"type": "Polygon", "coordinates": [[[146, -18], [146.1, -18], [146.2, -18], [146, -18]]]})
        ).encode(),
        422,
        "feature 0",
    ),
    (
        json.dumps(
            _fc({"type": "Polygon", "coordinates": [[[146, 95], [146.1, 95], [146.1, 95.1], [146, 95]]]})
        ).encode(),
        422,
        "latitude",
    ),
    (json.dumps(_fc({"type": "Point", "coordinates": ["a", "b"]})).encode(), 422, "feature 0"),
    # a region's robot is not used, but the schema bounds it on every feature: a slip is named, not dropped
    (json.dumps(_fc(_square(146, -18))).replace('"name": "r0"', '"robot": 0.0', 1).encode(), 422, "robot must be"),
    (json.dumps(_fc(_square(146, -18))).replace('"name": "r0"', '"robot": 99', 1).encode(), 422, "at most"),
    (json.dumps(_fc(_square(146, -18)))[:-1].encode() + b', "seed": -3}', 422, "seed"),
    (json.dumps(_fc(_square(146, -18))).replace("-18.0]", "NaN]", 1).encode(), 422, "finite"),
    (json.dumps(_fc(*[_square(146 + 0.0001 * i, -18) for i in range(MAX_REGIONS + 1)])).encode(), 413, "regions"),
    (
        json.dumps(
            _fc(
                {
                    "type": "Polygon",
                    "coordinates": [[[146 + 1e-7 * i, -18 + 1e-7 * (i % 2)] for i in range(MAX_COORDINATES + 10)]],
                }
            )
        ).encode(),
        413,
        "coordinates",
    ),
    (b" " * (MAX_UPLOAD_BYTES + 1), 413, "bytes"),
]


@pytest.mark.parametrize("body,status,named", BAD_UPLOADS, ids=[f"{i}-{b[2]}" for i, b in enumerate(BAD_UPLOADS)])
def test_bad_uploads_are_4xx_and_store_nothing(
    fresh_server_module: InProcessServer, body: bytes, status: int, named: str
) -> None:
    srv = fresh_server_module
    before = srv.client().get("/api/v1/scenarios").json()
    r = srv.client().post("/api/v1/scenarios", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == status, r.text
    assert named.lower() in r.json()["detail"].lower()
    assert srv.client().get("/api/v1/scenarios").json() == before
    db = sqlite3.connect(srv.data_dir / "tourpref.sqlite3")
    assert db.execute("select count(*) from scenarios where kind = 'upload'").fetchone()[0] == sum(
        1 for s in before if s["kind"] == "upload"
    )
    db.close()


def test_upload_then_session_on_it(fresh_server_module: InProcessServer) -> None:
    srv = fresh_server_module
    r = srv.client().post("/api/v1/scenarios", json=small_upload(name="Lagoon", seed=3))
    assert r.status_code == 201, r.text
    info = r.json()
    owner = {OWNER_HEADER: info["owner_token"]}
    assert info["regions"] == 4 and info["kind"] == "upload" and info["depot"] == [146.0, -18.0]
    assert info["id"] in [s["id"] for s in srv.client().get("/api/v1/scenarios", headers=owner).json()]
    detail = srv.client().get(f"/api/v1/scenarios/{info['id']}", headers=owner).json()
    assert detail["region_names"] == ["Lagoon 0", "Lagoon 1", "Lagoon 2", "Buoy"]
    assert len(detail["points"]) == info["vertices"] and all(math.isfinite(c) for p in detail["points"] for c in p)
    # 30 km each: the fleet cannot visit everything, so there is something to ask (at 40 km every robot can).
    created, client = new_session(
        srv, info["owner_token"], scenario_id=info["id"], robots=3, budgets=[30_000], questions=2
    )
    assert created["budgets_m"] == [30_000.0] * 3
    shown = answer_all(client, created["id"])
    assert shown and all(length <= 30_000.1 for q in shown for o in q["options"].values() for length in o["lengths_m"])


@pytest.fixture(scope="module")
def fresh_server_module(tmp_path_factory: pytest.TempPathFactory):
    """The app in process for this module's counting tests (nothing else writes to it)."""
    srv = InProcessServer(tmp_path_factory.mktemp("counting"), {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN}).start()
    yield srv
    srv.stop()


def test_openapi_documents_every_endpoint(module_app_server: InProcessServer) -> None:
    server = module_app_server
    spec = server.client().get("/openapi.json").json()
    paths = set(spec["paths"])
    assert {
        "/api/v1/scenarios",
        "/api/v1/scenarios/{scenario_id}",
        "/api/v1/sessions",
        "/api/v1/sessions/{session_id}/query",
        "/api/v1/sessions/{session_id}/answers",
        "/api/v1/sessions/{session_id}/undo",
        "/api/v1/sessions/{session_id}/result",
        "/api/v1/sessions/{session_id}/tours",
        "/api/v1/admin/export",
    } <= paths
    assert not any(p.startswith("/s/") or p == "/" for p in paths)  # pages stay out of the API docs
    media = spec["paths"]["/api/v1/scenarios"]["post"]["requestBody"]["content"]["application/json"]
    assert "depot" in media["schema"]["properties"] and "depot" in media["schema"]["required"]
    # The documented example is an upload the server takes, as it is (the contract run sends it first).
    r = server.client().post("/api/v1/scenarios", json=media["example"])
    assert r.status_code == 201 and r.json()["regions"] == len(media["example"]["features"]), r.text


def test_ids_no_row_can_have_are_simply_not_found(module_app_server: InProcessServer) -> None:
    """A NUL character in an id (a valid JSON escape the database guard refuses to store) is an unknown id:
    404 for a session or scenario, 409 for a query_id, as the schema documents for unknown ids, not a 422."""
    created, client = new_session(module_app_server)
    sid = created["id"]
    headers = {"Content-Type": "application/json"}
    raw = b'{"choice": "A", "query_id": "ab\\ud8af\\udccfcd\\u0000"}'
    r = client.post(f"/api/v1/sessions/{sid}/answers", content=raw, headers=headers)
    assert r.status_code == 409 and "was not asked" in r.json()["detail"], r.text
    r = client.post("/api/v1/sessions", content=b'{"scenario_id": "de\\u0000mo"}', headers=headers)
    assert r.status_code == 404 and "no scenario" in r.json()["detail"], r.text
    assert client.get("/api/v1/sessions/ab%00cd").status_code == 404
    assert client.get("/api/v1/scenarios/ab%00cd").status_code == 404
    assert client.get(f"/api/v1/sessions/{sid}").json()["answered"] == 0
