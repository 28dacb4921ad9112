"""Compiled kernels: numba options and the on-disk cache of their machine code, shared by ``core``.

Every kernel is ``njit(**JIT)``: no fast-math (results must not depend on the CPU) and ``cache=True``, so a
restart loads machine code instead of compiling again (:func:`core.planning.warm_up` compiles everything
once, ahead of a server's first question).

numba checks a cached kernel against its own source file only, not against the kernels it calls in other
files, so after an edit of one file a kernel of another could run stale code. The cache therefore lives in a
folder named after a hash of every kernel source file (and the numba and Python versions): any change to
any of them starts a fresh cache. The folder is ``$NUMBA_CACHE_DIR/tourpref-<hash>`` if that variable is
set, else ``core/__pycache__/numba-<hash>`` next to these sources, else (a read-only install) the user's
cache folder.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path
from typing import TypedDict

import numba


class JitOptions(TypedDict):
    """The keyword arguments of ``numba.njit`` that every kernel passes (typed, so ``njit(**JIT)`` checks)."""

    cache: bool
    nogil: bool


#: Options of every kernel.
JIT: JitOptions = {"cache": True, "nogil": True}

_HERE = Path(__file__).resolve().parent
#: The files that define kernels (relative to ``core``); their text decides the cache folder.
KERNEL_SOURCES = (
    "_jit.py",
    "geography/_visibility.py",
    "learning/moves.py",
    "learning/polytope.py",
    "learning/scoring.py",
    "planning/_compiled.py",
    "planning/greedy.py",
    "planning/fleet.py",
    "planning/tour_moves.py",
    "planning/local_search.py",
    "planning/ils.py",
)


def source_hash() -> str:
    h = hashlib.sha256(f"{numba.__version__} {sys.version_info[:2]}".encode())
    for name in KERNEL_SOURCES:
        h.update(name.encode())
        h.update((_HERE / name).read_bytes())
    return h.hexdigest()[:16]


def _writable(path: Path) -> bool:
    # A probe file of this call's own: with one shared name, processes starting together (test workers, a
    # server and its prefetch process) removed each other's probe, judged the folder read-only and compiled
    # every kernel again in the fallback folder.
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def _prune_siblings(path: Path) -> None:
    """Remove the caches of earlier kernel sources next to ``path`` (they can never be used again)."""
    import shutil

    prefix = path.name.rsplit("-", 1)[0] + "-"
    for other in path.parent.glob(prefix + "*"):
        if other != path and other.is_dir():
            shutil.rmtree(other, ignore_errors=True)


def cache_dir() -> Path:
    """Where the kernels' machine code is cached (created if needed)."""
    tag = source_hash()
    user = os.environ.get("NUMBA_CACHE_DIR")
    options = [Path(user) / f"tourpref-{tag}"] if user else []
    options += [
        _HERE / "__pycache__" / f"numba-{tag}",
        Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tourpref" / f"numba-{tag}",
        Path(tempfile.gettempdir()) / f"tourpref-numba-{tag}",
    ]
    for path in options:
        if _writable(path):
            _prune_siblings(path)
            return path
    raise RuntimeError(f"no writable folder for the compiled kernels' cache (tried {', '.join(map(str, options))})")


# Set before any kernel is decorated: numba picks a function's cache folder when it is defined.
numba.config.CACHE_DIR = str(cache_dir())  # type: ignore[attr-defined]  # set from the environment at import; numba's stubs omit it
