"""The notebook API: the few names a researcher needs, flat under ``core`` (``import core``; docs/notebook.md).

- scenarios: :func:`from_geojson` (regions in a GeoJSON file or mapping), the built-ins :func:`demo` and
  :func:`gbr17`, :func:`synthetic` (the paper's random discs);
- planning: :func:`solve` (GTOP for weights ``w``, a :class:`Plan`);
- a learning session, as plain data: :func:`start`, :func:`propose`, :func:`record`, :func:`estimate`
  (the contract of :mod:`core.learning`);
- simulated people: :func:`person` (hidden weights of one of :data:`USER_KINDS`), :class:`BoltzmannUser`,
  :class:`DeterministicUser`;
- :func:`simulate`: a whole simulated session in one call, its trace and the reward ratio after every answer.

Everything else stays where it is (``core.planning``, ``core.learning``, ``core.experiments``); these are the
same objects, not copies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .experiments.trial import Step, answer_steps
from .features import features
from .io.geojson import demo, from_geojson, gbr17
from .learning import QUERY_SOLVER, LearnerState, Query, estimate, propose, record, start
from .planning import Plan, solve
from .scenario import Scenario, synthetic
from .users import SAME, USER_KINDS, BoltzmannUser, DeterministicUser, user_weights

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
    "person",
    "propose",
    "record",
    "simulate",
    "solve",
    "start",
    "synthetic",
]


def person(scenario: Scenario, kind: str = "s0.5-linear", seed: int = 0) -> np.ndarray:
    """The hidden weights ``w*`` of a simulated person of ``kind`` (:data:`USER_KINDS`: the paper's 8 user
    types and three kinds outside its design), drawn from ``seed``."""
    return user_weights(scenario, kind, np.random.default_rng(seed))


@dataclass(frozen=True)
class SimulatedSession:
    """What :func:`simulate` returns."""

    #: The best tours for the person's weights (``T*``, planned with the ``default`` solver).
    tstar: Plan
    #: Every question: the query, the person's answer and the learner state after it (the last one ``converged``
    #: when the learner had nothing left to ask).
    steps: list[Step]
    #: ``R(T_curr, w*) / R(T*, w*)`` before the first answer (index 0) and after each answer.
    ratios: list[float]
    #: The learner state at the end (``state.current`` is the session's answer, ``T_curr``).
    state: LearnerState

    @property
    def ratio(self) -> float:
        """The reward ratio at the end of the session."""
        return self.ratios[-1]


def simulate(
    scenario: Scenario,
    w_star: np.ndarray | None = None,
    *,
    user: Any = None,
    answers: int = 20,
    method: str = "default",
    seed: int = 0,
    solver: str = QUERY_SOLVER,
    marks: Sequence[tuple[int, str]] = (),
) -> SimulatedSession:
    """A simulated person answers ``answers`` questions of ``method``'s learner: the same loop as the
    experiments (:func:`core.experiments.trial.answer_steps`). The person is ``user`` (anything with
    ``choose(phi_current, phi_new)`` and ``w_star``) or, given only ``w_star``, a Boltzmann user with those
    weights and ``seed``; the learner's seed is ``seed`` too. ``marks``: ``(region, "matters" |
    "not-of-interest")`` the person says before the first question (e.g. :func:`core.users.choose_marks`)."""
    if user is None:
        if w_star is None:
            raise ValueError("simulate needs the person's weights w_star or a user")
        user = BoltzmannUser(np.asarray(w_star, dtype=float), seed=seed)
    w = np.asarray(user.w_star, dtype=float)
    tstar = solve(scenario, w, solver="default", seed=0)
    r_star = float(tstar.reward)
    state = start(scenario, method=method, seed=seed, solver=solver)
    ratios = [float(features(scenario, state.tours()) @ w) / r_star]
    steps = []
    for step in answer_steps(scenario, state, user, answers, marks={1: list(marks)} if marks else None):
        steps.append(step)
        if step.converged:
            break
        state = step.state
        ratios.append(float(features(scenario, state.tours()) @ w) / r_star)
    return SimulatedSession(tstar, steps, ratios, state)
