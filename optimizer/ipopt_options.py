"""The options of a solve that reach IPOPT: tolerances, caps, the Hessian and further
IPOPT options by IPOPT's own names."""

from __future__ import annotations

import math
from dataclasses import dataclass

from towcable.optimizer.ocp import HESSIANS


@dataclass(frozen=True)
class IPOPTOptions:
    """tolerance: IPOPT's tol; the caps hold over every pass of a solve (s for the wall
    time); hessian: "auto" (optimizer.ocp_solver.hessian_for chooses) or one of HESSIANS."""

    tolerance: float = 1e-7
    max_iterations: int = 300  # over every refinement pass
    max_wall_s: float = math.inf  # over every refinement pass
    lbfgs_history: int = 6
    hessian: str = "auto"  # "auto" or one of optimizer.ocp.HESSIANS; see optimizer.ocp_solver.hessian_for()
    constraint_tolerance: float = 1e-4  # IPOPT's constr_viol_tol: the largest constraint violation, unscaled
    # further IPOPT options by IPOPT's own names, set after the project's (so they win), e.g.
    # (("print_timing_statistics", "yes"), ("output_file", "ipopt.txt"))
    extra: tuple[tuple[str, str | int | float], ...] = ()

    def __post_init__(self):
        if self.hessian not in ("auto", *HESSIANS):
            raise ValueError(f"hessian = {self.hessian!r}: allowed values are {', '.join(('auto', *HESSIANS))}")
        if not isinstance(self.extra, (tuple, list)) or not all(map(_is_ipopt_option, self.extra)):
            raise ValueError(f"extra = {self.extra!r}: give (name, value) pairs, the name a str and the value a "
                             "str, an int or a finite float")
        object.__setattr__(self, "extra", tuple(tuple(option) for option in self.extra))


def _is_ipopt_option(option) -> bool:
    """Whether option is a (name, value) pair IPOPT could take: a str name, a str, int or finite float value."""
    if not (isinstance(option, (tuple, list)) and len(option) == 2 and isinstance(option[0], str)):
        return False
    value = option[1]
    return isinstance(value, str) or (isinstance(value, (int, float)) and not isinstance(value, bool)
                                      and math.isfinite(value))
