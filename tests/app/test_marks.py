"""Marks on regions (app/services/loop.py, the marks routes of app/routes/api.py and app/routes/pages.py): stored
as events, listed, undone in the order made with the answers, resumed, exported, shown on the study dashboard;
the next question is proposed from the state with the marks, prefetched or not; bad input stores nothing."""

from __future__ import annotations

import csv
import io
import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from app.services.prefetch import Prefetch
from app.services.tokens import OWNER_HEADER
from core import learning
from core.learning.state import Candidate, Context
from tests.inprocess import InProcessServer

from .conftest import ADMIN_TOKEN, DEMO_REGIONS, admin_export, small_upload
from .test_api import local_scenario, new_session


def db_rows(srv: InProcessServer, sql: str, *args: object) -> list[tuple]:
    """Rows of the server's SQLite file, read directly: what is stored, not what the API says."""
    with sqlite3.connect(srv.data_dir / "tourpref.sqlite3") as conn:
        return conn.execute(sql, args).fetchall()


def region_names(srv: InProcessServer, scenario_id: str = "demo") -> list[str]:
    return srv.client().get(f"/api/v1/scenarios/{scenario_id}").json()["region_names"]


def put(client, sid: str, region: object, mark: object = "matters", **kw):
    return client.put(f"/api/v1/sessions/{sid}/marks/{region}", json={"mark": mark}, **kw)


def test_marks_are_set_listed_cleared_and_the_last_one_on_a_region_wins(module_app_server) -> None:
    srv = module_app_server
    created, client = new_session(srv)
    sid = created["id"]
    names = region_names(srv)
    assert created["marks"] == []

    r = put(client, sid, 2)
    assert r.status_code == 200, r.text
    assert r.json()["marks"] == [{"region": 2, "name": names[2], "mark": "matters"}]
    assert put(client, sid, 5, "not-of-interest").status_code == 200
    assert put(client, sid, 2, "not-of-interest").status_code == 200  # contradicts the first: the last one holds
    got = client.get(f"/api/v1/sessions/{sid}").json()["marks"]
    assert got == [
        {"region": 2, "name": names[2], "mark": "not-of-interest"},
        {"region": 5, "name": names[5], "mark": "not-of-interest"},
    ]
    r = client.delete(f"/api/v1/sessions/{sid}/marks/5")
    assert r.status_code == 200 and [m["region"] for m in r.json()["marks"]] == [2]

    # The same mark again, or clearing an unmarked region, changes nothing and stores nothing.
    before = db_rows(srv, "select count(*) from marks where session_id = ?", sid)
    assert put(client, sid, 2, "not-of-interest").status_code == 200
    assert client.delete(f"/api/v1/sessions/{sid}/marks/7").status_code == 200
    assert db_rows(srv, "select count(*) from marks where session_id = ?", sid) == before
    # The log holds every mark in the order made, a clear as NULL.
    assert db_rows(srv, "select region, mark from marks where session_id = ? order by revision", sid) == [
        (2, "matters"),
        (5, "not-of-interest"),
        (2, "not-of-interest"),
        (5, None),
    ]


