"""app/simulate.py: a simulated scientist answering through the REST API of a real server."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from app.cli import main
from app.simulate import run_session
from tools.local_server import Server

from .conftest import admin_export


@pytest.mark.slow
def test_deterministic_user_never_loses_reward_and_reports_the_final_tours(server: Server) -> None:
    lines: list[str] = []
    out = run_session(
        server.url,
        user_type="s0.5-linear",
        questions=5,
        scenario_id="demo",
        robots=2,
        user_model="deterministic",
        seed=4,
        out=lines.append,
    )
    ratios = out["ratios"]
    assert len(ratios) == out["answered"] + 1 and out["answered"] >= 1
    # Definition 1: the deterministic user keeps whichever option has more reward, so T_curr never gets worse.
    assert all(b >= a - 1e-12 for a, b in pairwise(ratios))
    assert out["final"] == pytest.approx(ratios[-1])
    assert 0 < out["final"] <= 1.5
    assert lines[-1].startswith("final reward ratio")


def test_a_tie_band_user_answers_same_through_the_api(server: Server) -> None:
    """A deterministic user to whom every pair is about the same: every answer is "same", stored as such,
    and T_curr never changes."""
    lines: list[str] = []
    out = run_session(
        server.url,
        user_type="s0.5-linear",
        questions=3,
        user_model="deterministic",
        seed=4,
        tie_band=100.0,
        out=lines.append,
    )
    assert out["answered"] >= 1 and len(set(out["ratios"])) == 1
    answered = [line for line in lines if line.startswith("  answers") and "chose" in line]
    assert len(answered) == out["answered"] and all("chose about the same" in line for line in answered)
    (stored,) = [x for x in admin_export(server)["sessions"] if x["id"] == out["session"]]
    assert [a["choice"] for a in stored["answers"]] == ["same"] * out["answered"]


def test_command_line(server: Server, capsys) -> None:
    assert main(["simulate", "--url", server.url, "--user-type", "s10-step", "--questions", "2", "--seed", "1"]) == 0
    printed = capsys.readouterr().out
    assert "final reward ratio" in printed and "s10-step" in printed
    assert main(["simulate", "--url", server.url, "--scenario", "nope", "--questions", "2"]) == 1
    assert "HTTP 404" in capsys.readouterr().out


def test_unreachable_server_is_a_clear_error(capsys) -> None:
    assert main(["simulate", "--url", "http://127.0.0.1:9", "--questions", "1"]) == 1
    assert "cannot reach" in capsys.readouterr().out


def test_bench_app_prints_its_figures(server: Server, capsys) -> None:
    assert (
        main(
            [
                "bench",
                "app",
                "--url",
                server.url,
                "--scenario",
                "demo",
                "--sessions",
                "1",
                "--answers",
                "3",
                "--think",
                "0",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    for needle in (
        "POST answer + GET next query",
        "median",
        "p95",
        "baseline: core propose alone",
        "question page weight",
        "/vendor/leaflet/leaflet.js",
        "total",
    ):
        assert needle in printed
    total = [line for line in printed.splitlines() if line.strip().startswith("total")][0].split()
    assert int(total[1]) < int(total[2])  # gzip makes the page lighter on the wire
    assert np.isfinite(float(printed.split("median")[1].split("ms")[0]))


@pytest.mark.parametrize(
    ("flags", "named"),
    [(["--form-seconds", "-1"], "--form-seconds"), (["--form-seconds", "nan"], "--form-seconds")],
)
def test_bench_app_bad_flags_are_named_before_any_server_starts(flags, named, capsys) -> None:
    assert main(["bench", "app", *flags]) == 2
    assert named in capsys.readouterr().out


def test_a_user_who_marks_does_so_through_the_api_before_the_first_question(server: Server) -> None:
    lines: list[str] = []
    out = run_session(server.url, user_type="s0.5-step", questions=2, seed=3, marks=3, out=lines.append)
    made = out["marks"]
    assert 1 <= len(made) <= 3 and len({r for r, _ in made}) == len(made)
    assert {word for _, word in made} <= {"matters", "not-of-interest"}
    assert any(line.startswith("  marks: ") for line in lines)
    (stored,) = [x for x in admin_export(server)["sessions"] if x["id"] == out["session"]]
    assert [(e["region"], e["mark"]) for e in stored["mark_events"]] == [(r, w) for r, w in made]
    assert sorted((m["region"], m["mark"]) for m in stored["marks"]) == sorted(made)
    first_answer = min(a["answered_at"] for a in stored["answers"])
    assert all(e["marked_at"] <= first_answer for e in stored["mark_events"])


@pytest.mark.parametrize("value", ["-1", "1.5", "three"])
def test_a_bad_marks_flag_is_named(value: str, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:  # argparse's usage error, as for every flag of the command line
        main(["simulate", "--url", "http://127.0.0.1:9", "--marks", value])
    assert exit_.value.code == 2
    captured = capsys.readouterr()
    assert "--marks" in captured.out + captured.err and value in captured.out + captured.err
