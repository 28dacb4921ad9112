"""The app's services in process: prefetched queries are the on-demand ones, undo, convergence, the prefetch cap,
work planned ahead for a new session."""

from __future__ import annotations

import concurrent.futures
import threading
from datetime import timedelta

import pytest
from sqlalchemy import func, select, update

from app.db import transaction
from app.errors import BadInput, Conflict
from app.models import AnswerRow, QueryRow, ScenarioRow
from app.services import Services
from app.services.prefetch import PREFETCH_MIN_THINK_S, Prefetch
from core import learning

#: Longest wait for the prefetch jobs of one question (a cold prefetch process imports the app first); the
#: tests wait on the jobs' futures and fail past this bound instead of going on with a job unfinished.
JOBS_TIMEOUT_S = 300


def wait_idle(svc: Services) -> None:
    """Until every scheduled prefetch job has finished (a test failure if one has not within JOBS_TIMEOUT_S)."""
    with svc.prefetch._lock:
        pending = list(svc.prefetch._futures.values())
    _, not_done = concurrent.futures.wait(pending, timeout=JOBS_TIMEOUT_S)
    assert not not_done, f"{len(not_done)} prefetch jobs unfinished after {JOBS_TIMEOUT_S} s"


def answered_after(svc: Services, query_id: str, seconds: float) -> None:
    """Store that the answer to ``query_id`` came ``seconds`` after its question was stored: how long the
    person looked at the pair, which is what the service reads to tell a person from a script. Set in the
    database, so how long this machine took to get there does not matter."""
    with transaction(svc.factory) as db:
        shown = db.scalar(select(QueryRow.created_at).where(QueryRow.id == query_id))
        db.execute(
            update(AnswerRow)
            .where(AnswerRow.query_id == query_id)
            .values(created_at=shown + timedelta(seconds=seconds))
        )


@pytest.mark.slow
def test_prefetched_queries_are_the_ones_computed_on_demand(make_services) -> None:
    svc = make_services()
    hits: list[bool] = []
    take = svc.prefetch.take
    svc.prefetch.take = lambda key: (lambda q: (hits.append(q is not None), q)[1])(take(key))
    sess, _ = svc.sessions.create_session("demo", robots=2, questions=6, user_model="noisy", seed=9)
    scen = svc.sessions.scenario_of(sess)
    picks = ["A", "B", "B", "A", "B"]
    for k, choice in enumerate(picks):
        cur = svc.loop.current(sess, browser=True)  # the question page: a person looks at the maps
        expected = learning.propose(scen, learning.LearnerState.from_dict(cur.session.state)).to_dict()
        assert cur.query.payload == expected
        if k > 0:  # the maps of a prefetched pair were rendered ahead too, from the options now stored
            ahead = svc.loop._rendered[cur.query.id]
            assert set(ahead) == {"A", "B"} and all('class="folium-map"' in m.html for m in ahead.values())
            for side in "AB":
                line = cur.query.options[side]["tours"]["features"][0]["geometry"]["coordinates"]
                assert all(f"[{lat}, {lon}]" in ahead[side].script for lon, lat in line)  # the stored tours
        wait_idle(svc)
        sess = svc.loop.answer(cur.session, cur.query.id, choice)
        answered_after(svc, cur.query.id, PREFETCH_MIN_THINK_S)  # a person looking at the maps
        if k == 2:
            sess = svc.loop.undo(sess)  # back one step: the last active answer's key still names the state
            cur = svc.loop.current(sess, browser=True)
            assert (
                cur.query.payload
                == learning.propose(scen, learning.LearnerState.from_dict(cur.session.state)).to_dict()
            )
            wait_idle(svc)
            sess = svc.loop.answer(cur.session, cur.query.id, choice)
            answered_after(svc, cur.query.id, PREFETCH_MIN_THINK_S)
    # Every answer found its next query computed ahead, except the undo: the answer it returns to had its
    # prefetched query taken already (the question after the undo is computed on demand).
    assert hits == [True, True, False, True, True]