def test_undo_takes_back_answers_and_marks_in_the_order_made(module_app_server) -> None:
    srv = module_app_server
    created, client = new_session(srv, questions=5)
    sid = created["id"]

    def answer() -> None:
        q = client.get(f"/api/v1/sessions/{sid}/query").json()
        r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "B"})
        assert r.status_code == 201, r.text

    def undo() -> dict:
        r = client.post(f"/api/v1/sessions/{sid}/undo")
        assert r.status_code == 200, r.text
        return r.json()

    def marked(s: dict) -> dict[int, str]:
        return {m["region"]: m["mark"] for m in s["marks"]}

    assert put(client, sid, 1).status_code == 200  # before the first question
    answer()
    assert put(client, sid, 3, "not-of-interest").status_code == 200
    assert put(client, sid, 1, "not-of-interest").status_code == 200
    answer()

    s = undo()  # the second answer
    assert s["answered"] == 1 and marked(s) == {1: "not-of-interest", 3: "not-of-interest"}
    s = undo()  # the mark that turned region 1 round: back to "matters"
    assert s["answered"] == 1 and marked(s) == {1: "matters", 3: "not-of-interest"}
    s = undo()
    assert s["answered"] == 1 and marked(s) == {1: "matters"}
    s = undo()  # the first answer
    assert s["answered"] == 0 and marked(s) == {1: "matters"}
    s = undo()
    assert s["answered"] == 0 and marked(s) == {}
    r = client.post(f"/api/v1/sessions/{sid}/undo")
    assert r.status_code == 409 and r.json()["errors"] == []
    # Undone rows are kept, stamped.
    assert db_rows(srv, "select count(*) from marks where session_id = ? and undone_at is not null", sid) == [(3,)]
    # The state the learner reads has the marks as listed, after every step.
    (state,) = db_rows(srv, "select state from sessions where id = ?", sid)[0]
    assert learning.LearnerState.from_dict(json.loads(state)).marks == {}


def test_a_mark_replaces_the_question_asked_before_it(module_app_server) -> None:
    """The question shown before a mark is not served after it: the question at the new revision is proposed
    from the state with the mark (as core proposes it), and the old one can no longer be answered."""
    srv = module_app_server
    created, client = new_session(srv, questions=4, user_model="noisy", method="default")
    sid = created["id"]
    scen = local_scenario(srv, created)
    before = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert put(client, sid, 4).status_code == 200
    after = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert after["query_id"] != before["query_id"] and after["question"] == 1
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": before["query_id"], "choice": "A"})
    assert r.status_code == 409

    ((stored_marks, payload),) = db_rows(srv, "select marks, payload from queries where id = ?", after["query_id"])
    assert json.loads(stored_marks) == [[4, "matters"]]
    state = learning.mark(scen, learning.start(scen, method="default", seed=5, solver=created["solver"]), 4, "matters")
    expected = learning.propose(scen, state)
    got = learning.Query.from_dict(json.loads(payload))
    assert got.step == expected.step == 0
    assert np.allclose(got.phi_new, expected.phi_new) and np.allclose(got.phi_current, expected.phi_current)


@pytest.mark.parametrize(
    ("path", "body", "status"),
    [
        ("marks/8", {"mark": "matters"}, 422),  # the demo has 8 regions: 0..7
        ("marks/499", {"mark": "matters"}, 422),
        ("marks/-1", {"mark": "matters"}, 422),
        ("marks/1.5", {"mark": "matters"}, 422),
        ("marks/two", {"mark": "matters"}, 422),
        ("marks/1", {"mark": "important"}, 422),
        ("marks/1", {"mark": None}, 422),
        ("marks/1", {"mark": "matters", "also": 1}, 422),
        ("marks/1", ["matters"], 422),
        ("marks/1", "matters", 422),
        ("marks/1", {}, 422),
    ],
)
def test_bad_marks_are_refused_in_the_one_error_shape_and_store_nothing(module_app_server, path, body, status) -> None:
    srv = module_app_server
    created, client = new_session(srv)
    sid = created["id"]
    r = client.put(f"/api/v1/sessions/{sid}/{path}", json=body)
    assert r.status_code == status, r.text
    err = r.json()
    assert set(err) == {"detail", "errors"} and isinstance(err["detail"], str) and err["detail"]
    assert db_rows(srv, "select count(*) from marks where session_id = ?", sid) == [(0,)]
    assert db_rows(srv, "select revision from sessions where id = ?", sid) == [(0,)]
    assert client.get(f"/api/v1/sessions/{sid}").json()["marks"] == []
    if path == "marks/8":
        assert "0..7" in err["detail"] and DEMO_REGIONS == 8


def test_a_body_that_is_not_json_is_refused(module_app_server) -> None:
    srv = module_app_server
    created, client = new_session(srv)
    r = client.put(
        f"/api/v1/sessions/{created['id']}/marks/1", content=b"matters", headers={"Content-Type": "application/json"}
    )
    assert r.status_code == 422 and set(r.json()) == {"detail", "errors"}
    assert db_rows(srv, "select count(*) from marks where session_id = ?", created["id"]) == [(0,)]


