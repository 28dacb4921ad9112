"""Developer tooling, outside the installed package (not in the wheel, not in the Docker image).

- :mod:`.local_server`: the real app on uvicorn in a subprocess on a free port, for the tests and benchmarks
  that drive it over HTTP (restart, SIGKILL, worker processes);
- :mod:`.local_postgres`: a throw-away PostgreSQL server (``pg_ctl``) in a temporary folder;
- :mod:`.screenshots`: the docs' pictures of the app's pages (``scripts/screenshots``).

A development install (``scripts/install``) puts the checkout on the venv's path, so these import from any
working directory.
"""