def test_no_prefetch_for_a_client_that_never_pauses(make_services) -> None:
    svc = make_services()
    sess, _ = svc.sessions.create_session("demo", robots=2, questions=8, user_model="noisy", seed=9)
    scheduled = []
    schedule = svc.prefetch.schedule
    svc.prefetch.schedule = lambda key, *a: (scheduled.append(key), schedule(key, *a))
    for _ in range(4):
        cur = svc.loop.current(sess)
        sess = svc.loop.answer(cur.session, cur.query.id, "A")
        answered_after(svc, cur.query.id, 0.0)  # at once, however long this machine took to get here
    assert scheduled == []  # an API client that answers at once gets no speculation, not even at the start
    cur = svc.loop.current(sess, browser=True)
    assert len(scheduled) == 0  # nor once it has shown it does not pause, even on the page
    sess = svc.loop.answer(cur.session, cur.query.id, "A")
    answered_after(svc, cur.query.id, PREFETCH_MIN_THINK_S)  # it paused once: from now on it is speculated for
    svc.loop.current(sess)
    assert len(scheduled) == 2
    other, _ = svc.sessions.create_session("demo", robots=2, questions=6, user_model="noisy", seed=10)
    svc.loop.current(other, browser=True)
    assert len(scheduled) == 4  # the page's first question: both possible next queries are computed ahead


@pytest.mark.slow
def test_prefetch_disabled_computes_the_same_session(make_services, tmp_path) -> None:
    on = make_services(tmp_path / "on")
    off = make_services(tmp_path / "off", TOURPREF_PREFETCH="0")
    assert on.prefetch.enabled is True and off.prefetch.enabled is False
    shown = []
    for svc in (on, off):
        sess, _ = svc.sessions.create_session("demo", robots=2, questions=4, user_model="deterministic", seed=2)
        seq = []
        while not (cur := svc.loop.current(sess, browser=True)).done:
            seq.append((cur.query.incumbent_side, cur.query.options))
            wait_idle(svc)
            sess = svc.loop.answer(cur.session, cur.query.id, "B")
            answered_after(svc, cur.query.id, PREFETCH_MIN_THINK_S)
        shown.append(seq)
    assert shown[0] == shown[1] and len(shown[0]) == 4


def test_a_session_with_nothing_to_ask_converges(make_services) -> None:
    svc = make_services()
    one_point = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "Only"},
                "geometry": {"type": "Point", "coordinates": [146.1, -18.0]},
            }
        ],
    }
    row = svc.scenarios.create_scenario(one_point, [146.0, -18.0], name="one", travel="air")
    sess, _ = svc.sessions.create_session(row.id, robots=1, questions=5, user_model="deterministic")
    cur = svc.loop.current(sess)
    assert cur.done and cur.session.status == "converged"
    with pytest.raises(Conflict):
        svc.loop.undo(cur.session)


def test_the_services_share_one_catalog_prefetch_and_each_cache(make_services) -> None:
    """Built once per app, each service holds the very collaborators it calls: one catalog and one prefetch for
    all, and the estimates a study reads are the results' own (one cache and one lock per process)."""
    svc = make_services(TOURPREF_PREFETCH="0")
    assert svc.scenarios.catalog is svc.sessions.catalog is svc.studies.catalog is svc.catalog
    assert svc.scenarios.prefetch is svc.loop.prefetch is svc.prefetch
    for user in (svc.loop, svc.results, svc.admin, svc.studies, svc.views):
        assert user.sessions is svc.sessions
    for user in (svc.sessions, svc.loop, svc.results, svc.studies, svc.views):
        assert user.scenarios is svc.scenarios
    assert svc.admin.results is svc.studies.results is svc.views.results is svc.results
    assert svc.views.loop is svc.loop and svc.views.studies is svc.studies and svc.views.admin is svc.admin
    st = svc.studies.create_study("demo", label="shared", robots=2, questions=3, user_model="noisy")
    sess, _ = svc.studies.join_study(st.id)
    cur = svc.loop.current(sess)
    sess = svc.loop.answer(cur.session, cur.query.id, "A")
    assert len(svc.results._estimates) == 0
    detail = svc.studies.study_detail(st)  # the participant's weights, estimated through the results
    assert list(svc.results._estimates) == [(sess.id, sess.revision)]
    assert detail["sessions"][0]["weights"] == [
        {"region": r["region"], "gamma": r["gamma"], "weight": r["weight"]} for r in svc.results.result(sess)["weights"]
    ]


def test_prefetch_keeps_at_most_one_pair_pending() -> None:
    pf = Prefetch(enabled=True, process=False)  # jobs below are closures: a thread runs them
    release = threading.Event()
    ran: list[str] = []

    def job(name: str):
        def run():
            release.wait(10)
            ran.append(name)

        return run

    try:
        for name in ("a", "b", "c", "d"):
            pf.schedule(name, job(name))
        assert set(pf._futures) == {"a", "b"}  # c and d skipped while a and b are pending
        release.set()
        pf.take("a")
        assert pf.take("c") is None
    finally:
        release.set()
        pf.close()


