"""TourPref core: the science of Wilde, Sadeghi & Smith (RA-L 2022), in numpy/scipy only.

Modules follow the paper's concepts:

- :mod:`core.scenario`   depot, regions, observation vertices, fleet, distances, loaders
- :mod:`core.features`   visit counts psi, basis functions r_ij, features phi(T), reward R(T, w)
- :mod:`core.planning`    GTOP solvers (the paper's greedy Algorithm 1, the default local search, an exact MILP)
- :mod:`core.polytope`   the cut polyhedron and its linear programs
- :mod:`core.queries`    query generators registered by name
- :mod:`core.users`      simulated users
- :mod:`core.experiment` the experiment runner

Nothing here imports a web framework or a database: ``app`` depends on ``core``, never the reverse.
"""