def test_marks_on_a_finished_session_or_without_the_right_token_are_refused(module_app_server) -> None:
    srv = module_app_server
    created, client = new_session(srv, questions=1)
    sid = created["id"]
    other, other_client = new_session(srv)
    owner = srv.client().post("/api/v1/scenarios", json=small_upload()).json()["owner_token"]

    # Without a token, with another session's, with an owner token or the admin's: not this session's writer.
    assert srv.client().put(f"/api/v1/sessions/{sid}/marks/1", json={"mark": "matters"}).status_code == 401
    assert put(other_client, sid, 1).status_code == 404
    assert put(srv.client(owner), sid, 1).status_code == 404
    assert put(srv.client(), sid, 1, headers={OWNER_HEADER: owner}).status_code == 401
    assert put(srv.client(ADMIN_TOKEN), sid, 1).status_code == 404
    assert other_client.delete(f"/api/v1/sessions/{sid}/marks/1").status_code == 404
    # The only answer finishes it: a mark then is a conflict with its state.
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert (
        client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "A"}).status_code
        == 201
    )
    r = put(client, sid, 1)
    assert r.status_code == 409 and "finished" in r.json()["detail"] and r.json()["errors"] == []
    assert client.delete(f"/api/v1/sessions/{sid}/marks/1").status_code == 409
    assert db_rows(srv, "select count(*) from marks where session_id in (?, ?)", sid, other["id"]) == [(0,)]
    # Undoing the answer opens it again.
    assert client.post(f"/api/v1/sessions/{sid}/undo").status_code == 200
    assert put(client, sid, 1).status_code == 200


def test_study_participants_mark_their_own_sessions_and_the_dashboard_shows_them(module_app_server) -> None:
    srv = module_app_server
    admin = srv.client(ADMIN_TOKEN)
    study = admin.post("/api/v1/studies", json={"scenario_id": "demo", "label": "Marks", "questions": 2}).json()
    people = [srv.client().post(f"/api/v1/studies/{study['id']}/sessions", json={}).json() for _ in range(2)]
    first, second = (srv.client(p["token"]) for p in people)
    assert put(second, people[0]["id"], 1).status_code == 404  # another participant's session
    assert put(first, people[0]["id"], 1).status_code == 200
    assert put(first, people[0]["id"], 6, "not-of-interest").status_code == 200
    names = region_names(srv)
    detail = admin.get(f"/api/v1/studies/{study['id']}").json()
    by_id = {s["id"]: s for s in detail["sessions"]}
    assert by_id[people[0]["id"]]["marks"] == [
        {"region": 1, "name": names[1], "mark": "matters"},
        {"region": 6, "name": names[6], "mark": "not-of-interest"},
    ]
    assert by_id[people[1]["id"]]["marks"] == []
    # The dashboard, signed in: per participant how many marks and which regions.
    browser = srv.new_client()
    browser.post("/admin/login", data={"token": ADMIN_TOKEN})
    page = browser.get(f"/admin/studies/{study['id']}").text
    assert f"2: {names[1]} (matters), {names[6]} (not of interest)" in page
    # A mark undone is gone from the dashboard too (the view is recomputed on the session's change).
    assert first.post(f"/api/v1/sessions/{people[0]['id']}/undo").status_code == 200
    detail = admin.get(f"/api/v1/studies/{study['id']}").json()
    assert {s["id"]: s for s in detail["sessions"]}[people[0]["id"]]["marks"] == [
        {"region": 1, "name": names[1], "mark": "matters"}
    ]


