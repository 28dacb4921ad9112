"""Simulated users and the user design of the paper's Section V-A.

Public API::

    w_star = design_weights(scenario, sigma, p, rng)     # hidden weights of one simulated user
    USER_TYPES                                           # the 8 (sigma, p) settings, named "s0.5-uniform", ...
    w_star = user_weights(scenario, kind, rng)           # any kind of USER_KINDS: the 8 types, or people
                                                         # outside the design: "focused", "dense", "two-decays"
    user = DeterministicUser(w_star) | BoltzmannUser(w_star, beta=20, seed=...)
    user.choose(phi_current, phi_new) -> 0 (keeps T_curr), 1 (prefers T_new) or SAME ("about the same")
    BoltzmannUser.probability(phi_1, phi_2, w, beta)      # P(choose T_1), Definition 2 of the paper
    answer_probabilities(gain, beta, band)              # P(new), P(current), P(same): the tie model
    choose_marks(scenario, w_star, k, rng, wrong=0.25)   # the regions a person marks, and how

Both users answer "about the same" (:data:`SAME`) only with ``band > 0`` (a user-type option; 0, the paper's
forced choice, by default): the deterministic one when the two rewards are within ``band`` of each other, the
noisy one by the Rao-Kupper model of :func:`answer_probabilities`.

Every draw comes from a ``numpy.random.Generator`` seeded by the caller, so a trial is reproducible.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import expit

from .scenario import Scenario

#: The paper's noisy-user expertise (Section V-A).
BETA = 20.0
#: The answer "about the same" (besides 0: keeps T_curr, 1: prefers T_new).
SAME = 2

#: The decay preference vectors p over Gamma = (0.001, 0.5, 1) and their names.
DECAY_PRIORS: dict[str, tuple[float, float, float]] = {
    "uniform": (1 / 3, 1 / 3, 1 / 3),
    "step": (0.7, 0.2, 0.1),
    "linear": (0.1, 0.2, 0.7),
    "submodular": (0.2, 0.7, 0.1),
}
#: Standard deviations of the distance-correlated region weight.
SIGMAS: tuple[float, ...] = (0.5, 10.0)


@dataclass(frozen=True)
class UserType:
    """One of the 8 user settings: weight noise ``sigma`` and decay probabilities ``p``."""

    name: str
    sigma: float
    p: tuple[float, float, float]


USER_TYPES: dict[str, UserType] = {
    f"s{s:g}-{pname}": UserType(f"s{s:g}-{pname}", s, p) for s in SIGMAS for pname, p in DECAY_PRIORS.items()
}


def region_distances(scenario: Scenario) -> np.ndarray:
    """``d_i``: depot-to-region-centre distance divided by the largest one (so ``d`` lies in [0, 1]).

    With robots starting at different points, a region's distance is from the start nearest to it."""
    centres = scenario.region_centres()
    # Distances through the scenario's own metric (haversine or Euclidean) from the start depots.
    from .scenario import distance_matrix

    nodes = np.vstack([centres, scenario.starts])
    n = len(centres)
    d = distance_matrix(nodes, geographic=scenario.geographic)[:n, n:].min(axis=1)
    top = d.max()
    return d / top if top > 0 else np.zeros_like(d)


def design_weights(scenario: Scenario, sigma: float, p: ArrayLike, rng: np.random.Generator) -> np.ndarray:
    """Hidden weights ``w*`` of the paper's design: region weight ``|N(d_i^2, sigma)|``, one decay per region drawn
    with probabilities ``p``, zero on the region's other decays, normalised to sum 1."""
    probs = np.asarray(p, dtype=float)
    G = len(scenario.gammas)
    if probs.shape != (G,) or np.any(probs < 0) or not np.isclose(probs.sum(), 1.0):
        raise ValueError(f"p must be {G} probabilities summing to 1, got {probs.tolist()}")
    d = region_distances(scenario)
    region_w = np.abs(rng.normal(d**2, sigma))
    decay = rng.choice(G, size=scenario.n_regions, p=probs)
    table = np.zeros((scenario.n_regions, G))
    table[np.arange(scenario.n_regions), decay] = region_w
    w = table.reshape(-1)
    s = w.sum()
    return w / s if s > 0 else np.full(w.size, 1.0 / w.size)


