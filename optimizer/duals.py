"""The shooting NLP's multipliers as functions of time and back: at a solution, each
phase's multipliers on its time axis (PhaseDuals, whatever the mesh); for a warm start,
IPOPT's multipliers on this mesh from a plan's, each phase's mapped by the fraction of
the phase elapsed."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from towcable.optimizer.constraint_rows import ConstraintRows
from towcable.optimizer.layout import Layout
from towcable.optimizer.plan import PhaseDuals, Plan
from towcable.optimizer.ocp import OCP
from towcable.optimizer.warm_start import WarmStart

if TYPE_CHECKING:
    from towcable.optimizer.nlp import SolveResult


def at_fractions(values, where: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Rows of values (one per entry of fractions, increasing), interpolated at `where`:
    (len(where), columns)."""
    values = np.asarray(values, dtype=float).reshape(len(fractions), -1)
    return np.column_stack([np.interp(where, fractions, col) for col in values.T])


class DualMapping:
    """Maps the NLP's multipliers of an OCP on a layout to and from functions of time."""

    def __init__(self, ocp: OCP, layout: Layout, rows: ConstraintRows):
        self.ocp = ocp
        self.layout = layout
        self.rows = rows

    def _path_points(self, p: int, times: np.ndarray):
        """Phase p's path-constraint points in time order: their times (s), their rows
        (points, n_path) and the spacing of each (s, the length of the interval it lies in
        over the points per interval). Within each interval: its start node, then its
        internal points; the phase's last node only in the last phase (an event node opens
        the next phase)."""
        rows, layout = self.rows, self.layout
        npath, points = len(self.ocp.path), rows.internal_points
        h = np.diff(times)
        t_internal = times[:-1, None] + h[:, None] * (np.arange(1, points + 1) / (points + 1))[None, :]
        nodes = int(layout.node_start[p]) + np.arange(layout.intervals[p])
        rows_node = np.stack([rows.node_rows[c][nodes] for c in range(npath)], axis=-1)  # (N, npath)
        rows_internal = np.stack([rows.internal_rows[c][layout.phase_intervals(p)] for c in range(npath)], axis=-1)
        t_all = np.concatenate([times[:-1, None], t_internal], axis=1).ravel()
        point_rows = np.concatenate([rows_node[:, None, :], rows_internal], axis=1).reshape(-1, npath)
        spacing = np.repeat(h / (points + 1), points + 1)
        if p == layout.phases - 1:
            t_all = np.append(t_all, times[-1])
            point_rows = np.vstack([point_rows, [rows.node_rows[c][layout.node_count - 1] for c in range(npath)]])
            spacing = np.append(spacing, h[-1] / (points + 1))
        return t_all, point_rows, spacing[:, None]

    def _node_spacing(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What a node's and a control value's bound multipliers are densities over (s): the
        mean length of a node's adjacent intervals; a constant control's interval."""
        h = np.diff(times)
        nodes = 0.5 * (np.concatenate([h[:1], h]) + np.concatenate([h, h[-1:]]))
        return nodes[:, None], (nodes if self.layout.linear else h)[:, None]

    def phase_duals(self, p: int, times: np.ndarray, solution: SolveResult) -> PhaseDuals:
        """Phase p's multipliers at a solution, its nodes at `times` (s), as functions of
        time (see PhaseDuals)."""
        layout, rows = self.layout, self.rows
        lam, zl, zu = solution.multipliers_g, solution.multipliers_lower, solution.multipliers_upper
        at_nodes, at_controls = self._node_spacing(times)
        defect = lam[rows.defect_rows[layout.phase_intervals(p)]]
        states = layout.state_columns(layout.phase_nodes(p))
        if p == 0:
            states[0] = states[1]  # node 0 is fixed: its bound multipliers are no density
        controls = layout.phase_control_columns(p)
        if self.ocp.path:
            path_t, point_rows, spacing = self._path_points(p, times)
            path = lam[point_rows] / spacing
        else:
            path_t, path = times.copy(), np.zeros((len(times), 0))
        terminal_row, event_row = rows.terminal[p].first_row, rows.event[p].first_row
        duration = layout.duration_column(p)
        return PhaseDuals(np.vstack([defect[:1], defect]), path_t, path, zl[states] / at_nodes,
                          zu[states] / at_nodes, zl[controls] / at_controls, zu[controls] / at_controls,
                          lam[terminal_row:terminal_row + len(self.ocp.phases[p].terminal)].copy(),
                          np.array([zl[duration], zu[duration]]),
                          lam[event_row:event_row + len(self.ocp.phases[p].event)].copy())

    def fits(self, plan: Plan) -> bool:
        """Whether the plan's multipliers are those of a problem with these constraints."""
        return all(ph.duals is not None and ph.duals.defect.shape[1] == self.layout.states
                   and ph.duals.path.shape[1] == len(self.ocp.path) and len(ph.duals.terminal) == len(mine.terminal)
                   and len(ph.duals.event) == len(mine.event)
                   for ph, mine in zip(plan.phases, self.ocp.phases))

    def warm_start(self, plan: Plan) -> WarmStart:
        """IPOPT's multipliers on this mesh from a plan's, each phase's mapped by the
        fraction of the phase elapsed."""
        layout, rows = self.layout, self.rows
        lam, zl, zu = np.zeros(rows.count), np.zeros(layout.size), np.zeros(layout.size)
        for p, ph in enumerate(plan.phases):
            duals, duration = ph.duals, ph.duration
            tau = layout.node_fractions[p]
            times = duration * tau
            at_nodes, at_controls = self._node_spacing(times)

            def at(values, where, from_t, ph=ph):
                return at_fractions(values, where, (np.asarray(from_t) - ph.t[0]) / ph.duration)

            lam[rows.defect_rows[layout.phase_intervals(p)]] = at(duals.defect, tau[1:], ph.t)
            if self.ocp.path:
                path_t, point_rows, spacing = self._path_points(p, times)
                lam[point_rows] = at(duals.path, path_t / duration, duals.path_t) * spacing
            terminal_row, event_row = rows.terminal[p].first_row, rows.event[p].first_row
            lam[terminal_row:terminal_row + len(duals.terminal)] = duals.terminal
            lam[event_row:event_row + len(duals.event)] = duals.event
            states = layout.state_columns(layout.phase_nodes(p))
            zl[states] = at(duals.state_lower, tau, ph.t) * at_nodes
            zu[states] = at(duals.state_upper, tau, ph.t) * at_nodes
            controls = layout.phase_control_columns(p)
            control_t = ph.control_times(plan.control_kind)
            zl[controls] = at(duals.control_lower, layout.control_fractions(p), control_t) * at_controls
            zu[controls] = at(duals.control_upper, layout.control_fractions(p), control_t) * at_controls
            zl[layout.duration_column(p)], zu[layout.duration_column(p)] = duals.duration
        return WarmStart(lam, zl, zu)
