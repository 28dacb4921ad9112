"""The kernel cache (core/_jit.py): its folder follows every kernel source, so no kernel runs stale code."""

from __future__ import annotations

import multiprocessing
import shutil
from pathlib import Path

import pytest

import core
from core import _jit


def test_the_cache_folder_changes_with_any_kernel_source(tmp_path, monkeypatch):
    copy = tmp_path / "core"
    for name in _jit.KERNEL_SOURCES:
        (copy / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(core.__file__).parent / name, copy / name)
    monkeypatch.setattr(_jit, "_HERE", copy)
    before = _jit.source_hash()
    assert before == _jit.source_hash()
    for name in _jit.KERNEL_SOURCES:
        f = copy / name
        text = f.read_text()
        f.write_text(text + "\n# edited\n")
        assert _jit.source_hash() != before, name  # an edit of any one kernel file starts a new cache
        f.write_text(text)
    assert _jit.source_hash() == before


def test_the_cache_folder_is_writable_and_named_after_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    path = _jit.cache_dir()
    assert path == tmp_path / f"tourpref-{_jit.source_hash()}" and path.is_dir()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "file"))
    (tmp_path / "file").write_text("not a folder")
    assert _jit.cache_dir().name.startswith("numba-")  # falls back next to the sources or the user's cache


def _read_only_verdicts(folder: str) -> int:
    return sum(not _jit._writable(Path(folder)) for _ in range(200))


@pytest.mark.slow
def test_processes_probing_the_cache_folder_together_all_find_it_writable(tmp_path):
    # Test workers, servers and prefetch processes start together and each picks the cache folder: a false
    # "read-only" sends one to a fallback folder where it compiles every kernel again (a minute under load).
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        verdicts = pool.map(_read_only_verdicts, [str(tmp_path)] * 8)
    assert sum(verdicts) == 0
    assert list(tmp_path.iterdir()) == []  # every probe removed
