"""The source tree's layout: the wheel holds the product only, ``tourpref bench`` finds the benchmarks in a
development install and says how to get them otherwise, no package imports itself in a circle, and the docs'
links reach the pages and sections they name."""

from __future__ import annotations

import ast
import re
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


#: The docs a reader opens from the repository's front page, and every page they link to.
DOCS = (ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md")))


def test_the_experiments_page_stays_a_guide():
    """docs/experiments.md is the page a newcomer reads (how to run, what the numbers mean, one table per
    scenario); variants, ablations and diagnostics belong in docs/research-notes.md."""
    assert len((ROOT / "docs" / "experiments.md").read_text().splitlines()) <= 400


def _anchors(path: Path) -> set[str]:
    """The heading anchors of a Markdown page as GitHub makes them (lower case, punctuation dropped, spaces to
    hyphens, a repeated heading numbered), headings inside code blocks left out."""
    out: set[str] = set()
    seen: dict[str, int] = {}
    fenced = False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            fenced = not fenced
        heading = re.match(r"#+ (.*)", line)
        if fenced or not heading:
            continue
        slug = re.sub(r"[^\w\- ]", "", heading.group(1).strip().lower()).replace(" ", "-")
        out.add(f"{slug}-{seen[slug]}" if slug in seen else slug)
        seen[slug] = seen.get(slug, 0) + 1
    return out


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_doc_links_point_at_pages_and_sections_that_exist(doc):
    """A section moved from one page to another leaves no link behind to where it was."""
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", doc.read_text()):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        page = (doc.parent / path).resolve() if path else doc
        if not page.exists() or (anchor and page.suffix == ".md" and anchor not in _anchors(page)):
            broken.append(target)
    assert broken == []


def test_every_research_note_with_a_table_names_its_commit():
    """docs/research-notes.md: each note (a ``###`` section) that prints a table says which commit measured it."""
    text = (ROOT / "docs" / "research-notes.md").read_text()
    missing = [
        section.splitlines()[0]
        for section in re.split(r"\n(?=### )", text)[1:]
        if "\n|---" in section and not re.search(r"^Commit: .*`[0-9a-f]{7,40}`", section, re.M)
    ]
    assert missing == []
