"""API contract run: schemathesis against a real uvicorn server, every check, the stateful phase included.

    .venv/bin/python -m benchmarks.contract                          # 150 s, one schemathesis worker
    .venv/bin/python -m benchmarks.contract --split                  # two processes: fuzzing | stateful
    .venv/bin/python -m benchmarks.contract --max-time 600
    .venv/bin/python -m benchmarks.contract --phases examples,coverage --seed 1   # the same cases every run
    .venv/bin/python -m benchmarks.contract --url http://127.0.0.1:8000 --admin-token TOKEN

The server gets a fresh SQLite folder (unless ``--url`` names one already running) and one session with the
most questions a session may have (and a second one that the marks operations mark: a mark replaces the current
question, so marking the first would leave its answers only stale ``query_id``s); their ids and tokens, and the
admin token, go to schemathesis through the
environment that ``tests/contract/schemathesis.toml`` reads, so generated cases reach each operation's own
logic instead of stopping at 401 or 404. The stateful phase walks the schema's OpenAPI links (an upload starts
a session on it, a question is answered with its ``query_id``).

Prints the cases generated, failures and warnings as schemathesis reports them, and from its HAR record the
requests and status classes per operation, so "every operation reached" is a number: an operation counts as
reached when at least one of its requests got a 2xx. ``run_contract`` is also what
``tests/contract/test_contract.py`` runs, with a shorter budget.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "tests" / "contract" / "schemathesis.toml"
SCHEMATHESIS = Path(sys.executable).with_name("schemathesis")

#: The server of a contract run: admin on, no prefetch (the cases are scripts, not people looking at maps), and
#: no rate limits: thousands of creations a minute from one address are the fuzzer's job here (the limits and
#: their documented 429 are tested in tests/app/test_ratelimit.py).
CONTRACT_SERVER_ENV = {
    "TOURPREF_ADMIN_TOKEN": "contract-admin-token",
    "TOURPREF_PREFETCH": "0",
    "TOURPREF_RATE_SESSIONS": "off",
    "TOURPREF_RATE_SCENARIOS": "off",
}


@dataclass
class ContractReport:
    returncode: int
    seconds: float
    cases: int
    failures: int
    errors: int
    warnings: list[str]
    #: operation ("GET /api/v1/...") -> status class ("2xx", "4xx", "5xx") -> requests
    statuses: dict[str, Counter] = field(default_factory=dict)
    output: str = ""

    @property
    def operations(self) -> list[str]:
        return sorted(self.statuses)

    @property
    def unreached(self) -> list[str]:
        return [op for op in self.operations if not self.statuses[op].get("2xx")]

    @property
    def server_errors(self) -> int:
        return sum(c.get("5xx", 0) for c in self.statuses.values())

    def lines(self) -> list[str]:
        out = [
            f"schemathesis: {self.cases} cases in {self.seconds:.0f} s, {self.failures} failures, "
            f"{self.errors} errors, exit code {self.returncode}",
            f"warnings: {', '.join(self.warnings) or 'none'}",
            f"{'operation':<44} {'requests':>8} {'2xx':>6} {'4xx':>6} {'5xx':>4}",
        ]
        for op in self.operations:
            c = self.statuses[op]
            out.append(f"{op:<44} {sum(c.values()):>8} {c.get('2xx', 0):>6} {c.get('4xx', 0):>6} {c.get('5xx', 0):>4}")
        out.append(
            f"operations reached (a 2xx): {len(self.operations) - len(self.unreached)} of {len(self.operations)}"
            + (f"; not reached: {', '.join(self.unreached)}" if self.unreached else "")
        )
        return out


def _operation(method: str, path: str, templates: list[tuple[str, re.Pattern]]) -> str:
    for template, pattern in templates:
        if pattern.fullmatch(path):
            return f"{method} {template}"
    return f"{method} (no such path)"


def har_statuses(har_file: Path, openapi: dict) -> dict[str, Counter]:
    """Requests per documented operation and status class, from a schemathesis HAR report."""
    templates = [
        (p, re.compile(re.sub(r"\{[^}]+\}", "[^/]+", re.escape(p).replace(r"\{", "{").replace(r"\}", "}"))))
        for p in openapi["paths"]
    ]
    documented = {f"{m.upper()} {p}" for p, ops in openapi["paths"].items() for m in ops}
    out: dict[str, Counter] = defaultdict(Counter)
    for entry in json.loads(har_file.read_text())["log"]["entries"]:
        url = httpx.URL(entry["request"]["url"])
        op = _operation(entry["request"]["method"].upper(), url.path, templates)
        if op in documented:  # requests with undocumented methods are schemathesis probing for 405s
            out[op][f"{entry['response']['status'] // 100}xx"] += 1
    return dict(out)


#: The phases of a split run: two schemathesis processes at once against the one server. A process generates
#: cases on one core at most (its worker threads share one interpreter lock), so on a machine with two cores two
#: processes send about twice the cases; each phase then also has the whole time budget to itself.
PHASE_GROUPS = ("examples,coverage,fuzzing", "stateful")


def _parse(text: str) -> tuple[int, int, int, list[str]]:
    """Cases generated, unique failures, errors and warnings from schemathesis' summary."""
    summary = text.split("SUMMARY")[-1]
    cases = re.search(r"(\d+) generated", text)
    failures = re.search(r"(\d+) unique failures?", text)
    errors = re.search(r"(\d+) errors?[, ]", summary)
    warnings = re.findall(r"⚠️\s+([^:\n]+)", summary)
    return (
        int(cases.group(1)) if cases else 0,
        int(failures.group(1)) if failures else 0,
        int(errors.group(1)) if errors else 0,
        [w.strip() for w in warnings],
    )


