"""Reader for the team orienteering problem (TOP) instances of Chao, Golden & Wasil (EJOR 88, 1996).

A TOP instance is the modular special case of GTOP (paper Section II): every location is worth its score
once, whichever robot visits it. It maps onto a :class:`~core.scenario.Scenario` as follows:

- planar, Euclidean distances (not rounded), one robot per path, every budget ``tmax``;
- the FIRST vertex of the file is the start depot and the LAST the end depot (they differ in Chao's sets);
- every other vertex is a location and its own region, with feature weight = its score;
- the decay set is ``Gamma = (0.0,)``: a region's first visit earns its weight, any further visit nothing.

Why ``gamma = 0`` and not the modular ``gamma = 1``: in GTOP two robots visiting the same location visit two
distinct vertices, both of which count in ``psi``. With ``gamma = 1`` a fleet could collect a
score twice; the step function ``gamma = 0`` makes the second visit worth nothing, which is TOP's rule that a
score counts once across the fleet. Solvers then never keep a second visit (it has zero marginal reward).

Location ``v`` of the scenario is vertex ``v + 1`` of the file; :func:`file_route` converts a tour back to
file indices with the start and end included, the form the benchmark reports.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..scenario import Region, Scenario, ScenarioError

#: Chao's file names: ``p<set>.<vehicles>.<budget letter>.txt``.
NAME_RE = re.compile(r"^p(\d+)\.(\d+)\.([a-z]+)\.txt$")


def read_instance(path: str | Path) -> Scenario:
    """Read one Chao TOP file (``n N``, ``m M``, ``tmax T``, then ``x y score`` per vertex).

    Raises :class:`~core.scenario.ScenarioError` naming the file and line of anything malformed.
    """
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: no such TOP instance file")
    lines = [(i + 1, ln.split()) for i, ln in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines())]
    lines = [(i, f) for i, f in lines if f]
    header: dict[str, float] = {}
    for key in ("n", "m", "tmax"):
        if not lines:
            raise ScenarioError(f"{p}: missing header line '{key} <value>'")
        lineno, fields = lines.pop(0)
        if len(fields) != 2 or fields[0] != key:
            raise ScenarioError(f"{p}, line {lineno}: expected '{key} <value>', got {' '.join(fields)!r}")
        header[key] = _number(fields[1], p, lineno, key)
    n, m, tmax = header["n"], header["m"], header["tmax"]
    if n != int(n) or n < 3:
        raise ScenarioError(f"{p}: n must be an integer >= 3 (start, end and at least one vertex), got {n:g}")
    if m != int(m) or m < 1:
        raise ScenarioError(f"{p}: m must be an integer >= 1, got {m:g}")
    if tmax < 0:
        raise ScenarioError(f"{p}: tmax must be >= 0, got {tmax:g}")
    if len(lines) != int(n):
        raise ScenarioError(f"{p}: header says n {int(n)} but {len(lines)} vertex lines follow")
    data = np.empty((int(n), 3))
    for row, (lineno, fields) in enumerate(lines):
        if len(fields) != 3:
            raise ScenarioError(f"{p}, line {lineno}: expected 'x y score', got {' '.join(fields)!r}")
        data[row] = [_number(f, p, lineno, label) for f, label in zip(fields, ("x", "y", "score"), strict=True)]
    if np.any(data[:, 2] < 0):
        raise ScenarioError(f"{p}: scores must be >= 0")
    inner = data[1:-1]
    L = len(inner)
    return Scenario(
        name=p.stem,
        regions=tuple(Region(name=f"vertex {v + 1}") for v in range(L)),
        points=inner[:, :2],
        point_region=np.arange(L),
        starts=data[0, :2],
        ends=data[-1, :2],
        budgets=np.full(int(m), tmax),
        access=np.ones((int(m), L), dtype=bool),
        gammas=(0.0,),
        geographic=False,
        metadata={
            "source": f"Chao, Golden & Wasil (1996) TOP instance {p.name}",
            "file": str(p),
            "scores": inner[:, 2].tolist(),
            "start_score": float(data[0, 2]),
            "end_score": float(data[-1, 2]),
        },
    )


def weights(scenario: Scenario) -> np.ndarray:
    """The instance's feature weights: one per region (location) = its score, for ``Gamma = (0.0,)``."""
    try:
        return np.asarray(scenario.metadata["scores"], dtype=float)
    except KeyError:
        raise ScenarioError(f"{scenario.name}: not a TOP instance (no scores in its metadata)") from None


def load(path: str | Path) -> tuple[Scenario, np.ndarray]:
    """``(scenario, weights)`` of one TOP file."""
    scen = read_instance(path)
    return scen, weights(scen)


def file_route(scenario: Scenario, tour: np.ndarray) -> list[int]:
    """A tour as vertex indices of the file: start ``0``, the locations ``v + 1``, end ``N - 1``."""
    return [0, *(int(v) + 1 for v in tour), scenario.n_points + 1]


def score(scenario: Scenario, tours: list[np.ndarray]) -> float:
    """TOP objective: the sum of the scores of the distinct locations the fleet visits."""
    seen = np.unique(np.concatenate([np.asarray(t, dtype=np.int64) for t in tours])) if tours else np.empty(0, int)
    return float(weights(scenario)[seen].sum())


def read_reference(path: str | Path) -> dict[str, float]:
    """Best-known values, one ``<file name> <value>`` per line (``chao_bks.txt``); ``#`` starts a comment."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: no such reference file")
    out: dict[str, float] = {}
    for lineno, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        fields = line.split("#", 1)[0].split()
        if not fields:
            continue
        if len(fields) != 2:
            raise ScenarioError(f"{p}, line {lineno}: expected '<instance name> <value>', got {line.strip()!r}")
        out[fields[0]] = _number(fields[1], p, lineno, "value")
    if not out:
        raise ScenarioError(f"{p}: no reference values in the file")
    return out


def instance_key(path: str | Path) -> tuple[int, int, str] | None:
    """``(set, vehicles, letter)`` parsed from a Chao file name, or ``None`` for another name."""
    mt = NAME_RE.match(Path(path).name)
    return (int(mt.group(1)), int(mt.group(2)), mt.group(3)) if mt else None


def _number(text: str, path: Path, lineno: int, label: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ScenarioError(f"{path}, line {lineno}: {label} {text!r} is not a number") from None
    if not np.isfinite(x):
        raise ScenarioError(f"{path}, line {lineno}: {label} must be finite, got {text!r}")
    return x
