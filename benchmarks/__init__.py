"""Benchmarks: everything that measures TourPref, outside the installed package (not in the wheel).

Two kinds of module live here, side by side:

- ``tourpref bench ...``: :mod:`.cli` builds the subcommands' parser and each subcommand has a module,
  :mod:`.top`, :mod:`.gtop` (``gtop`` and ``exact``), :mod:`.queries`, :mod:`.scale` (the solvers and the
  learners), :mod:`.app_latency` (``bench app``), :mod:`.load` and :mod:`.study` (the web app through real
  HTTP); :mod:`.common` is what they share. The ``tourpref`` console script finds them in a development
  install (``scripts/install``), see :mod:`app.cli`.
- the research scripts behind figures of the docs that no ``tourpref`` command prints, each run as
  ``python -m benchmarks.NAME`` (each has a smoke test in ``tests/test_benchmarks.py``); modules whose name
  starts with ``_`` are what they share.

Figures are printed, never asserted: speed is measured here, not in tests.
"""

#: The modules of ``tourpref bench`` (every other public module here is a research script).
COMMANDS = frozenset({"cli", "common", "top", "gtop", "queries", "scale", "water", "app_latency", "load", "study"})
