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
import time
from collections.abc import Callable
from pathlib import Path

import httpx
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
def test_other_subcommands_never_read_the_serve_settings(tmp_path: Path, cli_in_process, capsys) -> None:
    """Every subcommand's parser is built on each call: a bad TOURPREF_PORT is serve's business only. ``--help``
    in a fresh process (it builds every subcommand's parser, so it imports what they import: a setting read at
    import time would stop it), each subcommand's own help in process."""
    env = cli_env(tmp_path, TOURPREF_PORT="abc", TOURPREF_HOST="")
    done = tourpref(["--help"], env)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "usage:" in done.stdout
    for args in (["experiment", "--help"], ["serve", "--help"]):
        code, calls = cli_in_process(args, TOURPREF_PORT="abc", TOURPREF_HOST="")
        out = capsys.readouterr()
        assert code == 0 and calls == [], (args, out.err)
        assert "Traceback" not in out.err and "usage:" in out.out


@pytest.mark.slow
def test_serve_with_a_bad_port_variable_says_so_in_one_line(tmp_path: Path) -> None:
    done = tourpref(["serve"], cli_env(tmp_path, TOURPREF_PORT="abc"))
    assert done.returncode == 2
    assert done.stderr.strip() == "tourpref serve: TOURPREF_PORT must be an integer in 1..65535, got 'abc'"
    assert "Traceback" not in done.stdout + done.stderr
    assert not (tmp_path / "tourpref.sqlite3").exists()  # it stopped before touching anything


@pytest.fixture
def cli_in_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[..., tuple[object, list[dict]]]:
    """``cli(args, **settings)`` -> (exit code, the keyword arguments uvicorn.run was called with): ``tourpref
    args`` in this process on a hermetic environment, uvicorn's ``run`` recording instead of listening."""
    import uvicorn

    from app.cli import main

    calls: list[dict] = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: calls.append({"app": app, **kw}))

    def cli(args: list[str], **settings: str) -> tuple[object, list[dict]]:
        for k in [k for k in os.environ if k.startswith("TOURPREF_")]:
            monkeypatch.delenv(k)
        for k, v in {"TOURPREF_DATA_DIR": str(tmp_path), **settings}.items():
            monkeypatch.setenv(k, v)
        try:
            return main(args), calls
        except SystemExit as exc:  # argparse's --help and usage errors
            return exc.code, calls

    return cli


@pytest.fixture
def serve_in_process(cli_in_process) -> Callable[..., tuple[object, list[dict]]]:
    """``serve(args, **settings)``: ``tourpref serve args`` through ``cli_in_process``."""
    return lambda args, **settings: cli_in_process(["serve", *args], **settings)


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


@pytest.mark.slow
def test_serve_answers_at_once_with_503_then_serves_once_the_kernels_are_loaded(tmp_path: Path) -> None:
    """The port answers while the kernels load: pages and API say 503 "starting" with Retry-After (static files
    are served), then everything answers as usual. TOURPREF_READY_DELAY holds the window open (the kernels may
    already be in the cache)."""
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    log = tmp_path / "serve.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--port", str(port)],
            cwd=ROOT,
            env=cli_env(tmp_path / "data", TOURPREF_READY_DELAY="10"),
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        first = None
        while first is None:
            assert proc.poll() is None, log.read_text()
            try:
                first = httpx.get(url + "/api/v1/scenarios", timeout=5)
            except httpx.TransportError:
                time.sleep(0.1)
        page = httpx.get(url + "/", timeout=5)
        static = httpx.get(url + "/static/app.css", timeout=5)
        assert first.status_code == 503 and first.headers["Retry-After"].isdigit(), first.text
        assert first.json()["detail"].startswith("TourPref is starting: compiling the planning kernels")
        assert page.status_code == 503 and page.headers["Retry-After"].isdigit()
        assert "TourPref is starting" in page.text and page.headers["content-type"].startswith("text/html")
        assert static.status_code == 200  # files need no kernel
        wait_until_serving(url, proc, 300, log)
        assert httpx.get(url + "/", timeout=30).status_code == 200
        assert "TourPref: ready" in log.read_text()
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
