"""The value every IK call returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import NoSolution


@dataclass(frozen=True)
class IkResult:
    """Solutions of one IK query.

    Attributes:
        solver: ``analytic`` or ``numeric``.
        solutions: joint vectors [rad], shape (K, 6), sorted by distance to the reference q;
            K = 0 when there is no solution.
        reason: ``ok``, or one line saying why there is no solution (how far beyond reach
            for the analytic solver).
    """

    solver: str
    solutions: np.ndarray
    reason: str = "ok"

    @property
    def ok(self) -> bool:
        """True when at least one solution was found."""
        return self.solutions.shape[0] > 0

    @property
    def best(self) -> np.ndarray:
        """The solution nearest the reference, shape (6,); raises NoSolution when none."""
        if not self.ok:
            raise NoSolution(self.reason)
        return self.solutions[0]

    def __len__(self) -> int:
        return int(self.solutions.shape[0])