def focused_weights(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """A focused scientist: 2 to 5 regions (at least one fewer than the map has) chosen uniformly, whatever their
    distance, carry all the value, their shares uniform on the simplex; each of them mixes the decays in its own
    proportions (uniform on the simplex of Gamma). Every other weight is 0."""
    R, G = scenario.n_regions, len(scenario.gammas)
    k = int(rng.integers(2, max(2, min(5, R - 1)) + 1)) if R > 2 else R
    chosen = rng.choice(R, size=k, replace=False)
    table = np.zeros((R, G))
    table[chosen] = rng.dirichlet(np.ones(k))[:, None] * rng.dirichlet(np.ones(G), size=k)
    return table.reshape(-1) / table.sum()


def dense_weights(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """A dense user: ``w*`` uniform on the simplex of all ``n |Gamma|`` basis functions, so every region mixes
    every decay."""
    return rng.dirichlet(np.ones(scenario.n_features))


def two_decay_weights(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """A two-decay user: the design's weights (sigma = 10, uniform decay probabilities) with each region's weight
    split evenly over its drawn decay and one other decay drawn uniformly."""
    G = len(scenario.gammas)
    w = design_weights(scenario, 10.0, np.full(G, 1.0 / G), rng).reshape(scenario.n_regions, G)
    for row in w:
        j = int(row.argmax())
        other = (j + 1 + int(rng.integers(G - 1))) % G
        row[j], row[other] = row[j] / 2, row[j] / 2
    return w.reshape(-1) / w.sum()


#: People outside the paper's user design, by name.
OFF_DESIGN = {"focused": focused_weights, "dense": dense_weights, "two-decays": two_decay_weights}
#: Every kind of simulated person: the 8 design types first (their order fixes the experiments' seed streams).
USER_KINDS: tuple[str, ...] = tuple(USER_TYPES) + tuple(OFF_DESIGN)


def user_weights(scenario: Scenario, kind: str, rng: np.random.Generator) -> np.ndarray:
    """Hidden weights ``w*`` of one simulated person of ``kind`` (one of :data:`USER_KINDS`)."""
    if kind in USER_TYPES:
        ut = USER_TYPES[kind]
        return design_weights(scenario, ut.sigma, ut.p, rng)
    if kind in OFF_DESIGN:
        return OFF_DESIGN[kind](scenario, rng)
    raise ValueError(f"unknown user kind {kind!r}; choose from {', '.join(USER_KINDS)}")


def decays_of(scenario: Scenario, w_star: np.ndarray) -> np.ndarray:
    """Index of the one decay each region's hidden weight uses (argmax over its Gamma block)."""
    return np.asarray(w_star).reshape(scenario.n_regions, len(scenario.gammas)).argmax(axis=1)


def region_weights(scenario: Scenario, w_star: np.ndarray) -> np.ndarray:
    """Each region's total hidden weight ``w*_i``."""
    return np.asarray(w_star).reshape(scenario.n_regions, len(scenario.gammas)).sum(axis=1)


def log_accept_probability(gain: np.ndarray | float, beta: float | np.ndarray = BETA) -> np.ndarray:
    """``log P(a Boltzmann user takes an option)`` whose reward exceeds the other's by ``gain`` (Definition 2):
    ``log sigmoid(beta gain)``, the one numerically stable logistic of ``core`` (no overflow for any gain)."""
    return -np.logaddexp(0.0, -beta * np.asarray(gain, dtype=float))


def accept_probability(gain: np.ndarray | float, beta: float | np.ndarray = BETA) -> np.ndarray:
    """``P(a Boltzmann user takes an option)`` whose reward exceeds the other's by ``gain`` (Definition 2):
    ``sigmoid(beta gain)``, by scipy's logistic (stable for any gain, and a few times faster than the exponent
    of the log form on a question's candidates x samples)."""
    return np.asarray(expit(beta * np.asarray(gain, dtype=float)))


def answer_probabilities(gain: np.ndarray | float, beta: float = BETA, band: float = 0.0) -> np.ndarray:
    """``(P(prefers T_new), P(keeps T_curr), P(about the same))`` when ``T_new``'s reward exceeds ``T_curr``'s by
    ``gain``: the Rao-Kupper (1967) model with threshold ``band``, stacked on a new first axis.

    ``P(new) = sigmoid(beta (gain - band))``, ``P(current) = sigmoid(beta (-gain - band))``, the rest "same".
    Why Rao-Kupper and not Davidson (1970): its "same" means "the difference I perceive is below a threshold",
    the band a person (and the deterministic learner) reasons with; its tie probability is the product of two
    Boltzmann terms, ``sigmoid(beta (band + gain)) sigmoid(beta (band - gain)) (1 - exp(-2 beta band))``, so the
    learners take a "same" answer as two cuts and the posterior's kernels need nothing new; and with
    ``band = 0`` it is Definition 2 exactly. Davidson's tie term ``nu / (e^x + e^-x + nu)`` is no product of
    sigmoids and changes the strict answers' odds for every ``nu > 0``.
    """
    g = np.asarray(gain, dtype=float)
    p_new = accept_probability(g - band, beta)
    p_cur = accept_probability(-g - band, beta)
    return np.stack([p_new, p_cur, np.clip(1.0 - p_new - p_cur, 0.0, 1.0)])


@dataclass
class DeterministicUser:
    """Definition 1: prefers the option with the larger ``R(., w*)``; ties go to T_curr. With ``band > 0`` it
    answers :data:`SAME` when the two rewards are within ``band`` of each other."""

    w_star: np.ndarray
    band: float = 0.0

    def choose(self, phi_current: np.ndarray, phi_new: np.ndarray) -> int:
        gain = float(np.asarray(phi_new) @ self.w_star) - float(np.asarray(phi_current) @ self.w_star)
        if self.band > 0 and abs(gain) <= self.band:
            return SAME
        return int(gain > 0)


@dataclass
class BoltzmannUser:
    """Definition 2: ``P(choose T_1) = 1 / (1 + exp(beta (phi(T_2) - phi(T_1)) . w*))``. With ``band > 0`` it
    answers by the tie model of :func:`answer_probabilities` instead (with ``band = 0`` the same draws)."""

    w_star: np.ndarray
    beta: float = BETA
    seed: int | Sequence[int] | np.random.SeedSequence = 0  # anything numpy.random.default_rng takes
    band: float = 0.0
    rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    @staticmethod
    def probability(phi_1: np.ndarray, phi_2: np.ndarray, w: np.ndarray, beta: float = BETA) -> float:
        """Probability that the user picks option 1 over option 2."""
        return float(accept_probability(float((np.asarray(phi_1) - np.asarray(phi_2)) @ np.asarray(w)), beta))

    def choose(self, phi_current: np.ndarray, phi_new: np.ndarray) -> int:
        u = self.rng.random()
        if self.band <= 0:
            return int(u < self.probability(phi_new, phi_current, self.w_star, self.beta))
        gain = float((np.asarray(phi_new) - np.asarray(phi_current)) @ self.w_star)
        p_new, p_cur, _ = answer_probabilities(gain, self.beta, self.band)
        return 1 if u < p_new else 0 if u < p_new + p_cur else SAME


#: A region is a person's favourite when its share of their weight is at least this many times the average
#: share, and of little weight to them at most :data:`LOW_SHARE` times it (see :func:`choose_marks`).
FAVOURITE_SHARE = 2.0
LOW_SHARE = 0.5


def choose_marks(
    scenario: Scenario,
    w: np.ndarray,
    k: int,
    rng: np.random.Generator,
    *,
    wrong: float = 0.0,
    matters: float = 0.75,
) -> list[tuple[int, str]]:
    """The marks a simulated person with hidden weights ``w`` makes, in order: up to ``k`` of them, each on a
    region not marked yet.

    The model: a person marks regions they feel strongly about, and nothing in between. A mark says "matters"
    with probability ``matters``, else "not of interest". A right "matters" goes to one of their favourites (a
    share of at least :data:`FAVOURITE_SHARE` times the average), drawn in proportion to its share, so the top
    region is the likeliest but one may be missed; a right "not of interest" to a region of little weight to
    them (at most :data:`LOW_SHARE` times the average), drawn uniformly. With probability ``wrong`` a mark is
    the opposite slip: "matters" on a region of little weight, or "not of interest" on a favourite. When the
    regions a mark needs are used up the other word is tried; a person with nothing left to mark stops early.
    """
    from .learning.state import MATTERS, NOT_OF_INTEREST

    if not 0.0 <= wrong <= 1.0 or not 0.0 <= matters <= 1.0:
        raise ValueError(f"wrong and matters must be probabilities, got {wrong!r} and {matters!r}")
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k!r}")
    v = region_weights(scenario, w)
    v = v / v.sum() if v.sum() > 0 else np.full(v.size, 1.0 / v.size)
    R = v.size
    favourite = v >= FAVOURITE_SHARE / R
    low = v <= LOW_SHARE / R
    marked = np.zeros(R, dtype=bool)
    out: list[tuple[int, str]] = []
    for _ in range(int(k)):
        slip = rng.random() < wrong
        says_matters = rng.random() < matters
        pick = None
        for word in (says_matters, not says_matters):
            # "matters" is right on a favourite, "not of interest" on a region of little weight; a slip swaps them
            pool = (favourite if word != slip else low) & ~marked
            if pool.any():
                idx = np.flatnonzero(pool)
                p = v[idx] / v[idx].sum() if word and not slip and v[idx].sum() > 0 else None
                pick = (int(rng.choice(idx, p=p)), MATTERS if word else NOT_OF_INTEREST)
                break
        if pick is None:
            break
        marked[pick[0]] = True
        out.append(pick)
    return out