def test_the_admin_export_lists_every_mark_in_order(module_app_server) -> None:
    srv = module_app_server
    created, client = new_session(srv)
    sid = created["id"]
    names = region_names(srv)
    put(client, sid, 3)
    put(client, sid, 0, "not-of-interest")
    client.delete(f"/api/v1/sessions/{sid}/marks/3")
    client.post(f"/api/v1/sessions/{sid}/undo")  # takes back the clear
    s = next(s for s in admin_export(srv)["sessions"] if s["id"] == sid)
    assert [m["region"] for m in s["marks"]] == [0, 3]
    events = s["mark_events"]
    assert [(e["region"], e["name"], e["mark"]) for e in events] == [
        (3, names[3], "matters"),
        (0, names[0], "not-of-interest"),
        (3, names[3], None),
    ]
    assert [e["undone_at"] is None for e in events] == [True, True, False] and all(e["marked_at"] for e in events)
    r = srv.client(ADMIN_TOKEN).get("/api/v1/admin/export?format=csv")
    rows = [row for row in csv.DictReader(io.StringIO(r.text)) if row["session_id"] == sid and row["record"] == "mark"]
    assert [(row["region"], row["mark"], bool(row["undone_at"])) for row in rows] == [
        (names[3], "matters", False),
        (names[0], "not-of-interest", False),
        (names[3], "", True),
    ]


def test_marks_survive_a_new_app_on_the_same_database(tmp_path: Path) -> None:
    """A new app on the same database reads the marks from it alone (a real server's restart is
    tests/app/test_api.py's), and the page resumed in another browser with the session key lists them."""
    srv = InProcessServer(tmp_path / "app").start()
    created, client = new_session(srv)
    sid, token = created["id"], created["token"]
    assert put(client, sid, 2).status_code == 200
    srv.stop()
    again = InProcessServer(tmp_path / "app").start()
    try:
        got = again.client(token).get(f"/api/v1/sessions/{sid}").json()
        assert [(m["region"], m["mark"]) for m in got["marks"]] == [(2, "matters")]
        assert again.client(token).post(f"/api/v1/sessions/{sid}/undo").json()["marks"] == []
        # The page resumed with the session key lists them too (after putting the mark back).
        assert put(again.client(token), sid, 2).status_code == 200
        browser = again.new_client()
        assert browser.post(f"/s/{sid}/resume", data={"key": token}).status_code == 303
        page = browser.get(f"/s/{sid}").text
        assert 'data-region="2" data-mark="matters"' in page
    finally:
        again.stop()


def test_the_marks_form_works_without_script(module_app_server) -> None:
    srv = module_app_server
    browser = srv.new_client()
    r = browser.post("/start", data={"scenario_id": "demo", "robots": "2", "questions": "3", "user_model": "noisy"})
    page_url = r.headers["location"]
    sid = page_url.rsplit("/", 1)[1]
    assert "No marks yet." in browser.get(page_url).text
    r = browser.post(f"{page_url}/marks", data={"region": "3", "mark": "matters"})
    assert r.status_code == 303 and r.headers["location"] == f"{page_url}?notice=marked#marks"
    page = browser.get(f"{page_url}?notice=marked").text
    assert 'data-region="3" data-mark="matters"' in page and "Your marks are noted" in page
    names = region_names(srv)
    assert f"Your marks: {names[3]} (matters)." in browser.get(f"{page_url}/result").text
    assert 'data-testid="undo" disabled' not in page  # on the first question: undo can take the mark back
    r = browser.post(f"{page_url}/marks", data={"region": "3", "mark": "none"})
    assert r.status_code == 303
    page = browser.get(page_url).text
    assert "No marks yet." in page and 'data-testid="undo" disabled' not in page  # the clear can be undone
    assert browser.post(f"{page_url}/undo").status_code == 303
    assert browser.post(f"{page_url}/undo").status_code == 303
    assert 'data-testid="undo" disabled' in browser.get(page_url).text  # nothing left to undo
    for bad in ({"region": "8", "mark": "matters"}, {"region": "x", "mark": "matters"}, {"region": "1", "mark": "?"}):
        assert browser.post(f"{page_url}/marks", data=bad).status_code == 422
    assert db_rows(
        srv, "select region, mark, undone_at is null from marks where session_id = ? order by revision", sid
    ) == [
        (3, "matters", 0),
        (3, None, 0),
    ]
    # Another browser, without the session's key, gets the resume page and marks nothing.
    r = srv.new_client().post(f"{page_url}/marks", data={"region": "1", "mark": "matters"})
    assert r.status_code == 401 and len(db_rows(srv, "select id from marks where session_id = ?", sid)) == 2


