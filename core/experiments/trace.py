"""``tourpref experiment --trace N``: one simulated person's session, question by question.

The experiment tables say how far a learner gets on average; when a person fails, the question is why. A
trace replays trial ``N`` of one user kind exactly as the experiment runs it (the same person, seeds and
answers, so its ratios are the rows of ``results.csv``) and prints, for every question, what the two plans
are worth to the hidden person, the answer, which regions ``T_new`` visits more or less often than
``T_curr``, and how many regions no answer has involved yet; then the person's valued regions next to the
visits ``T*`` and the final ``T_curr`` make there and the share the learner's estimate gives them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import learning
from ..features import features, visit_counts
from ..learning import bayes, library
from ..learning.paper import mutual_information
from ..users import SAME
from .trial import TrialSpec, answer_steps, learner_options, start_session, strongest_plan, trial_marks, trial_user

#: Printed answer names: keep T_curr, take T_new, about the same.
CHOICES = {0: "curr", 1: "new", SAME: "same"}


@dataclass(frozen=True)
class Question:
    """One question of a traced session; ratios are rewards for the hidden person over ``T*``'s."""

    k: int
    current: float
    new: float | None  # None: the learner converged and asked nothing
    choice: int | None
    added: tuple[int, ...]  # regions T_new visits more often than T_curr
    dropped: tuple[int, ...]  # regions T_new visits less often
    untouched: int  # regions in no recorded cut after the answer (their value is the prior's)
    after: float  # T_curr's ratio after the answer: the experiment's row for k answers
    bits: float | None = None  # what the answer could tell (mutual information under the belief before it)
    best_bits: float | None = None  # the most a plan of the scenario's plan library would have carried instead


@dataclass(frozen=True)
class Trace:
    """A traced session: its questions, and per region the person's value, the learner's final estimate and
    the visits of ``T*`` and of the final ``T_curr``."""

    method: str
    n_regions: int
    start: float  # T_curr's ratio before any answer
    questions: tuple[Question, ...]
    value: np.ndarray  # the person's weight per region (summed over decays), shares of 1
    estimate: np.ndarray  # the learner's estimate per region after the last answer, shares of 1
    tstar_visits: np.ndarray
    final_visits: np.ndarray


def trace(spec: TrialSpec, library_size: int = 0, *, threads: int | None = None) -> Trace:
    """Replay ``spec`` (one user kind, one trial, its single learner method) and record every question; with
    ``library_size`` > 0 also the most bits any of that many plan-library plans would have carried as ``T_new``.
    Each question plans on ``threads`` threads (default every core)."""
    (method,) = spec.methods
    sc, w_star, (s_learn, s_user, _) = trial_user(spec)
    options = learner_options(spec.default_options)
    G = len(sc.gammas)
    tstar = strongest_plan(spec, sc, w_star)
    r_star = float(tstar.reward)
    state, user = start_session(spec, sc, w_star, s_learn, s_user, method)
    start = float(features(sc, state.tours()) @ w_star) / r_star
    questions = []
    lib_phis = library.plan_library(sc, library_size).phis if library_size > 0 else None
    own = options if method == "default" else None  # the spec's options are the shipped learner's
    for step in answer_steps(sc, state, user, spec.answers, own, threads, trial_marks(spec, sc, w_star)):
        q = step.query
        bits = best = None
        if q.phi_new is not None:
            # the default learner's belief before this answer (its own particles, when it is the learner traced)
            samples, betas = bayes.state_samples(sc, state, options)
            bits = mutual_information(q.phi_current, q.phi_new, samples, betas)
            if lib_phis is not None:
                best = max(mutual_information(q.phi_current, phi, samples, betas) for phi in lib_phis)
        now = visit_counts(sc, q.current)
        new = None if q.new is None else visit_counts(sc, q.new)
        questions.append(
            Question(
                k=step.k,
                current=float(q.phi_current @ w_star) / r_star,
                new=None if q.phi_new is None else float(q.phi_new @ w_star) / r_star,
                choice=step.choice,
                added=() if new is None else tuple(int(r) for r in np.nonzero(new > now)[0]),
                dropped=() if new is None else tuple(int(r) for r in np.nonzero(new < now)[0]),
                untouched=int((~step.state.answered_regions(sc.n_regions)).sum()),
                after=float(features(sc, step.state.tours()) @ w_star) / r_star,
                bits=bits,
                best_bits=best,
            )
        )
        state = step.state
    est = learning.estimate(sc, state, own).reshape(-1, G).sum(axis=1)
    return Trace(
        method=method,
        n_regions=sc.n_regions,
        start=start,
        questions=tuple(questions),
        value=w_star.reshape(-1, G).sum(axis=1) / w_star.sum(),
        estimate=est / est.sum(),
        tstar_visits=visit_counts(sc, tstar.tours),
        final_visits=visit_counts(sc, state.tours()),
    )


def _regions(regions: tuple[int, ...]) -> str:
    return ",".join(map(str, regions)) or "-"


def format_trace(t: Trace) -> str:
    """The trace as text: one line per question, then one per region the person values."""
    lines = [f"{t.method}: T_curr {t.start:.3f} of T* before any answer ({t.n_regions} regions)"]
    head = f"{'k':>3} {'T_curr':>7} {'T_new':>7} {'answer':>6} {'after':>6} {'untested':>8} {'bits':>5}"
    lines.append(head + "  T_new adds / drops")
    for q in t.questions:
        if q.new is None or q.choice is None:
            lines.append(f"{q.k:>3} {q.current:7.3f} {'-':>7} {'-':>6} {q.after:6.3f}  converged: nothing differs")
            continue
        lines.append(
            f"{q.k:>3} {q.current:7.3f} {q.new:7.3f} {CHOICES[q.choice]:>6} {q.after:6.3f} {q.untouched:>8}"
            f" {q.bits:5.2f}  +{_regions(q.added)} / -{_regions(q.dropped)}"
        )
    lines.append("region  value  estimate  T* visits  T_curr visits  (the regions the person values)")
    for r in np.nonzero(t.value > 0)[0]:
        lines.append(f"{r:>6} {t.value[r]:6.3f} {t.estimate[r]:9.3f} {t.tstar_visits[r]:>10} {t.final_visits[r]:>14}")
    others = [int(r) for r in np.argsort(-t.estimate) if t.value[r] == 0][:3]
    if others:  # what the learner believes in wrongly (a dense person values every region)
        lines.append(
            "worth nothing to the person, highest in the estimate: "
            + ", ".join(f"{r} ({t.estimate[r]:.3f}, {t.final_visits[r]} visits)" for r in others)
        )
    return "\n".join(lines)
