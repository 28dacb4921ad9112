"""A person's marks on regions ("matters", "not of interest") as the shipped learner's posterior reads them:
the marked regions in the order made, their signs and the chance of a slip (the likelihood itself is
:func:`core.learning.moves.marks_ll`, inside the compiled moves; :func:`core.learning.posterior.add_marks`
takes the marks into the particles)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .moves import marks_ll

#: The chance that a mark is made at random rather than from the person's weights
#: (:func:`~core.learning.moves.marks_ll`): what bounds the cost of a wrong one.
MARK_SLIP = 0.1


class Marks(NamedTuple):
    """A person's marks as the posterior reads them: marked regions in the order the marks were made, their
    signs (+1 matters, -1 not of interest), and the likelihood's slip."""

    idx: np.ndarray
    sign: np.ndarray
    slip: float = MARK_SLIP

    @classmethod
    def of(cls, marks: Sequence[tuple[int, str | float]] | None, slip: float = MARK_SLIP) -> Marks:
        """From ``(region, mark)`` pairs in the order made, a mark being ``"matters"`` / +1 or
        ``"not-of-interest"`` / -1 (``LearnerState.marks.items()``); None: no marks."""
        pairs = list(marks or ())
        idx = np.array([int(r) for r, _ in pairs], dtype=np.int64)
        sign = np.array([1.0 if m in ("matters", 1, 1.0) else -1.0 for _, m in pairs], dtype=float)
        return cls(idx, sign, float(slip))

    def key(self) -> tuple:
        return tuple(zip(self.idx.tolist(), self.sign.tolist(), strict=True)) + (self.slip,)

    def loglik(self, v: np.ndarray) -> np.ndarray:
        """Each particle's (rows of region weights ``v``) log-likelihood of the marks
        (:func:`~core.learning.moves.marks_ll`)."""
        return np.array([marks_ll(row, self.idx, self.sign, self.slip) for row in v])


NO_MARKS = Marks(np.empty(0, dtype=np.int64), np.empty(0))