# -- the next question is asked in the light of the marks, prefetched or not ---------------------------------
#: A learner that reads marks, registered for these tests: it asks for the plan of weights that favour the
#: regions marked "matters" (and, unmarked, region 1), so a question proposed without a mark is not the one
#: proposed with it. The shipped learner's use of marks is core's business; here only whether they reach it.
MARKS_LEARNER = "test-reads-marks"


def _reads_marks(ctx: Context) -> list[Candidate]:
    n_gammas = len(ctx.scenario.gammas)
    w = np.full(ctx.scenario.n_features, 0.05)
    favoured = [r for r, m in ctx.state.marks.items() if m == learning.MATTERS] or [1]
    for r in favoured:
        w[r * n_gammas : (r + 1) * n_gammas] = 1.0
    tours, phi = ctx.plan(w / w.sum())
    return [Candidate(w, tours, phi, 1.0)]


@pytest.fixture
def marks_learner():
    """:data:`MARKS_LEARNER` registered for one test, then taken out of the registries again (other modules
    in this process list the registered learners)."""
    from core.learning import state as registry

    learning.register(MARKS_LEARNER)(_reads_marks)
    yield MARKS_LEARNER
    for table in (registry.GENERATORS, registry.ESTIMATORS, registry.OPTIONS, registry.PREPARERS):
        table.pop(MARKS_LEARNER, None)


def test_a_question_prepared_before_a_mark_is_not_served_after_it(make_services, marks_learner) -> None:
    """Both next questions are prepared while the person looks at the first; they answer, then mark a region:
    the question served next is proposed from the state with the mark, not the one prepared without it."""
    svc = make_services(TOURPREF_PREFETCH="1")
    svc.prefetch.close()
    # The prefetch in a thread of this process, which knows the learner registered above (a spawned process
    # would not); the same Prefetch class the app runs.
    svc.prefetch = svc.loop.prefetch = svc.scenarios.prefetch = Prefetch(True, process=False)
    sess, _ = svc.sessions.create_session("demo", robots=2, questions=4, user_model="noisy", method=MARKS_LEARNER)
    scen = svc.sessions.scenario_of(sess)
    first = svc.loop.current(sess, browser=True).query
    assert first is not None
    with svc.prefetch._lock:
        jobs = list(svc.prefetch._futures.values())
    assert len(jobs) == 2
    for job in jobs:
        job.result(timeout=300)
    svc.loop.answer(sess, first.id, first.incumbent_side)  # keeps T_curr
    marked = svc.loop.mark(sess, 5, learning.MATTERS)
    served = svc.loop.current(marked).query
    assert served is not None and served.marks == [[5, learning.MATTERS]]
    state = learning.LearnerState.from_dict(svc.sessions.load(sess.id).state)
    assert state.marks == {5: learning.MATTERS}
    expected = learning.propose(scen, state)
    without = learning.propose(scen, learning.mark(scen, state, 5, None))
    assert not np.allclose(expected.phi_new, without.phi_new)  # the mark changes the question: this test can fail
    assert np.allclose(learning.Query.from_dict(served.payload).phi_new, expected.phi_new)
    svc.prefetch.close()


