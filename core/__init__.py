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

from typing import Any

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


def warm_up() -> None:
    """Compile (or load from the on-disk cache, :mod:`core._jit`) every numba kernel of ``core``, so the first
    question a server answers does not wait for compilation. Tens of seconds on a fresh install, about a
    second once the cache exists."""
    import numpy as np

    from . import planning
    from .geography import water
    from .learning import posterior
    from .learning.polytope import Polytope

    planning.warm_up()
    water.warm_up()
    Polytope(3, [[1.0, -1.0, 0.0]]).sample(2, np.random.default_rng(0), burn=1, thin=1)
    cuts = np.array([[0.2, -0.1, 0.0, -0.05, 0.1, 0.0]])
    posterior.particles("decay", 2, 3, cuts, 20.0, 8, 0, moves=2)
    posterior.particles("simplex", 6, 1, cuts, 20.0, 8, 0, moves=2, shared=None)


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
