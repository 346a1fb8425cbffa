"""Where each unknown of the multiple-shooting NLP sits in its decision vector z.

z holds the state at every shooting node (phases share their boundary node), then per
phase its control values (node by node, or interval by interval for a constant control;
the controls of one value together), then the phase durations (s)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from towcable.optimizer.ocp import Discretisation


@dataclass(frozen=True, eq=False)
class NodePoint:
    """A node of a phase with the controls acting there: its global index, its phase and
    its z columns (the node's states, then those controls)."""

    node: int
    phase: int
    columns: np.ndarray


@dataclass(frozen=True, eq=False)
class Layout:
    """The decision vector's layout: counts, and the z columns of every node state,
    control value and phase duration. `controls` is the number of controls at each value,
    the same in every phase."""

    states: int  # per node
    controls: int  # per control value
    intervals: tuple[int, ...]  # per phase
    control_kind: str  # "linear" (values at the nodes) or "constant" (one value per interval)
    interval_fractions: tuple[np.ndarray, ...]  # per phase: its intervals' lengths over its duration
    node_fractions: tuple[np.ndarray, ...]  # per phase: its node times over its duration, 0 to 1

    @classmethod
    def of(cls, disc: Discretisation, states: int, controls: int) -> "Layout":
        """The layout of disc's mesh for a model of `states` states and `controls` controls."""
        phases = range(len(disc.intervals))
        return cls(states, controls, tuple(disc.intervals), disc.control_kind,
                   tuple(disc.fractions(p) for p in phases), tuple(disc.node_fractions(p) for p in phases))

    # ------------------------------------------------------------ counts and offsets

    @property
    def linear(self) -> bool:
        return self.control_kind == "linear"

    @property
    def phases(self) -> int:
        return len(self.intervals)

    @cached_property
    def node_start(self) -> np.ndarray:
        """The first node of each phase, and after them the last node of the last phase."""
        return np.concatenate([[0], np.cumsum(self.intervals)])

    @property
    def node_count(self) -> int:
        return int(self.node_start[-1]) + 1

    @cached_property
    def control_values(self) -> tuple[int, ...]:
        """Values per control in each phase: one per node (linear) or per interval."""
        return tuple(n + 1 if self.linear else n for n in self.intervals)

    @cached_property
    def control_start(self) -> np.ndarray:
        """The first z column of each phase's controls, and after them the first duration's."""
        return self.node_count * self.states + self.controls * np.concatenate([[0], np.cumsum(self.control_values)])

    @property
    def duration_start(self) -> int:
        """The z column of the first phase's duration."""
        return int(self.control_start[-1])

    @property
    def size(self) -> int:
        """The number of decision variables."""
        return self.duration_start + self.phases

    @property
    def control_block(self) -> slice:
        """The z columns of every control value of every phase."""
        return slice(self.node_count * self.states, self.duration_start)

    @cached_property
    def last_intervals(self) -> np.ndarray:
        """Each phase's last interval, among all intervals."""
        return np.cumsum(self.intervals) - 1

    # ------------------------------------------------------------ columns

    def node_columns(self, node: int) -> slice:
        """The z columns of a node's state."""
        return slice(node * self.states, (node + 1) * self.states)

    def state_columns(self, nodes: np.ndarray) -> np.ndarray:
        """The z columns of the states of these nodes: (len(nodes), states)."""
        return nodes[:, None] * self.states + np.arange(self.states)

    def phase_nodes(self, p: int) -> np.ndarray:
        """Phase p's nodes, its start and end nodes included."""
        return int(self.node_start[p]) + np.arange(self.intervals[p] + 1)

    def control_value_columns(self, p: int, j: int) -> list[int]:
        """The z columns of the controls' j-th value in phase p."""
        base = int(self.control_start[p]) + j * self.controls
        return list(range(base, base + self.controls))

    def interval_control_columns(self, p: int, k: int) -> tuple[list[int], list[int]]:
        """The z columns of u_a and u_b of interval k of phase p (the same for a constant control)."""
        if self.linear:
            return self.control_value_columns(p, k), self.control_value_columns(p, k + 1)
        return self.control_value_columns(p, k), self.control_value_columns(p, k)

    def node_control_columns(self, p: int, k: int) -> list[int]:
        """The z columns of the controls acting at node k of phase p (k = N: the phase's last values)."""
        return self.control_value_columns(p, k if self.linear else min(k, self.intervals[p] - 1))

    def phase_control_slice(self, p: int) -> slice:
        """The z columns of phase p's control values."""
        return slice(int(self.control_start[p]), int(self.control_start[p + 1]))

    def phase_control_columns(self, p: int) -> np.ndarray:
        """The z columns of phase p's control values: (values, controls)."""
        return np.arange(int(self.control_start[p]), int(self.control_start[p + 1])).reshape(-1, self.controls)

    def duration_column(self, p: int) -> int:
        """The z column of phase p's duration."""
        return self.duration_start + p

    def control_fractions(self, p: int) -> np.ndarray:
        """Where phase p's control values sit, over its duration: its nodes, or its intervals' midpoints."""
        tau = self.node_fractions[p]
        return tau if self.linear else 0.5 * (tau[:-1] + tau[1:])

    def node_point(self, p: int, k: int) -> NodePoint:
        """Node k of phase p with the controls acting there."""
        node = int(self.node_start[p]) + k
        columns = list(range(node * self.states, (node + 1) * self.states)) + self.node_control_columns(p, k)
        return NodePoint(node, p, np.array(columns))

    def phase_end(self, p: int) -> NodePoint:
        """Phase p's end node (after its event) with the phase's last control values."""
        return self.node_point(p, self.intervals[p])

    def every_node(self) -> list[NodePoint]:
        """Every node in order, with the controls acting there: at a node two phases share,
        the later phase's first ones."""
        points = []
        for node in range(self.node_count):
            p = min(int(np.searchsorted(self.node_start, node, side="right")) - 1, self.phases - 1)
            points.append(self.node_point(p, node - int(self.node_start[p])))
        return points

    # ------------------------------------------------------------ per shooting interval

    @cached_property
    def interval_phase(self) -> np.ndarray:
        """The phase of every interval."""
        return np.repeat(np.arange(self.phases), self.intervals)

    @cached_property
    def interval_fraction(self) -> np.ndarray:
        """Every interval's length over its phase's duration."""
        return np.concatenate(self.interval_fractions)

    @cached_property
    def interval_node(self) -> np.ndarray:
        """The node every interval starts from."""
        return np.concatenate([int(self.node_start[p]) + np.arange(self.intervals[p]) for p in range(self.phases)])

    @cached_property
    def interval_states(self) -> np.ndarray:
        """The z columns of every interval's initial state: (intervals, states)."""
        return self.interval_node[:, None] * self.states + np.arange(self.states)

    @cached_property
    def _interval_controls(self) -> list[tuple[list[int], list[int]]]:
        return [self.interval_control_columns(p, k) for p in range(self.phases) for k in range(self.intervals[p])]

    @cached_property
    def interval_start_controls(self) -> np.ndarray:
        """The z columns of every interval's u_a: (intervals, controls)."""
        return np.array([start for start, _ in self._interval_controls])

    @cached_property
    def interval_end_controls(self) -> np.ndarray:
        """The z columns of every interval's u_b: (intervals, controls)."""
        return np.array([end for _, end in self._interval_controls])

    @cached_property
    def interval_columns(self) -> np.ndarray:
        """The z columns an interval's end depends on, (x0, u_a, u_b, T_p): (intervals, states + 2 controls + 1)."""
        return np.array([list(range(node * self.states, (node + 1) * self.states)) + start + end
                         + [self.duration_column(p)]
                         for node, p, (start, end) in zip(self.interval_node, self.interval_phase,
                                                          self._interval_controls)])

    def phase_intervals(self, p: int) -> np.ndarray:
        """Phase p's intervals among all intervals."""
        return np.flatnonzero(self.interval_phase == p)
