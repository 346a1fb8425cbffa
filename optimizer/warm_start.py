"""A warm start of IPOPT: the multipliers to start from, with the initial point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class WarmStart:
    """IPOPT's multipliers to start from: the constraints' (IPOPT's lambda) and the
    variables' lower and upper bounds' (zl, zu)."""

    multipliers_g: np.ndarray  # (m,)
    multipliers_lower: np.ndarray  # (n,)
    multipliers_upper: np.ndarray  # (n,)

    @classmethod
    def of(cls, solution) -> "WarmStart":
        """The multipliers of a solution (an NLPPoint or an IPOPT result: anything with them)."""
        return cls(solution.multipliers_g, solution.multipliers_lower, solution.multipliers_upper)
