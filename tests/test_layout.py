"""The source tree's layout: the wheel holds the product only, ``tourpref bench`` finds the benchmarks in a
development install and says how to get them otherwise, and no package imports itself in a circle."""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from app import cli

ROOT = Path(__file__).resolve().parents[1]
#: The project's own top-level packages: the product (core, app), the tooling and the benchmarks.
PACKAGES = ("core", "app", "tools", "benchmarks")


@pytest.mark.slow
def test_the_wheel_holds_the_product_only(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("tourpref-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"core", "app"}
    assert "core/data/gbr_cairns_townsville_17.geojson" in names and "app/main.py" in names
    tooling = ("local_server", "local_postgres", "screenshots", "bench", "load", "simulate_")
    assert not [n for n in names if any(Path(n).stem.startswith(t) for t in tooling)]


def test_tourpref_bench_runs_from_a_development_install():
    """scripts/install puts the checkout on the venv's path: the console script, from another folder, lists
    every benchmark."""
    tourpref = Path(sys.executable).with_name("tourpref")
    out = subprocess.run([tourpref, "bench", "--help"], cwd="/", capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for name in ("top", "gtop", "queries", "exact", "scale", "app", "load", "study"):
        assert f"    {name} " in out.stdout


def test_tourpref_bench_without_the_benchmarks_says_how_to_get_them(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "benchmarks.cli", None)  # as in an installed wheel: not importable
    assert cli.main(["bench", "top", "somewhere"]) == 2
    assert "scripts/install test,bench" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # the other commands are unaffected
        cli.main(["serve", "--help"])
    assert exc.value.code == 0


def _imports(path: Path, module: str, modules: set[str]) -> set[str]:
    """The project modules ``module`` (at ``path``) imports anywhere in its body, functions included; not the
    imports of an ``if TYPE_CHECKING:`` block, which never run. ``from pkg import name`` imports the module
    ``pkg.name`` when there is one, else ``pkg``."""
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    skip = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for child in node.body
        for n in ast.walk(child)
    }
    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
    return {m for m in out if m in modules}


def _graph() -> dict[str, set[str]]:
    files = {}
    for top in PACKAGES:
        for path in (ROOT / top).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            files[".".join(parts)] = path
    return {m: _imports(p, m, set(files)) - {m} for m, p in files.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


@pytest.mark.parametrize("scope", ["core", "core.learning", "benchmarks", "tools", "app.services"])
def test_no_import_circle(scope):
    """No module of ``scope`` reaches itself through imports (a package's ``__init__`` importing its own
    modules, which import their siblings, is no circle: a module's import of a sibling names the sibling)."""
    graph = _graph()
    found = [c for c in _cycles(graph) if any(m == scope or m.startswith(scope + ".") for m in c)]
    assert found == []