def test_default_budget_is_twice_the_furthest_vertex_for_every_robot(make_services, tmp_path) -> None:
    """The paper's rule (Section V-A), as listed and as given to a session that names no budget."""
    svc = make_services(tmp_path, TOURPREF_PREFETCH="0")
    row = svc.scenarios.scenario_row("demo")
    furthest = float(svc.catalog.base(row).dist[svc.catalog.base(row).start_nodes[0], : row.n_points].max())
    assert svc.scenarios.scenario_info(row)["default_budget_m"] == round(2.0 * furthest, 1)
    sess, _ = svc.sessions.create_session("demo", robots=3, questions=2, user_model="noisy", seed=1)
    assert sess.budgets == [2.0 * furthest] * 3


def test_a_budget_that_reaches_only_the_nearest_point_starts_a_session(make_services, tmp_path) -> None:
    """The edge of "no robot can reach any observation point": exactly the nearest round trip is enough,
    a millimetre less is refused with the distances named."""
    svc = make_services(tmp_path, TOURPREF_PREFETCH="0")
    scen = svc.catalog.base(svc.scenarios.scenario_row("demo"))
    reach = scen.dist[scen.start_nodes[0], : scen.n_points] + scen.dist[: scen.n_points, scen.end_nodes[0]]
    nearest = float(reach.min())
    sess, _ = svc.sessions.create_session("demo", robots=1, questions=2, user_model="noisy", seed=1, budgets=[nearest])
    assert sess.budgets == [nearest]
    with pytest.raises(BadInput, match=f"nearest one is {nearest / 1000:.1f} km there and back"):
        svc.sessions.create_session("demo", robots=2, questions=2, user_model="noisy", seed=1, budgets=[nearest - 1e-3])


def test_result_importance_is_each_regions_weight_summed_over_decays(make_services, tmp_path) -> None:
    svc = make_services(tmp_path, TOURPREF_PREFETCH="0")
    sess, _ = svc.sessions.create_session("demo", robots=2, questions=3, user_model="noisy", seed=4)
    cur = svc.loop.current(sess)
    sess = svc.loop.answer(sess, cur.query.id, "B")
    res = svc.results.result(sess)
    w = svc.results.weights(sess)
    per_region: dict[int, float] = {}
    for row in res["weights"]:
        per_region[row["region_index"]] = per_region.get(row["region_index"], 0.0) + row["weight"]
    assert [r["importance"] for r in res["importance"]] == pytest.approx(
        [per_region[i] for i in sorted(per_region)], rel=1e-12
    )
    assert sum(r["importance"] for r in res["importance"]) == pytest.approx(float(w.sum()))
    assert len({round(r["importance"], 9) for r in res["importance"]}) > 1  # answers made some regions count more


def test_scenario_list_is_the_rows_and_equals_the_built_scenarios(make_services, tmp_path) -> None:
    """The list reads the stored default budget and decays: the same numbers as the scenarios rebuilt in a
    fresh process, and a row stored without them (before they were kept) gets them on its first listing."""
    svc = make_services(tmp_path, TOURPREF_PREFETCH="0")
    demo = svc.scenarios.scenario_info(svc.scenarios.scenario_row("demo"), detail=True)
    upload = svc.scenarios.create_scenario(
        {"type": "FeatureCollection", "features": demo["regions_geojson"]["features"]},
        demo["depot"],
        name="copy",
        seed=3,
    )
    fresh = make_services(tmp_path, TOURPREF_PREFETCH="0")  # another worker: nothing built or cached yet
    with fresh.factory() as db:  # as a row from before the columns: both empty
        db.execute(update(ScenarioRow).where(ScenarioRow.id == "demo").values(default_budget_m=None, gammas=None))
        db.commit()
    listed = {s["id"]: s for s in (fresh.scenarios.scenario_info(r) for r in fresh.scenarios.list_scenarios())}
    assert fresh.catalog._base.currsize > 0  # the demo row had to be built once
    assert upload.id not in fresh.catalog._base  # the upload's row held everything its listing shows
    for sid in ("demo", upload.id):
        base = fresh.catalog.base(fresh.scenarios.scenario_row(sid))
        assert listed[sid]["default_budget_m"] == round(2.0 * base.furthest_vertex_distances()[0], 1)
        assert listed[sid]["gammas"] == list(base.gammas)
        assert listed[sid]["depot"] == base.starts[0].tolist()
    assert (
        fresh.scenarios.scenario_row("demo").default_budget_m
        == 2.0 * fresh.catalog.base(fresh.scenarios.scenario_row("demo")).furthest_vertex_distances()[0]
    )


