"""app/serve.py: ``tourpref serve`` reads the environment when it runs, and only then.

The real command line (``python -m app.cli``) runs in a subprocess with a hermetic environment where what a
fresh process does is at stake: reading the environment at import time would break ``--help`` and the one-line
report of a bad port, and a real ``serve`` listens where its flag says. How the settings and flags combine is
checked in process (``app.cli.main`` with uvicorn's ``run`` replaced by a recorder, so nothing listens).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from app.config import ROOT
from tools.local_server import free_port, wait_until_serving


def cli_env(tmp_path: Path, **settings: str) -> dict[str, str]:
    """The outer environment without any TOURPREF_* setting, plus ``settings``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("TOURPREF_")}
    return {**env, "TOURPREF_DATA_DIR": str(tmp_path), **settings}


def tourpref(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.mark.slow
def test_other_subcommands_never_read_the_serve_settings(tmp_path: Path) -> None:
    """Every subcommand's parser is built on each call: a bad TOURPREF_PORT is serve's business only."""
    env = cli_env(tmp_path, TOURPREF_PORT="abc", TOURPREF_HOST="")
    for args in (["experiment", "--help"], ["--help"], ["serve", "--help"]):
        done = tourpref(args, env)
        assert done.returncode == 0, (args, done.stderr)
        assert "Traceback" not in done.stderr and "usage:" in done.stdout


@pytest.mark.slow
def test_serve_with_a_bad_port_variable_says_so_in_one_line(tmp_path: Path) -> None:
    done = tourpref(["serve"], cli_env(tmp_path, TOURPREF_PORT="abc"))
    assert done.returncode == 2
    assert done.stderr.strip() == "tourpref serve: TOURPREF_PORT must be an integer in 1..65535, got 'abc'"
    assert "Traceback" not in done.stdout + done.stderr
    assert not (tmp_path / "tourpref.sqlite3").exists()  # it stopped before touching anything


@pytest.fixture
def serve_in_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[..., tuple[int, list[dict]]]:
    """``serve(args, **settings)`` -> (exit code, the keyword arguments uvicorn.run was called with): ``tourpref
    serve`` in this process on a hermetic environment, uvicorn's ``run`` recording instead of listening."""
    import uvicorn

    from app.cli import main

    calls: list[dict] = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: calls.append({"app": app, **kw}))

    def serve(args: list[str], **settings: str) -> tuple[int, list[dict]]:
        for k in [k for k in os.environ if k.startswith("TOURPREF_")]:
            monkeypatch.delenv(k)
        for k, v in {"TOURPREF_DATA_DIR": str(tmp_path), **settings}.items():
            monkeypatch.setenv(k, v)
        return main(["serve", *args]), calls

    return serve


def test_serve_reports_every_bad_setting_and_a_bad_port_flag(serve_in_process, capsys) -> None:
    code, calls = serve_in_process([], TOURPREF_PORT="70000", TOURPREF_SOLVER="magic")
    out = capsys.readouterr()
    assert code == 2 and calls == [] and "Traceback" not in out.err and out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("tourpref serve: TOURPREF_") for line in lines)
    assert any("TOURPREF_PORT" in line and "'70000'" in line for line in lines)
    code, calls = serve_in_process(["--port", "0"])
    assert code == 2 and calls == []
    assert capsys.readouterr().err.strip() == "tourpref serve: --port must be in 1..65535, got 0"


def test_serve_uses_the_settings_without_flags(serve_in_process, capsys) -> None:
    """Without --host and --port, TOURPREF_HOST and TOURPREF_PORT are where uvicorn is told to listen."""
    port = free_port()
    code, calls = serve_in_process([], TOURPREF_PORT=str(port), TOURPREF_HOST="127.0.0.2")
    assert code == 0 and [(c["host"], c["port"], c["workers"]) for c in calls] == [("127.0.0.2", port, 1)]
    assert calls[0]["app"] == "app.main:create_app_from_env" and calls[0]["factory"] is True
    assert f"TourPref on http://127.0.0.2:{port}" in capsys.readouterr().out


@pytest.mark.slow
def test_serve_listens_where_the_flag_says_over_the_setting(tmp_path: Path) -> None:
    """A real ``tourpref serve --port`` (as the Dockerfile runs it) with TOURPREF_PORT set to another port: it
    listens on the flag's port."""
    port, other = free_port(), free_port()
    env = cli_env(tmp_path, TOURPREF_PORT=str(other), TOURPREF_HOST="127.0.0.1")
    log = tmp_path / "serve.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--port", str(port)],
            cwd=ROOT,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        wait_until_serving(f"http://127.0.0.1:{port}", proc, 300, log)  # a first start compiles the kernels
        assert f"TourPref on http://127.0.0.1:{port}" in log.read_text()
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
