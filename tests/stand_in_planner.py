"""A planner for the guidance's tests: its warm solves stood in for by the test's own
answers (where it gives one), the rest the FMU planner's."""

import math
from types import SimpleNamespace

from towcable.flight.planner import FMUPlanner
from towcable.optimizer.plan import Plan


def answer(plan: Plan | None, converged: bool = True, inf_pr: float = 0.0):
    record = SimpleNamespace(inf_pr=inf_pr, restoration=False)
    return SimpleNamespace(plan=plan, J=1.0, ipopt=SimpleNamespace(converged=converged, iterations=1,
                                                                    status_message="stood in", history=[record]))


class StoodIn:
    """A planner whose warm solves (the re-plans') are `respond(call, start, soft)` unless that
    is None, the rest (and its cold ones: the first plan's, a rejoin's) the FMU planner's;
    with no setup time and no least solve, every attempt is made, whatever the machine's
    load leaves of its budget."""

    setup_s = 0.0
    min_solve_s = -math.inf

    def __init__(self, real: FMUPlanner, respond):
        self.real, self.respond = real, respond
        self.calls: list[bool] = []  # each solve's soft
        self.cold = 0  # the cold solves so far
        self.closes = 0

    @property
    def state_names(self) -> list[str]:
        return self.real.state_names

    def remaining(self, *args, **kwargs):
        return self.real.remaining(*args, **kwargs)

    def tip_motion(self, x, mass):
        return self.real.tip_motion(x, mass)

    def predict(self, *args):
        return self.real.predict(*args)

    def tensions(self, *args):
        return self.real.tensions(*args)

    def solve(self, s, x, start, iterations, max_wall_s, soft=False):
        self.calls.append(soft)
        self.cold += start is None
        stood = None if start is None else self.respond(len(self.calls), start, soft)
        return self.real.solve(s, x, start, iterations, max_wall_s, soft) if stood is None else stood

    def close(self) -> None:
        self.closes += 1