def _has_library(key: tuple[bytes, int]) -> bool:
    """In the prefetch process: whether it holds that plan library."""
    from core.learning import library

    return key in library._CACHE


@pytest.mark.slow
def test_a_new_session_plans_its_learner_s_library_before_its_first_question(make_services) -> None:
    from core.learning import bayes, library

    svc = make_services()
    assert svc.prefetch._pool is not None  # the real prefetch process
    sent = []
    send = svc.prefetch._pool.submit
    svc.prefetch._pool.submit = lambda fn, *a: sent.append(fn) or send(fn, *a)
    budget = svc.scenarios.default_budget(svc.scenarios.scenario_row("demo")) * 0.93  # a fleet no other test plans for
    keys = {}
    for method, factor in (("default", 1.0), ("max-regret", 0.97)):
        sess, _ = svc.sessions.create_session(
            "demo", robots=2, budgets=[budget * factor] * 2, questions=3, user_model="noisy", method=method, seed=5
        )
        keys[method] = (library.scenario_key(svc.sessions.scenario_of(sess)), bayes.BAYES_OPTIONS.library)
        if method == "default":
            first = sess
    svc.prefetch._prepare.submit(lambda: None).result(timeout=JOBS_TIMEOUT_S)  # its one thread is past both jobs
    assert keys["default"] in library._CACHE  # planned ahead, before any question was asked
    # ... here, once: the prefetch process is handed the library instead of planning it too
    assert sent == [learning.adopt]
    assert send(_has_library, keys["default"]).result(timeout=JOBS_TIMEOUT_S)
    assert not send(_has_library, keys["max-regret"]).result(timeout=JOBS_TIMEOUT_S)
    jobs = []
    submit = svc.prefetch._prepare.submit
    svc.prefetch._prepare.submit = lambda *a: jobs.append(a) or submit(*a)
    svc.sessions.create_session("demo", robots=2, budgets=[budget] * 2, questions=3, user_model="noisy", seed=6)
    assert jobs == []  # a second session on that fleet (a study's, say) sends nothing again
    assert keys["max-regret"] not in library._CACHE  # the paper's learners need no library
    with svc.factory() as db:
        assert db.scalar(select(func.count()).select_from(QueryRow)) == 0
    cur = svc.loop.current(first)  # and the first question is the one it would have been without the head start
    scen = svc.sessions.scenario_of(first)
    assert cur.query.payload == learning.propose(scen, learning.LearnerState.from_dict(first.state)).to_dict()


def test_an_upload_and_a_study_plan_the_fleet_their_sessions_are_likely_to_ask_for(make_services) -> None:
    """An upload plans the library of a session that asks for nothing but the map (the forms' defaults); a
    study plans its participants' fleet when it is created; the sessions then send nothing again."""
    from app.config import DEFAULT_ROBOTS
    from core.learning import bayes, library

    svc = make_services(TOURPREF_PREFETCH="0")
    jobs = []
    submit = svc.prefetch._prepare.submit
    svc.prefetch._prepare.submit = lambda *a: jobs.append(a) or submit(*a)
    demo = svc.scenarios.scenario_info(svc.scenarios.scenario_row("demo"), detail=True)
    up = svc.scenarios.create_scenario(
        {"type": "FeatureCollection", "features": demo["regions_geojson"]["features"]},
        demo["depot"],
        name="planned ahead",
        seed=101,  # vertices of its own: no other test plans this map
    )
    assert len(jobs) == 1
    submit(lambda: None).result(timeout=JOBS_TIMEOUT_S)  # the prepare thread is past the upload's job

    def planned(robots: int) -> bool:
        c = svc.scenarios.check_settings(up.id, robots=robots, questions=1, user_model="noisy")
        return (library.scenario_key(c.scenario), bayes.BAYES_OPTIONS.library) in library._CACHE

    assert planned(DEFAULT_ROBOTS) and not planned(3)
    svc.sessions.create_session(up.id, robots=DEFAULT_ROBOTS, questions=3, user_model="noisy", seed=1)
    assert len(jobs) == 1  # that session's fleet was planned at the upload
    study = svc.studies.create_study(up.id, label="ahead", robots=3, questions=3, user_model="noisy")
    assert len(jobs) == 2
    submit(lambda: None).result(timeout=JOBS_TIMEOUT_S)
    assert planned(3)
    svc.studies.join_study(study.id)
    assert len(jobs) == 2
