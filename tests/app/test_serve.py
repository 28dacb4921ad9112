"""app/serve.py: ``tourpref serve`` reads the environment when it runs, and only then.

Every test runs the real command line (``python -m app.cli``) in a subprocess with a hermetic environment.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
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


@pytest.mark.slow
def test_serve_reports_every_bad_setting_and_a_bad_port_flag(tmp_path: Path) -> None:
    done = tourpref(["serve"], cli_env(tmp_path, TOURPREF_PORT="70000", TOURPREF_SOLVER="magic"))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("tourpref serve: TOURPREF_") for line in lines)
    assert any("TOURPREF_PORT" in line and "'70000'" in line for line in lines)
    done = tourpref(["serve", "--port", "0"], cli_env(tmp_path))
    assert done.returncode == 2 and done.stderr.strip() == "tourpref serve: --port must be in 1..65535, got 0"


@pytest.mark.slow
def test_serve_listens_where_the_settings_say_and_the_flag_wins(tmp_path: Path) -> None:
    """TOURPREF_PORT is used without --port; with --port the flag wins over the variable."""
    for flag in (False, True):
        port, other = free_port(), free_port()
        env = cli_env(tmp_path / str(flag), TOURPREF_PORT=str(other if flag else port), TOURPREF_HOST="127.0.0.1")
        log = tmp_path / f"serve-{flag}.log"
        with open(log, "w") as out:
            proc = subprocess.Popen(
                [sys.executable, "-m", "app.cli", "serve", *(["--port", str(port)] if flag else [])],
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