def test_prepared_questions_are_keyed_on_the_marks() -> None:
    """A job prepared under one set of marks is never taken under another (the key is exact)."""
    pf = Prefetch(enabled=True, process=False)

    def finished(key: str) -> None:  # a job still queued is cancelled by take(), not waited for
        with pf._lock:
            job = pf._futures[key]
        job.result(timeout=60)

    try:
        before = Prefetch.key("s", "q", 1, [])
        pf.schedule(before, lambda: "prepared without marks")
        finished(before)
        assert Prefetch.key("s", "q", 1, [[3, learning.MATTERS]]) != before
        assert pf.take(Prefetch.key("s", "q", 1, [[3, learning.MATTERS]])) is None
        # The order the marks were made in is evidence too: the same marks in another order are another state.
        assert Prefetch.key("s", "q", 1, [[3, "matters"], [10, "matters"]]) != Prefetch.key(
            "s", "q", 1, [[10, "matters"], [3, "matters"]]
        )
        assert Prefetch.key("s", "q", 1, [[3, "matters"]]) != Prefetch.key("s", "q", 1, [[3, "not-of-interest"]])
        assert pf.take(before) == "prepared without marks"
        # A session's jobs are dropped together (a mark replaced its question).
        pf.schedule(Prefetch.key("s", "q2", 0, []), lambda: "a")
        pf.schedule(Prefetch.key("t", "q", 0, []), lambda: "b")
        finished(Prefetch.key("t", "q", 0, []))
        pf.drop("s")
        assert pf.take(Prefetch.key("s", "q2", 0, [])) is None
        assert pf.take(Prefetch.key("t", "q", 0, [])) == "b"
    finally:
        pf.close()


def test_the_result_says_how_sure_the_learner_is_of_each_region(module_app_server) -> None:
    """The shipped learner's result gives each region a 90 % interval of its share holding its importance,
    whether an answer involved it yet, and the person's mark: before any answer no region is answered; after
    one, the regions the question traded are; a paper learner's result has no intervals."""
    srv = module_app_server
    created, client = new_session(srv, questions=3, method="default")
    sid = created["id"]
    assert put(client, sid, 1).status_code == 200
    res = client.get(f"/api/v1/sessions/{sid}/result").json()
    for i, r in enumerate(res["importance"]):
        assert 0.0 <= r["share_low"] <= r["importance"] + 1e-9 <= r["share_high"] + 2e-9 <= 1.0 + 2e-9
        assert r["answered"] is False and r["mark"] == ("matters" if i == 1 else None)
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    a, b = q["options"]["A"]["visits"], q["options"]["B"]["visits"]
    traded = {v["name"] for v, w in zip(a, b, strict=True) if v["visits"] != w["visits"]}
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "B"})
    assert r.status_code == 201, r.text
    res = client.get(f"/api/v1/sessions/{sid}/result").json()
    assert traded and {r["region"] for r in res["importance"] if r["answered"]} == traded
    other, oc = new_session(srv, method="max-regret")
    assert {r["share_low"] for r in oc.get(f"/api/v1/sessions/{other['id']}/result").json()["importance"]} == {None}


def test_the_result_page_shows_how_sure_the_learner_is(module_app_server) -> None:
    """The result page of a session of the shipped learner puts each region's 90 % range after its value, calls
    a region no answer has traded a guess, and says what the ranges mean."""
    from .test_pages import browser, current_form, start

    c = browser(module_app_server)
    url = start(c, questions="1")
    c.post(url + "/answer", data={"query_id": current_form(c.get(url).text), "choice": "B"})
    page = c.get(url + "/result").text
    assert page.count('data-testid="bar-sure"') == DEMO_REGIONS and 'data-testid="sure-note"' in page
    assert "90 % sure:" in page


def test_the_question_page_names_the_regions_no_answer_has_traded(module_app_server) -> None:
    """Before the first answer every region of the visits table is "no answer yet"; after an answer, exactly
    the regions the answered question traded are not."""
    import re

    from .test_pages import browser, current_form, start

    c = browser(module_app_server)
    url = start(c, questions="3")
    html = c.get(url).text
    assert html.count('data-testid="unasked"') == DEMO_REGIONS
    rows = re.findall(r'<tr class="(differs)?"><td><span class="region-name">([^<]+)', html)
    traded = {name.strip() for cls, name in rows if cls}
    c.post(url + "/answer", data={"query_id": current_form(html), "choice": "B"})
    html = c.get(url).text
    unasked = set(
        re.findall(r'<span class="region-name">([^<]+)</span> <span class="small" data-testid="unasked">', html)
    )
    assert traded and len(unasked) == DEMO_REGIONS - len(traded) and not traded & unasked
