"""The shooting NLP's objective: the OCP's integral of the controls, by Gauss-Legendre
over each interval, plus each phase's penalties at its end node; with its gradient and
its exact Hessian (the penalties' Gauss-Newton part)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from towcable.optimizer.constraint_rows import ConstraintRows
from towcable.optimizer.layout import Layout
from towcable.optimizer.phase_model import PhaseModel
from towcable.optimizer.ocp import OCP


@dataclass(frozen=True, eq=False)
class PenaltyTerm:
    """One penalty at a point: its end node's z columns, weight, residual and (with
    derivatives) the residual's gradient wrt those columns."""

    columns: np.ndarray
    weight: float
    residual: float
    gradient: np.ndarray | None


@dataclass(frozen=True, eq=False)
class HessianStructure:
    """The lower triangle of the objective's Hessian (rows, cols) and where each
    interval's local (u_a, u_b, T) pair and each penalty's block entry lands in it."""

    rows: np.ndarray
    cols: np.ndarray
    interval_kept: np.ndarray  # which of the intervals' local entries lie on or below the diagonal
    interval_entry: np.ndarray  # their entries
    penalty_kept: tuple[np.ndarray, ...]  # per penalised phase
    penalty_entry: np.ndarray


class Objective:
    """The objective of the OCP on a layout, its penalties read at the phases' end nodes."""

    def __init__(self, ocp: OCP, layout: Layout, rows: ConstraintRows, phase_model: PhaseModel):
        self.ocp = ocp
        self.layout = layout
        self.rows = rows
        self.phase_model = phase_model
        self.penalised = [p for p, ph in enumerate(ocp.phases) if ph.penalties]

    def _interval_lengths(self, z: np.ndarray) -> np.ndarray:
        """Every interval's length at z, s."""
        layout = self.layout
        return z[layout.duration_start + layout.interval_phase] * layout.interval_fraction

    def _interval_costs(self, z: np.ndarray):
        """Every interval's cost and its derivatives wrt u_a, u_b and h."""
        layout = self.layout
        return self.ocp.cost.intervals(z[layout.interval_start_controls], z[layout.interval_end_controls],
                                       self._interval_lengths(z))

    def penalty_terms(self, z: np.ndarray, derivatives: bool) -> list[PenaltyTerm]:
        """Every penalty at z, phase by phase."""
        terms = []
        for p in self.penalised:
            point = self.rows.terminal[p].point
            y, dy = self.phase_model.at_nodes([point], z, derivatives)
            for penalty in self.ocp.phases[p].penalties:
                idx = [self.phase_model.signal_index[name] for name in penalty.signals]
                residual, dr = penalty.r(y[:, idx])
                terms.append(PenaltyTerm(point.columns, penalty.weight, float(residual[0]),
                                         None if dy is None else dr[0] @ dy[0, idx]))
        return terms

    def value(self, z: np.ndarray) -> float:
        """The objective at z."""
        penalties = sum(term.weight * term.residual * term.residual for term in self.penalty_terms(z, False))
        return float(np.sum(self._interval_costs(z)[0])) + penalties

    def gradient(self, z: np.ndarray) -> np.ndarray:
        """The objective's gradient at z."""
        layout = self.layout
        _, d_start, d_end, d_length = self._interval_costs(z)
        grad = np.zeros(layout.size)
        np.add.at(grad, layout.interval_start_controls, d_start)
        np.add.at(grad, layout.interval_end_controls, d_end)
        np.add.at(grad, layout.duration_start + layout.interval_phase, d_length * layout.interval_fraction)
        for term in self.penalty_terms(z, True):
            grad[term.columns] += 2.0 * term.weight * term.residual * term.gradient
        return grad

    @cached_property
    def hessian_structure(self) -> HessianStructure:
        """The Hessian's lower triangle: the entries of every interval's (u_a, u_b, T) pairs
        and of each penalty's Gauss-Newton block on its end node's columns."""
        layout, n = self.layout, self.layout.size
        local = np.hstack([layout.interval_start_controls, layout.interval_end_controls,
                           (layout.duration_start + layout.interval_phase)[:, None]])
        gi = np.broadcast_to(local[:, :, None], local.shape + local.shape[1:2])
        gj = np.broadcast_to(local[:, None, :], gi.shape)
        interval_kept = (gi >= gj).ravel()
        keys = [gi.ravel()[interval_kept] * n + gj.ravel()[interval_kept]]
        penalty_kept = []
        for p in self.penalised:
            columns = self.rows.terminal[p].point.columns
            pi, pj = np.meshgrid(columns, columns, indexing="ij")
            kept = (pi >= pj).ravel()
            penalty_kept.append(kept)
            keys.append(pi.ravel()[kept] * n + pj.ravel()[kept])
        unique, entry = np.unique(np.concatenate(keys), return_inverse=True)
        return HessianStructure(unique // n, unique % n, interval_kept, entry[:len(keys[0])], tuple(penalty_kept),
                                entry[len(keys[0]):])

    def hessian(self, z: np.ndarray) -> np.ndarray:
        """The objective's exact Hessian at z, as values on hessian_structure: the
        per-interval second derivatives wrt (u_a, u_b, T), h = f T for an interval of
        fraction f, summed where intervals share a variable, and the penalties'
        Gauss-Newton blocks."""
        layout, structure = self.layout, self.hessian_structure
        fraction = layout.interval_fraction
        H = self.ocp.cost.interval_hessians(z[layout.interval_start_controls], z[layout.interval_end_controls],
                                            self._interval_lengths(z))
        H[:, -1, :] *= fraction[:, None]
        H[:, :, -1] *= fraction[:, None]
        values = np.bincount(structure.interval_entry, H.reshape(-1)[structure.interval_kept], len(structure.rows))
        return values + self._penalty_hessian(z)

    def _penalty_hessian(self, z: np.ndarray) -> np.ndarray | float:
        """The penalties' Gauss-Newton Hessian 2 w dr^T dr (the residuals' curvature left
        out, as the constraints' is), as values on hessian_structure."""
        structure = self.hessian_structure
        values, blocks = [], {}
        for term in self.penalty_terms(z, True):
            key = tuple(term.columns)
            blocks[key] = blocks.get(key, 0.0) + 2.0 * term.weight * np.outer(term.gradient, term.gradient)
        for kept, block in zip(structure.penalty_kept, blocks.values()):
            values.append(block.ravel()[kept])
        if not values:
            return 0.0
        return np.bincount(structure.penalty_entry, np.concatenate(values), len(structure.rows))
