"""The shooting integrator's error estimate by step doubling: how much the error signals
at the intervals' ends change when every interval is integrated with twice the RK4 steps."""

from __future__ import annotations

import numpy as np

from towcable.optimizer.constraint_evaluation import interval_batches
from towcable.optimizer.layout import Layout
from towcable.optimizer.phase_model import PhaseModel


def integration_error(phase_model: PhaseModel, layout: Layout, z: np.ndarray, steps: int,
                      error_signals: tuple[str, ...]) -> float:
    """The largest change of the error signals at any interval end at z from `steps` RK4
    steps per interval to twice as many, in the signals' units."""
    idx = [phase_model.signal_index[name] for name in error_signals]
    interval = phase_model.interval
    worst = 0.0
    for p, batch in enumerate(interval_batches(layout, phase_model.phase_tunables, z)):
        phase_model.set_phase(p)
        _, coarse = interval.ends(batch.x0, batch.u_a, batch.u_b, batch.h, steps)
        _, fine = interval.ends(batch.x0, batch.u_a, batch.u_b, batch.h, 2 * steps)
        worst = max(worst, float(np.max(np.abs(coarse[:, idx] - fine[:, idx]))))
    return worst
