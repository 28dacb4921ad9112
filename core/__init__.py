"""TourPref core: the science of Wilde, Sadeghi & Smith (RA-L 2022), in numpy/scipy with numba kernels.

Modules follow the paper's concepts:

- :mod:`core.scenario`    depot, regions, observation vertices, fleet, distances, synthetic scenarios
- :mod:`core.geography`   the shoreline and routes over water that keep clear of it
- :mod:`core.io`          scenarios read from files: GeoJSON regions and the built-in scenarios, Chao TOP instances
- :mod:`core.features`    visit counts psi, basis functions r_ij, features phi(T)
- :mod:`core.planning`    GTOP solvers (the paper's greedy Algorithm 1, the default local search, an exact MILP)
- :mod:`core.learning`    the learning loop and its learners registered by name: the cut polyhedron, the
  paper's learners, the default learner's Bayesian posterior, the richer-input baselines
- :mod:`core.users`       simulated users
- :mod:`core.experiments` the experiment runner (the benchmarks live outside the package, in ``benchmarks/``)

The notebook API is flat, here: ``core.demo()``, ``core.solve(...)``, ``core.start/propose/record/estimate``,
``core.person(...)``, ``core.simulate(...)`` and the rest of :data:`core.api.__all__` (docs/notebook.md). They
are loaded on first use, so ``import core`` stays cheap (no numba, no numpy) for the command line and the app.

Nothing here imports a web framework or a database: ``app`` depends on ``core``, never the reverse.
"""

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: The folder that holds the ``core`` package (its child processes import it from there).
_ROOT = str(Path(__file__).resolve().parent.parent)

#: The notebook API (:mod:`core.api`), loaded on first access.
__all__ = [
    "SAME",
    "USER_KINDS",
    "BoltzmannUser",
    "DeterministicUser",
    "LearnerState",
    "Plan",
    "Query",
    "Scenario",
    "SimulatedSession",
    "demo",
    "estimate",
    "from_geojson",
    "gbr17",
    "one_blas_thread",
    "person",
    "propose",
    "record",
    "simulate",
    "solve",
    "start",
    "synthetic",
    "warm_up",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'core' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


#: The parts of :func:`warm_up`, longest first (on a fresh install about 50, 17 and 11 s of one core): each
#: compiles the kernels of files of its own, so they compile side by side in processes of their own.
WARM_PARTS = ("planning", "water", "learning")

#: Seconds between two calls of :func:`warm_up`'s ``progress`` while it compiles.
PROGRESS_EVERY_S = 5.0


def warm_up(processes: int = 1, progress: Callable[[float], None] | None = None) -> None:
    """Compile (or load from the on-disk cache, :mod:`core._jit`) every numba kernel of ``core``, so the first
    question a server answers does not wait for compilation. Tens of seconds on a fresh install, about a
    second once the cache exists.

    The first call on a fresh cache compiles under a file lock in the cache folder, then marks the cache
    complete: processes starting together (a server's workers, its prefetch process, test workers) compile
    once, the others wait and load the machine code. With ``processes`` > 1 the :data:`WARM_PARTS` compile in
    that many processes of their own side by side (each writes its kernels to the cache), and this process
    then loads them. ``progress(seconds so far)`` is called every :data:`PROGRESS_EVERY_S` while this process
    compiles (never while it only waits or loads)."""
    folder = _cache_folder()
    done = folder / "complete"
    if not done.exists():
        with _exclusive(folder / "compile.lock"):
            if not done.exists():
                _compile(processes, progress)
                done.touch()
    for part in WARM_PARTS:
        _warm_part(part)  # loads the machine code (or compiles what the cache lacks, as before the marker)


def kernels_cached() -> bool:
    """Whether :func:`warm_up` has completed on the cache folder of these kernel sources: then it only loads
    the machine code (about a second) instead of compiling."""
    return (_cache_folder() / "complete").exists()


def _cache_folder() -> Path:
    from . import _jit  # sets numba's cache folder (one per hash of the kernel sources) when first imported

    return Path(_jit.numba.config.CACHE_DIR)  # type: ignore[attr-defined]  # numba's stubs omit it


def warm_processes() -> int:
    """Processes for :func:`warm_up` on this machine: one per usable core, at most one per part."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, len(WARM_PARTS)))


@contextmanager
def _exclusive(path: Path) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # no fcntl (Windows): each process compiles what it lacks, as numba alone would
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # released by the system too if this process dies
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _compile(processes: int, progress: Callable[[float], None] | None) -> None:
    import subprocess
    import sys
    import threading
    import time

    t0 = time.monotonic()
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(PROGRESS_EVERY_S):
            if progress is not None:
                progress(time.monotonic() - t0)

    ticker = threading.Thread(target=tick, name="tourpref-compile-progress", daemon=True)
    ticker.start()
    try:
        if processes <= 1:
            for part in WARM_PARTS:
                _warm_part(part)
            return
        # Plain child processes (not a pool): a server stopped meanwhile never waits for them at exit.
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [_ROOT, os.environ.get("PYTHONPATH")]))}
        pending = list(WARM_PARTS)
        running: list[tuple[str, subprocess.Popen]] = []
        while pending or running:
            while pending and len(running) < processes:
                part = pending.pop(0)
                code = f"import core; core._warm_part({part!r})"
                running.append((part, subprocess.Popen([sys.executable, "-c", code], env=env)))
            time.sleep(0.1)
            for part, proc in list(running):
                if proc.poll() is not None:
                    running.remove((part, proc))
                    if proc.returncode != 0:
                        for _, other in running:
                            other.kill()
                        raise RuntimeError(f"compiling the {part} kernels failed (exit {proc.returncode})")
    finally:
        stop.set()


def _warm_part(part: str) -> None:
    """Run one part of :data:`WARM_PARTS` on tiny inputs, compiling (or loading) its kernels."""
    import numpy as np

    if part == "planning":
        from . import planning

        planning.warm_up()
    elif part == "water":
        from .geography import water

        water.warm_up()
    elif part == "learning":
        from .learning import posterior, scoring
        from .learning.polytope import Polytope

        Polytope(3, [[1.0, -1.0, 0.0]]).sample(2, np.random.default_rng(0), burn=1, thin=1)
        cuts = np.array([[0.2, -0.1, 0.0, -0.05, 0.1, 0.0]])
        posterior.particles("decay", 2, 3, cuts, 20.0, 8, 0, moves=2)
        posterior.particles("simplex", 6, 1, cuts, 20.0, 8, 0, moves=2, shared=None)
        scoring.warm_up()
    else:
        raise ValueError(f"no warm-up part {part!r} (one of {WARM_PARTS})")


def one_blas_thread() -> None:
    """Limit numpy's BLAS to one thread in this process.

    A query multiplies matrices of a few hundred rows, where extra BLAS threads only spin: they add CPU time
    without shortening the question and take the core that a concurrent request or another experiment worker
    needs (docs/research-notes.md, "Speed"). Servers, experiment workers and the command line call this; a
    library user keeps numpy's own setting.
    """
    import os

    # BLAS libraries loaded from now on (numpy's, scipy's) read the variable; those loaded already are limited.
    for var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    import numpy  # loads numpy's BLAS, so that the limit below reaches it
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    del numpy
