"""Load, the small version of ``tourpref bench load``: 10 users x 5 questions in parallel.

Through a real uvicorn server (one worker process, and two) on SQLite and on PostgreSQL: no 5xx, every acknowledged
answer stored exactly once (counted in the database), and every session's learned weights identical to a replay of
its answers through ``core`` alone. The figures (throughput, latency percentiles) are the benchmark's job, not
asserted.
"""

from __future__ import annotations

import contextlib

import httpx
import pytest

from benchmarks.load import run_load, verify

from .conftest import Backend

USERS, QUESTIONS = 10, 5


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_parallel_users_store_every_answer_once_and_match_core(backend: Backend, make_server, workers: int) -> None:
    srv = make_server(backend, workers=workers)
    report = run_load(srv.url, USERS, QUESTIONS, user_model="noisy", seed=7)
    assert report.server_errors == 0, report.statuses
    assert [r.error for r in report.runs] == [None] * USERS
    detail = httpx.get(f"{srv.url}/api/v1/scenarios/demo").json()
    verdict = verify(report, backend.url, detail)
    assert verdict.problems == []
    assert verdict.sessions == USERS
    # Every user answered until its session ended (done, or converged early with core agreeing).
    assert all(r.final["status"] in ("done", "converged") for r in report.runs)
    assert verdict.answers_stored == verdict.answers_acknowledged == sum(len(r.answered) for r in report.runs) > 0
    assert backend.scalar("SELECT count(*) FROM answers") == verdict.answers_stored
    assert backend.scalar("SELECT count(*) FROM sessions") == USERS
    assert backend.scalar("SELECT count(DISTINCT query_id) FROM answers") == verdict.answers_stored


@pytest.mark.slow
def test_bench_load_command_runs_and_checks_its_answers(capsys) -> None:
    """``tourpref bench load`` as a reader of docs/reliability.md runs it: its own server (a real one, in a
    subprocess), its verdict last. The command itself runs in this process (``app.cli.main``)."""
    from app.cli import main

    assert main(["bench", "load", "--users", "2", "--questions", "2"]) == 0
    out = capsys.readouterr().out
    assert "stored answers: " in out and out.rstrip().endswith("OK")


def test_bench_load_rejects_url_without_database_url(capsys) -> None:
    from app.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["bench", "load", "--url", "http://127.0.0.1:9"])
    assert exc.value.code == 2 and "--url needs --database-url" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["app", "load"])
def test_green_zones_without_the_data_file_stop_with_a_sentence_before_any_server(
    command: str, monkeypatch, capsys, tmp_path
) -> None:
    import core.io.geojson
    from app.cli import main

    missing = tmp_path / "green_zones.geojson"
    monkeypatch.setattr(core.io.geojson, "GREEN_ZONES", missing)
    started = []
    monkeypatch.setattr("tools.local_server.Server.start", lambda self, *a, **k: started.append(self))
    with pytest.raises(SystemExit) if command == "load" else contextlib.nullcontext():
        rc = main(["bench", command, "--green-zones", "3"])
        assert rc == 2
    out = capsys.readouterr()
    assert f"--green-zones needs the GBR Green Zones file, which is not at {missing}" in out.out + out.err
    assert "Traceback" not in out.out + out.err and started == []
