"""'About the same' answers through the REST API and the form: stored, counted, replayed by core, exported,
undoable, and anything but A, B or "same" refused; the app in process (``tests.inprocess``)."""

from __future__ import annotations

import csv
import io
import json

import pytest

from core import learning
from tests.inprocess import InProcessServer

from .conftest import ADMIN_TOKEN, admin_export
from .test_api import local_scenario, new_session
from .test_pages import browser, current_form, start


@pytest.fixture(scope="module")
def server(module_app_server: InProcessServer) -> InProcessServer:
    """This module's app: in process."""
    return module_app_server


def test_same_is_stored_counted_replayed_exported_and_undoable(app_server: InProcessServer) -> None:
    srv = app_server
    created, client = new_session(srv, questions=3, user_model="noisy")
    sid = created["id"]
    scen = local_scenario(srv, created)
    state = learning.start(scen, method=created["method"], seed=created["seed"], solver=created["solver"])
    q1 = client.get(f"/api/v1/sessions/{sid}/query").json()
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q1["query_id"], "choice": "same"})
    assert r.status_code == 201 and r.json()["answered"] == 1
    # core's record of SAME: T_curr kept, the two band cuts; the server's next question is core's next proposal
    expect = learning.propose(scen, state)
    after = learning.record(scen, state, expect, learning.SAME)
    assert after.current == state.current and len(after.cuts) == len(state.cuts) + 2
    q2 = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert q2["question"] == 2 and q2["query_id"] != q1["query_id"]
    nxt = learning.propose(scen, after)
    inc = q2["options"][q2["incumbent"]]
    assert [x["value"] for x in inc["features"]] == pytest.approx(nxt.phi_current.tolist())
    new_side = "B" if q2["incumbent"] == "A" else "A"
    assert [x["value"] for x in q2["options"][new_side]["features"]] == pytest.approx(nxt.phi_new.tolist())
    res = client.get(f"/api/v1/sessions/{sid}/result").json()
    assert [(a["query_id"], a["choice"], a["preferred"]) for a in res["answers"]] == [(q1["query_id"], "same", "same")]
    assert res["answered"] == 1
    assert [w["weight"] for w in res["weights"]] == pytest.approx(learning.estimate(scen, after).tolist(), abs=1e-9)

    # exported as "same", in JSON and CSV
    (s,) = [x for x in admin_export(srv)["sessions"] if x["id"] == sid]
    assert [a["choice"] for a in s["answers"]] == ["same"] and s["answered"] == 1
    text = srv.client(ADMIN_TOKEN).get("/api/v1/admin/export", params={"format": "csv"}).text
    rows = [row for row in csv.DictReader(io.StringIO(text)) if row["record"] == "answer" and row["session_id"] == sid]
    assert [(row["choice"], row["preferred"]) for row in rows] == [("same", "same")]

    # undone: back to question 1 with nothing answered; then an A answer records as usual
    assert client.post(f"/api/v1/sessions/{sid}/undo").json()["answered"] == 0
    q1b = client.get(f"/api/v1/sessions/{sid}/query").json()
    assert q1b["question"] == 1
    assert client.get(f"/api/v1/sessions/{sid}/result").json()["answers"] == []
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q1b["query_id"], "choice": "A"})
    assert r.status_code == 201 and r.json()["answered"] == 1
    (s,) = [x for x in admin_export(srv)["sessions"] if x["id"] == sid]
    assert [(a["choice"], a["undone_at"] is not None) for a in s["answers"]] == [("same", True), ("A", False)]


@pytest.mark.parametrize("choice", ["S", "Same", "SAME", "tie", "", "AB", None, 2])
def test_any_other_choice_is_422_naming_choice_and_records_nothing(server: InProcessServer, choice) -> None:
    created, client = new_session(server)
    sid = created["id"]
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": choice})
    assert r.status_code == 422 and "choice" in json.dumps(r.json()["detail"])
    assert client.get(f"/api/v1/sessions/{sid}").json()["answered"] == 0
    assert client.get(f"/api/v1/sessions/{sid}/query").json()["query_id"] == q["query_id"]


def test_the_form_answers_same_and_the_result_page_lists_it(server: InProcessServer) -> None:
    c = browser(server)
    url = start(c, questions="2")
    page = c.get(url)
    assert page.status_code == 200 and 'data-testid="choose-same"' in page.text and 'value="same"' in page.text
    r = c.post(url + "/answer", data={"query_id": current_form(page.text), "choice": "same"})
    assert r.status_code == 303
    assert "Question 2 of 2" in c.get(url).text
    assert "Question 1: about the same, at " in c.get(url + "/result").text
    r = c.post(url + "/answer", data={"query_id": current_form(c.get(url).text), "choice": "tie"})
    assert r.status_code == 422 and "choice" in r.text
    assert "Question 2 of 2" in c.get(url).text