def run_contract(
    base_url: str,
    admin_token: str,
    *,
    max_time: int,
    workers: int = 1,
    split: bool = False,
    seed: int | None = None,
    extra: list[str] | None = None,
) -> ContractReport:
    """Create the session and the studies the run uses, run schemathesis (``split``: one process per group of
    PHASE_GROUPS, at the same time), and read the summaries and HAR records."""
    created = httpx.post(f"{base_url}/api/v1/sessions", json={"scenario_id": "demo", "questions": 100}, timeout=60)
    created.raise_for_status()
    marked = httpx.post(f"{base_url}/api/v1/sessions", json={"scenario_id": "demo", "questions": 100}, timeout=60)
    marked.raise_for_status()
    # Two studies: one that stays open for every study operation, one that close_study may close.
    studies = []
    for label in ("contract study", "contract study to close"):
        made = httpx.post(
            f"{base_url}/api/v1/studies",
            json={"scenario_id": "demo", "questions": 3, "label": label},
            headers={"Authorization": f"Bearer {admin_token}"},
            timeout=60,
        )
        made.raise_for_status()
        studies.append(made.json()["id"])
    env = {
        **os.environ,
        "CONTRACT_SESSION_ID": created.json()["id"],
        "CONTRACT_SESSION_TOKEN": created.json()["token"],
        "CONTRACT_MARKS_SESSION_ID": marked.json()["id"],
        "CONTRACT_MARKS_SESSION_TOKEN": marked.json()["token"],
        "CONTRACT_ADMIN_TOKEN": admin_token,
        "CONTRACT_STUDY_ID": studies[0],
        "CONTRACT_CLOSING_STUDY_ID": studies[1],
    }
    openapi = httpx.get(f"{base_url}/openapi.json", timeout=60).json()
    groups: tuple[str | None, ...] = PHASE_GROUPS if split else (None,)
    with tempfile.TemporaryDirectory() as reports:
        runs = []
        t0 = time.perf_counter()
        for i, phases in enumerate(groups):
            folder = Path(reports) / str(i)
            folder.mkdir()
            cmd = [
                str(SCHEMATHESIS),
                "--no-color",
                "--config-file",
                str(CONFIG),
                "run",
                f"{base_url}/openapi.json",
                "--checks",
                "all",
                "--max-time",
                str(max_time),
                "--workers",
                str(workers),
                "--report",
                "har",
                "--report-dir",
                str(folder),
                *(["--phases", phases] if phases else []),
                *(["--seed", str(seed)] if seed is not None else []),
                *(extra or []),
            ]
            # cwd: schemathesis keeps a crash cache in its working directory; the temporary folder takes it.
            runs.append(
                (
                    subprocess.Popen(
                        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=folder
                    ),
                    folder,
                    phases,
                )
            )
        outputs = [proc.communicate(timeout=max_time + 600)[0] for proc, _, _ in runs]
        seconds = time.perf_counter() - t0
        statuses: dict[str, Counter] = defaultdict(Counter)
        for _, folder, _ in runs:
            har = next(folder.glob("har-*.json"), None)
            for op, counts in (har_statuses(har, openapi) if har is not None else {}).items():
                statuses[op].update(counts)
    parsed = [_parse(text) for text in outputs]
    text = "\n".join(
        (f"--- phases {phases} ---\n" if phases else "") + out
        for (_, _, phases), out in zip(runs, outputs, strict=True)
    )
    return ContractReport(
        returncode=max(proc.returncode for proc, _, _ in runs),
        seconds=seconds,
        cases=sum(p[0] for p in parsed),
        failures=sum(p[1] for p in parsed),
        errors=sum(p[2] for p in parsed),
        warnings=[w for p in parsed for w in p[3]],
        statuses=dict(statuses),
        output=text,
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.contract", description=__doc__.split("\n\n")[0])
    p.add_argument("--max-time", type=int, default=150, help="schemathesis time budget in seconds (default 150)")
    # One worker: with threads, hypothesis (under Python 3.11) now and then fails with "AST constructor recursion
    # depth mismatch" while describing a strategy, a fault of the tool, not the API; more workers were not faster.
    p.add_argument("--workers", type=int, default=1, help="schemathesis workers (default 1)")
    p.add_argument(
        "--split",
        action="store_true",
        help="two schemathesis processes at once: examples+coverage+fuzzing, and stateful",
    )
    p.add_argument("--seed", type=int, default=None, help="schemathesis seed (default: random)")
    p.add_argument(
        "--phases",
        default=None,
        metavar="LIST",
        help="only these schemathesis phases, e.g. examples,coverage: a finite run, with --seed the same cases on "
        "any machine however loaded (default: every phase, fuzzing and stateful until --max-time)",
    )
    p.add_argument("--url", default=None, help="a running server instead of a fresh one")
    p.add_argument("--admin-token", default=None, help="its admin token (with --url)")
    p.add_argument("--show", action="store_true", help="print schemathesis' own report too")
    args = p.parse_args(argv)
    if args.max_time < 1 or args.workers < 1:
        p.error("--max-time and --workers must be at least 1")
    if args.phases and args.split:
        p.error("--phases and --split are two ways to choose the phases; give one")
    if args.url and not args.admin_token:
        p.error("--url needs --admin-token (the run exercises the admin export too)")
    from tools.local_server import Server

    with tempfile.TemporaryDirectory() as tmp:
        srv = None
        if args.url:
            base, token = args.url.rstrip("/"), args.admin_token
        else:
            srv = Server(Path(tmp), CONTRACT_SERVER_ENV).start(timeout=300)
            base, token = srv.url, CONTRACT_SERVER_ENV["TOURPREF_ADMIN_TOKEN"]
        try:
            report = run_contract(
                base,
                token,
                max_time=args.max_time,
                workers=args.workers,
                split=args.split,
                seed=args.seed,
                extra=None if args.phases is None else ["--phases", args.phases],
            )
        finally:
            if srv is not None:
                srv.stop()
    if args.show or report.errors or report.failures:
        print(report.output)
    for line in report.lines():
        print(line)
    ok = report.returncode == 0 and report.failures == 0 and not report.unreached and report.server_errors == 0
    print("contract:", "OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
