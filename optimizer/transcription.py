"""Multiple-shooting transcription of a multi-phase optimal control problem on an FMU.

Decision variables: the state at every shooting node (phases share their boundary
node, which holds the state just after the event: continuous, or the phase's jump map of
the state its last interval ends in), the control at every node of every phase (so they
may jump at an event), and each phase's duration. Constraints: the shooting defects,
path constraints at the nodes and at every internal RK4 step end, terminal constraints
at each phase end, and event constraints on the state just before each event (its last
interval's end). Between step ends, path constraints are also held at every step's
midpoint, where a signal with a known rate (OCP.rates) is estimated by cubic Hermite
interpolation and any other linearly. The cost is the
OCP's integral of the controls, by Gauss-Legendre over each interval.

Layout of the decision vector: the node states, then per phase the controls (node by
node, the controls of one node together), then the phase durations."""

from __future__ import annotations

import time

import numpy as np

from towcable.fmi import FMUDiscard
from towcable.fmi.integrator import ControlTable, integrate
from towcable.optimizer.parallel import (Batch, IntegrationFailed, ProcessIntegrator, SerialIntegrator,
                                         ThreadIntegrator, interval_class)
from towcable.optimizer.plan import NLPPoint, PhaseDuals, PhasePlan, Plan
from towcable.optimizer.problem import OCP, Constraint, Discretisation
from towcable.optimizer.shooting import IntervalBatch


GUESS_RTOL = 1e-6  # relative tolerance of the zero-control trajectory of the initial guess


def _at_fractions(values, where: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Rows of values (one per entry of fractions, increasing), interpolated at `where`:
    (len(where), columns)."""
    values = np.asarray(values, dtype=float).reshape(len(fractions), -1)
    return np.column_stack([np.interp(where, fractions, col) for col in values.T])


class Transcription:
    """The NLP of an OCP on a discretisation with `steps` RK4 steps per interval."""

    def __init__(self, ocp: OCP, disc: Discretisation, steps: int):
        if len(disc.intervals) != len(ocp.phases):
            raise ValueError(f"the discretisation has intervals for {len(disc.intervals)} phases; "
                             f"the problem has {len(ocp.phases)}")
        self.ocp = ocp
        self.disc = disc
        self.kind = disc.control_kind
        self.steps = steps
        fmu = ocp.model
        self.nx = nx = fmu.nx
        self.nc = len(ocp.controls)
        self.P = len(ocp.phases)
        self.N = list(disc.intervals)
        self.node0 = np.concatenate([[0], np.cumsum(self.N)])  # first node of each phase
        self.frac = [disc.fractions(p) for p in range(self.P)]  # interval lengths / phase duration
        self.tau = [disc.node_fractions(p) for p in range(self.P)]
        self.interval_frac = np.concatenate(self.frac)
        self.n_nodes = int(self.node0[-1]) + 1
        linear = self.kind == "linear"
        self.nu_phase = [n + 1 if linear else n for n in self.N]  # control values per control
        self.u0 = self.n_nodes * nx + self.nc * np.concatenate([[0], np.cumsum(self.nu_phase)])
        self.T0 = int(self.u0[-1])
        self.n = self.T0 + self.P
        path_signals = {s for c in ocp.path for s in c.signals}
        path_signals |= {ocp.rates[s] for s in path_signals if s in ocp.rates}
        self.signals = sorted(path_signals | set(disc.error_signals)
                              | {s for ph in ocp.phases for c in (*ph.terminal, *ph.penalties) for s in c.signals})
        self.penalised = [p for p, ph in enumerate(ocp.phases) if ph.penalties]
        # at each event: the jump's outputs, then the event constraints' other signals
        self.event_signals = [list(dict.fromkeys([*ph.jump.values(), *(s for c in ph.event for s in c.signals)]))
                              for ph in ocp.phases]
        self.n_internal = 2 * steps - 1  # step midpoints and internal step ends, per interval
        self.sig_index = {s: i for i, s in enumerate(self.signals)}
        self.u_base = ocp.input_vector()
        self.control_index = [fmu.input_names.index(name) for name in ocp.controls]
        self.phase_tunables = self._complete_tunables()
        self.jumps = self._jumps()
        self.jumped_states = sorted({i for _, _, states in self.jumps for i in states})
        self.interval = interval_class(disc.backend)(fmu, ocp.controls, self.signals, steps, self.u_base)
        self._build_rows()
        self.integrator = (SerialIntegrator(self.interval) if disc.workers <= 1
                           else ThreadIntegrator(self.interval, disc.workers) if disc.backend == "compiled"
                           else ProcessIntegrator(self.interval, disc.workers, disc.backend))
        self._cache_x, self._cache_jac = None, False
        self.timing = {"evaluations": 0, "intervals_s": 0.0, "assembly_s": 0.0}

    def _complete_tunables(self) -> list[dict]:
        """Every phase's tunables, each naming every tunable any phase sets (a phase that
        leaves one out has it at its start value), so no phase inherits another's."""
        model = self.ocp.model
        names = {name for ph in self.ocp.phases for name in (*ph.tunables, *ph.jump_tunables)}
        start = {name: model.start_values.get(name, float(model.variable(name).start or 0.0)) for name in names}
        return [{**start, **ph.tunables} for ph in self.ocp.phases]

    def _jumps(self) -> list[tuple[int, int, list[int]]]:
        """Per phase with a jump map: the phase, its last interval and the states that jump."""
        states, last = self.ocp.model.state_names, np.cumsum(self.N) - 1
        return [(p, int(last[p]), [states.index(name) for name in ph.jump])
                for p, ph in enumerate(self.ocp.phases) if ph.jump]

    def _at_event(self, p: int, x: np.ndarray, uc: np.ndarray, names: list[str], derivatives: bool):
        """Signals at phase p's event, at the state x before it and the controls uc there,
        with the phase's tunables and its jump tunables: their values (k,) and (derivatives)
        Jacobians wrt x (k, nx) and uc (k, nc)."""
        fmu, ph = self.ocp.model, self.ocp.phases[p]
        fmu.set_tunable({**self.phase_tunables[p], **ph.jump_tunables})  # each phase's evaluation sets its own
        u = self.u_base.copy()
        u[self.control_index] = uc
        if not derivatives:
            return fmu.outputs_at(x, u, names), None, None
        _, _, _, y, C, D = fmu.jacobian(x, u, list(self.ocp.controls), names)
        return y, C, D

    def _jumped(self, p: int, x: np.ndarray, uc: np.ndarray) -> np.ndarray:
        """The state after phase p's event from the state x before it."""
        jump = self.ocp.phases[p].jump
        after = np.array(x, dtype=float)
        after[[self.ocp.model.state_names.index(name) for name in jump]] = \
            self._at_event(p, x, uc, list(jump.values()), False)[0]
        return after

    # ------------------------------------------------------------ layout

    def node_slice(self, g: int) -> slice:
        return slice(g * self.nx, (g + 1) * self.nx)

    def _control_value_columns(self, p: int, j: int) -> list[int]:
        """Columns of the controls' j-th value in phase p."""
        base = int(self.u0[p]) + j * self.nc
        return list(range(base, base + self.nc))

    def control_columns(self, p: int, k: int) -> tuple[list[int], list[int]]:
        """Columns of u_a, u_b for interval k of phase p (equal for constant control)."""
        if self.kind == "linear":
            return self._control_value_columns(p, k), self._control_value_columns(p, k + 1)
        return self._control_value_columns(p, k), self._control_value_columns(p, k)

    def controls(self, z: np.ndarray, p: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        a, b = self.control_columns(p, k)
        return z[a], z[b]

    def _node_control(self, p: int, k: int) -> list[int]:
        """Columns of the controls acting at node k of phase p (k = N: the phase's last values)."""
        return self._control_value_columns(p, k if self.kind == "linear" else min(k, self.N[p] - 1))

    def _dependency_masks(self) -> None:
        """Structural sparsity from the FMU's declared dependencies: a state at an interval's
        end depends on whatever its derivative's dependency graph reaches from it."""
        fmu, nx = self.ocp.model, self.nx
        md = fmu.model_description
        states = fmu.state_names
        sindex = {name: i for i, name in enumerate(states)}
        controls = list(self.ocp.controls)
        cindex = {name: c for c, name in enumerate(controls)}
        nc = self.nc
        Dx = np.zeros((nx, nx), dtype=bool)
        Du = np.zeros((nx, nc), dtype=bool)
        changing = np.zeros(nx, dtype=bool)  # derivative not identically zero (any dependency)
        for unknown in md.derivatives:
            i = sindex[unknown.variable.derivative.name]
            deps = unknown.dependencies
            changing[i] = deps is None or len(deps) > 0
            names = states + controls if deps is None else [d.name for d in deps]
            for name in names:
                if name in sindex:
                    Dx[i, sindex[name]] = True
                elif name in cindex:
                    Du[i, cindex[name]] = True
        R = np.eye(nx, dtype=bool)
        while True:
            reach = R | ((Dx.astype(int) @ R.astype(int)) > 0)
            if np.array_equal(reach, R):
                break
            R = reach
        via_u = (R.astype(int) @ Du.astype(int)) > 0
        moves = (R.astype(int) @ changing.astype(int)) > 0
        self.defect_mask = np.column_stack([R, via_u, via_u, moves])
        self.defect_mask[self.jumped_states, :] = True  # an event map may depend on every state and the controls
        if self.kind == "constant":
            self.defect_mask[:, nx + nc:nx + 2 * nc] = False  # u_b is u_a: folded into its columns
        outputs = {u.variable.name: u.dependencies for u in md.outputs}
        ns = len(self.signals)
        Yx = np.zeros((ns, nx), dtype=bool)
        Yu = np.zeros((ns, nc), dtype=bool)
        for k, name in enumerate(self.signals):
            if name in sindex:
                Yx[k, sindex[name]] = True
                continue
            if name in cindex:
                Yu[k, cindex[name]] = True
                continue
            deps = outputs[name]
            for d in (states + controls) if deps is None else [d.name for d in deps]:
                if d in sindex:
                    Yx[k, sindex[d]] = True
                elif d in cindex:
                    Yu[k, cindex[d]] = True
        through = (Yx.astype(int) @ R.astype(int)) > 0
        sig_u = Yu | ((Yx.astype(int) @ via_u.astype(int)) > 0)
        sig_T = (Yx.astype(int) @ moves.astype(int)) > 0
        self.interval_signal_mask = np.column_stack([through, sig_u, sig_u, sig_T])
        if self.kind == "constant":
            self.interval_signal_mask[:, nx + nc:nx + 2 * nc] = False
        self.node_signal_mask = np.column_stack([Yx, Yu])

    def _constraint_mask(self, c: Constraint, signal_mask: np.ndarray) -> np.ndarray:
        """Columns a constraint can depend on: those of its signals and of their rates."""
        names = set(c.signals) | {self.ocp.rates[n] for n in c.signals if n in self.ocp.rates}
        names &= set(self.sig_index)
        return np.any([signal_mask[self.sig_index[n]] for n in names], axis=0)

    def _build_rows(self) -> None:
        """The constraint rows and the Jacobian's sparsity (rows, cols): per interval its
        defects then its internal path points, then the path constraints at every node,
        the terminal constraints and the event constraints; each block's entries come from
        its z columns through the dependency masks, for all intervals (nodes) at once."""
        ocp, nx = self.ocp, self.nx
        self._dependency_masks()
        self.defect_mask_ext = np.column_stack([self.defect_mask, np.ones(nx, dtype=bool)])
        self.path_internal_masks = [self._constraint_mask(c, self.interval_signal_mask) for c in ocp.path]
        self.path_node_masks = [self._constraint_mask(c, self.node_signal_mask) for c in ocp.path]
        self.terminal_masks = [[self._constraint_mask(c, self.node_signal_mask) for c in ph.terminal]
                               for ph in ocp.phases]
        rows, cols, starts = [], [], {}
        r = self._interval_rows(rows, cols, starts)
        r = self._node_rows(r, rows, cols, starts)
        self.terminal_rows = []
        for p, ph in enumerate(ocp.phases):
            g = int(self.node0[p + 1])
            zcols = list(range(g * nx, (g + 1) * nx)) + self._node_control(p, self.N[p])
            self.terminal_rows.append((r, p, g, zcols))
            for mask in self.terminal_masks[p]:
                r = self._append_row(rows, cols, r, np.array(zcols)[mask])
        self.event_rows = []
        self.event_mask = np.ones(nx + 2 * self.nc + 1, dtype=bool)  # all of the last interval's columns
        if self.kind == "constant":
            self.event_mask[nx + self.nc:nx + 2 * self.nc] = False  # u_b is u_a
        last = np.cumsum(self.N) - 1
        for p, ph in enumerate(ocp.phases):
            zcols = self.defect_rows[int(last[p])][3]  # the last interval's
            self.event_rows.append((r, p, int(last[p]), sum(len(c) for c in cols)))
            for _ in ph.event:
                r = self._append_row(rows, cols, r, np.array(zcols)[self.event_mask])
        self.m = r
        self.rows, self.cols = np.concatenate(rows).astype(int), np.concatenate(cols).astype(int)
        self._index_maps({k: np.array(v) for k, v in starts.items()})

    @staticmethod
    def _append_row(rows: list, cols: list, r: int, row_cols: np.ndarray) -> int:
        rows.append(np.full(len(row_cols), r))
        cols.append(row_cols)
        return r + 1

    def _interval_rows(self, rows: list, cols: list, starts: dict) -> int:
        """Every interval's block: its nx defects (their z columns and the next node's
        state), then at each internal point each path constraint. Returns the next row."""
        nx, Q, npath = self.nx, self.n_internal, len(self.ocp.path)
        self.defect_rows, self.internal_rows = [], []
        zcols = []
        for p in range(self.P):
            for k in range(self.N[p]):
                g = int(self.node0[p]) + k
                a, b = self.control_columns(p, k)
                zcols.append(list(range(g * nx, (g + 1) * nx)) + a + b + [self.T0 + p])
        Z = np.array(zcols)  # (intervals, nx + 2 nc + 1)
        n_int = len(Z)
        nxt = Z[:, :1] + nx + np.arange(nx)  # the next node's state, a column per defect row
        ext = np.concatenate([np.broadcast_to(Z[:, None, :], (n_int, nx, Z.shape[1])), nxt[:, :, None]], axis=2)
        defect_i = np.nonzero(self.defect_mask_ext)[0]
        block_cols = [ext[:, self.defect_mask_ext]]
        block_rows = [defect_i]
        internal = [(Z[:, mask], np.full(int(mask.sum()), nx + q * npath + c))
                    for q in range(Q) for c, mask in enumerate(self.path_internal_masks)]
        block_cols += [z for z, _ in internal]
        block_rows += [o for _, o in internal]
        C = np.concatenate(block_cols, axis=1)  # (intervals, entries per interval)
        height = nx + Q * npath
        first = height * np.arange(n_int)
        rows.append((first[:, None] + np.concatenate(block_rows)).ravel())
        cols.append(C.ravel())
        per = C.shape[1]
        starts["defect"] = np.column_stack([first, per * np.arange(n_int)])
        starts["internal"] = starts["defect"] + [nx, len(defect_i)]
        i = 0
        for p in range(self.P):
            for k in range(self.N[p]):
                self.defect_rows.append((int(first[i]), p, k, zcols[i]))
                if npath:
                    self.internal_rows.append((int(first[i]) + nx, p, k, zcols[i]))
                i += 1
        return height * n_int

    def _node_rows(self, r: int, rows: list, cols: list, starts: dict) -> int:
        """Each path constraint at every node (from row r), on the node's state and the
        controls acting there. Returns the next row."""
        nx, npath = self.nx, len(self.ocp.path)
        self.node_rows = []
        zcols = []
        for g in range(self.n_nodes):
            p = min(int(np.searchsorted(self.node0, g, side="right")) - 1, self.P - 1)
            k = g - int(self.node0[p])
            zcols.append(list(range(g * nx, (g + 1) * nx)) + self._node_control(p, k))
            self.node_rows.append((r + g * npath, g, p, k, zcols[-1]))
        Z = np.array(zcols)
        parts = [(Z[:, mask], np.full(int(mask.sum()), c)) for c, mask in enumerate(self.path_node_masks)]
        C = np.concatenate([z for z, _ in parts], axis=1) if parts else np.zeros((len(Z), 0), dtype=int)
        offsets = np.concatenate([o for _, o in parts]) if parts else np.zeros(0, dtype=int)
        first = r + npath * np.arange(self.n_nodes)
        rows.append((first[:, None] + offsets).ravel())
        cols.append(C.ravel())
        entry0 = sum(len(c) for c in cols[:-1])
        starts["node"] = np.column_stack([first, entry0 + C.shape[1] * np.arange(self.n_nodes)])
        return r + npath * self.n_nodes

    def _index_maps(self, starts: dict) -> None:
        """Constraint rows and Jacobian entries of every interval, internal point and node, as
        index arrays, so that an evaluation fills them without a loop over entries."""
        nx, Q = self.nx, self.n_internal
        defect = np.array(starts["defect"])
        per_defect = int(self.defect_mask_ext.sum())
        self.defect_g = defect[:, :1] + np.arange(nx)
        self.defect_jac = defect[:, 1:] + np.arange(per_defect)
        counts = [int(m.sum()) for m in self.path_internal_masks]
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        self.internal_g, self.internal_jac = [], []
        if self.ocp.path:
            internal = np.array(starts["internal"])
            npath = len(self.ocp.path)
            for c, count in enumerate(counts):
                self.internal_g.append(internal[:, :1] + np.arange(Q) * npath + c)
                first = internal[:, 1, None] + np.arange(Q) * offsets[-1] + offsets[c]
                self.internal_jac.append(first[:, :, None] + np.arange(count))
        node = np.array(starts["node"])
        counts = [int(m.sum()) for m in self.path_node_masks]
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        self.node_g = [node[:, 0] + c for c in range(len(counts))]
        self.node_jac = [node[:, 1, None] + offsets[c] + np.arange(count) for c, count in enumerate(counts)]
        self.interval_phase = np.repeat(np.arange(self.P), self.N)
        terminal = sum(int(m.sum()) for masks in self.terminal_masks for m in masks)
        self.terminal_jac0 = self.event_rows[0][3] - terminal  # the terminal constraints' first Jacobian entry
        columns = [self.control_columns(p, k) for p in range(self.P) for k in range(self.N[p])]
        self.interval_ua = np.array([a for a, _ in columns])  # (intervals, nc): z columns of u_a, u_b, x0
        self.interval_ub = np.array([b for _, b in columns])
        self.interval_node = np.concatenate([int(self.node0[p]) + np.arange(self.N[p]) for p in range(self.P)])
        self.interval_x0 = self.interval_node[:, None] * self.nx + np.arange(self.nx)

    # ------------------------------------------------------------ bounds and guess

    def bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        ocp, nx = self.ocp, self.nx
        lb, ub = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        names = self.ocp.model.state_names
        for name, (lo, hi) in ocp.state_bounds.items():
            i = names.index(name)
            lb[i:self.n_nodes * nx:nx] = lo
            ub[i:self.n_nodes * nx:nx] = hi
        lb[:nx] = ub[:nx] = ocp.x_initial
        for c, name in enumerate(ocp.controls):
            lo, hi = ocp.control_bounds.get(name, (-np.inf, np.inf))
            lb[self.n_nodes * nx + c:self.T0:self.nc] = lo
            ub[self.n_nodes * nx + c:self.T0:self.nc] = hi
        for p, ph in enumerate(ocp.phases):
            lb[self.T0 + p], ub[self.T0 + p] = ph.duration_bounds
        cl, cu = np.zeros(self.m), np.zeros(self.m)
        for c_i, c in enumerate(ocp.path):
            for at in (self.internal_g[c_i], self.node_g[c_i]):
                cl[at], cu[at] = c.lower, c.upper
        for (r, p, _, _), ph in zip(self.terminal_rows, ocp.phases):
            for c_i, c in enumerate(ph.terminal):
                cl[r + c_i], cu[r + c_i] = c.lower, c.upper
        for (r, *_), ph in zip(self.event_rows, ocp.phases):
            for c_i, c in enumerate(ph.event):
                cl[r + c_i], cu[r + c_i] = c.lower, c.upper
        return lb, ub, cl, cu

    def scaling(self) -> tuple[np.ndarray, np.ndarray]:
        """Variable and constraint scale factors (IPOPT multiplies by these)."""
        nom = self.ocp.model.nominals
        xs = np.ones(self.n)
        xs[: self.n_nodes * self.nx] = np.tile(1.0 / nom, self.n_nodes)
        xs[self.T0:] = 0.1
        gs = np.ones(self.m)
        gs[self.defect_g] = 1.0 / nom
        for c_i, c in enumerate(self.ocp.path):
            gs[self.internal_g[c_i]] = gs[self.node_g[c_i]] = 1.0 / c.scale
        for rows, name in ((self.terminal_rows, "terminal"), (self.event_rows, "event")):
            for (r, *_), ph in zip(rows, self.ocp.phases):
                for c_i, c in enumerate(getattr(ph, name)):
                    gs[r + c_i] = 1.0 / c.scale
        return xs, gs

    def guess(self) -> np.ndarray:
        """Zero control, phase durations as given, node states on the trajectory of that
        control. Integrated adaptively: the RK4 steps are chosen for the optimum's path and
        can be unstable along one so far from it."""
        z = np.zeros(self.n)
        x = np.array(self.ocp.x_initial, dtype=float)
        z[self.node_slice(0)] = x
        for p, ph in enumerate(self.ocp.phases):
            z[self.T0 + p] = ph.duration_guess
            self._set_phase(p)
            t = ph.duration_guess * self.tau[p]
            zero = ControlTable(tuple(self.ocp.controls), t[[0, -1]], np.zeros((2, self.nc)))
            states, _ = integrate(self.ocp.model, x, t, zero, self.u_base, GUESS_RTOL)
            if ph.jump:
                states[-1] = self._jumped(p, states[-1], np.zeros(self.nc))
            nodes = int(self.node0[p]) + np.arange(1, self.N[p] + 1)
            z[nodes[:, None] * self.nx + np.arange(self.nx)] = states[1:]
            x = states[-1]
        return z

    # ------------------------------------------------------------ evaluation

    def _set_phase(self, p: int) -> None:
        if self.phase_tunables[p]:
            self.ocp.model.set_tunable(self.phase_tunables[p])

    def _constraint_values(self, c: Constraint, y: np.ndarray, dy: np.ndarray | None):
        """A constraint at many points: values (k,) and gradients (k, ...) from signals y (k, ns)
        and their derivatives dy (k, ns, ...); gradients None without dy."""
        idx = [self.sig_index[s] for s in c.signals]
        v, dg = c.g(y[:, idx])
        return v, None if dy is None else np.einsum("ps,ps...->p...", dg, dy[:, idx])

    def evaluate(self, z: np.ndarray, derivatives: bool = True) -> None:
        """Computes the constraints at z, and their Jacobian when derivatives (cached: the
        values alone cost a small part of the sensitivities, and IPOPT asks for the
        Jacobian only at the points it accepts)."""
        if self._cache_x is not None and np.array_equal(z, self._cache_x) and (self._cache_jac or not derivatives):
            return
        try:
            self._evaluate(z, derivatives)
        except (FMUDiscard, IntegrationFailed, FloatingPointError, np.linalg.LinAlgError):
            # outside the model's domain: IPOPT backtracks from a point it cannot evaluate
            self.g = np.full(self.m, np.nan)
            self.jac = np.zeros(len(self.rows))
        self._cache_x, self._cache_jac = z.copy(), derivatives

    def _batches(self, z: np.ndarray) -> list[Batch]:
        """The intervals at z, one batch per phase."""
        batches = []
        for p in range(self.P):
            i = self._phase_intervals(p)
            batches.append(Batch(self.phase_tunables[p], z[self.interval_x0[i]], z[self.interval_ua[i]],
                                 z[self.interval_ub[i]], z[self.T0 + p] * self.frac[p]))
        return batches

    def _evaluate(self, z: np.ndarray, derivatives: bool) -> None:
        self.g = np.zeros(self.m)
        self.jac = np.zeros(len(self.rows))
        t0 = time.perf_counter()
        res = self.integrator.integrate(self._batches(z), derivatives)
        t1 = time.perf_counter()
        self.timing["evaluations"] += 1
        self.timing["intervals_s"] += t1 - t0
        ends = self._at_events(z, res)
        self._defects(z, res, ends)
        self._events(ends)
        if self.ocp.path:
            self._internal(res, z[self.T0 + self.interval_phase] * self.interval_frac)
        self._nodes(z, res)
        self.timing["assembly_s"] += time.perf_counter() - t1
        if not np.all(np.isfinite(self.g)):
            raise FloatingPointError("non-finite constraint value")

    def _at_events(self, z: np.ndarray, res: IntervalBatch) -> dict:
        """Per phase with a jump or event constraints: its event signals at the state its last
        interval ends in, and (with sensitivities) their derivatives wrt that interval's
        (x0, u_a, u_b, h)."""
        nx, nc = self.nx, self.nc
        last, out = np.cumsum(self.N) - 1, {}
        for p, names in enumerate(self.event_signals):
            if not names:
                continue
            i = int(last[p])
            y, C, D = self._at_event(p, res.x_end[i], z[self.interval_ub[i]], names, res.dx_end is not None)
            through = None
            if C is not None:
                through = C @ res.dx_end[i]
                through[:, nx + nc:nx + 2 * nc] += D  # the controls at the event: the interval's end values
            out[p] = (y, through)
        return out

    def _defects(self, z: np.ndarray, res: IntervalBatch, ends: dict) -> None:
        """Shooting defects x_{k+1} - x_end(x_k, u, T) and their Jacobian, all intervals at once;
        at a phase's event, x_{k+1} - jump(x_end)."""
        nx = self.nx
        x_end, dx_end = res.x_end, res.dx_end
        if self.jumps:
            x_end, dx_end = x_end.copy(), None if dx_end is None else dx_end.copy()
            for p, i, states in self.jumps:
                y, through = ends[p]
                x_end[i][states] = y[:len(states)]
                if dx_end is not None:
                    dx_end[i][states] = through[:len(states)]
        self.g[self.defect_g] = z[self.interval_x0 + nx] - x_end  # the next node's state
        if dx_end is not None:
            dz = self._to_variables(dx_end)
            ext = np.concatenate([-dz, np.ones((len(dz), nx, 1))], axis=2)
            self.jac[self.defect_jac] = ext[:, self.defect_mask_ext]

    def _events(self, ends: dict) -> None:
        """Event constraints on the state each phase's last interval ends in (before any jump)."""
        count = int(self.event_mask.sum())
        for (r, p, i, entry), ph in zip(self.event_rows, self.ocp.phases):
            if not ph.event:
                continue
            names = self.event_signals[p]
            y, through = ends[p]
            dy = None if through is None else self._to_variables(through[None], self.interval_frac[i])[0]
            for c_i, con in enumerate(ph.event):
                idx = [names.index(name) for name in con.signals]
                vals, dg = con.g(y[None, idx])
                self.g[r + c_i] = vals[0]
                if dy is not None:
                    self.jac[entry:entry + count] = (dg[0] @ dy[idx])[self.event_mask]
                    entry += count

    def _internal(self, res: IntervalBatch, h: np.ndarray) -> None:
        """Path constraints at every step midpoint and internal step end of every interval."""
        sig, dsig = self._internal_signals(res, h)
        n, Q = sig.shape[:2]
        flat_sig = sig.reshape(n * Q, -1)
        flat_dsig = None if dsig is None else self._to_variables(dsig).reshape(n * Q, *dsig.shape[2:])
        for c, (con, mask) in enumerate(zip(self.ocp.path, self.path_internal_masks)):
            vals, grads = self._constraint_values(con, flat_sig, flat_dsig)
            self.g[self.internal_g[c]] = vals.reshape(n, Q)
            if grads is not None:
                self.jac[self.internal_jac[c]] = grads.reshape(n, Q, -1)[:, :, mask]

    def _signals_by_phase(self, rows: list, z: np.ndarray, derivatives: bool):
        """Signals (k, ns) and, when derivatives, their Jacobian wrt (x, u) (k, ns, nx + nc)
        at the nodes of `rows` (global node, phase and z columns each), a batch per phase."""
        nx, ns = self.nx, len(self.signals)
        y = np.zeros((len(rows), ns))
        dy = np.zeros((len(rows), ns, nx + self.nc)) if derivatives else None
        phases = np.array([p for _, p, _ in rows])
        for p in np.unique(phases):
            which = np.flatnonzero(phases == p)
            self._set_phase(int(p))
            x = np.array([z[self.node_slice(rows[i][0])] for i in which])
            uc = np.array([z[rows[i][2][nx:]] for i in which])
            yp, C, D = self.interval.signals_batch(x, uc, derivatives)
            y[which] = yp
            if derivatives:
                dy[which] = np.concatenate([C, D], axis=2)
        return y, dy

    def _node_signals(self, z: np.ndarray, res: IntervalBatch):
        """Signals (n_nodes, ns) and, with the sensitivities, their Jacobian wrt the node's
        (x, u) (n_nodes, ns, nx + nc) at every node: where an interval starts, that
        interval's first signals (the same point, controls and tunables); at the last node,
        evaluated there."""
        nx, nc = self.nx, self.nc
        derivatives = res.dsignals is not None
        y = np.empty((self.n_nodes, len(self.signals)))
        dy = np.empty((self.n_nodes, len(self.signals), nx + nc)) if derivatives else None
        y[self.interval_node] = res.signals[:, 0]
        if derivatives:
            dy[self.interval_node] = res.dsignals[:, 0, :, :nx + nc]  # at tau = 0 u_b has no part
        _, g, p, _, zcols = self.node_rows[-1]
        y[g:], last = self._signals_by_phase([(g, p, zcols)], z, derivatives)
        if derivatives:
            dy[g:] = last
        return y, dy

    def _nodes(self, z: np.ndarray, res: IntervalBatch) -> None:
        """Path constraints at every node and terminal constraints at every phase end."""
        derivatives = res.dsignals is not None
        y, dy = self._node_signals(z, res)
        for c, (con, mask) in enumerate(zip(self.ocp.path, self.path_node_masks)):
            vals, grads = self._constraint_values(con, y, dy)
            self.g[self.node_g[c]] = vals
            if grads is not None:
                self.jac[self.node_jac[c]] = grads[:, mask]
        ends = [(gn, p, zcols) for (_, p, gn, zcols) in self.terminal_rows]  # a phase's end: its own tunables
        y, dy = self._signals_by_phase(ends, z, derivatives)
        entry = self.terminal_jac0
        for (r, p, _, _), ph in zip(self.terminal_rows, self.ocp.phases):
            for c_i, (con, mask) in enumerate(zip(ph.terminal, self.terminal_masks[p])):
                vals, grads = self._constraint_values(con, y[p:p + 1], None if dy is None else dy[p:p + 1])
                self.g[r + c_i] = vals[0]
                count = int(mask.sum())
                if grads is not None:
                    self.jac[entry:entry + count] = grads[0, mask]
                entry += count

    def close(self) -> None:
        """Stops the worker processes, if any."""
        self.integrator.close()

    def _internal_signals(self, res: IntervalBatch, h: np.ndarray):
        """Signals at each step midpoint and internal step end of every interval, in that
        order, with their derivatives wrt (x0, u_a, u_b, h) when computed:
        (intervals, 2M - 1, ns[, nz])."""
        M, T_col = self.steps, self.nx + 2 * self.nc
        s, ds = res.signals, res.dsignals
        mid = 0.5 * (s[:, :-1] + s[:, 1:])
        dmid = None if ds is None else 0.5 * (ds[:, :-1] + ds[:, 1:])
        for name, rate in self.ocp.rates.items():
            if name in self.sig_index and rate in self.sig_index:
                i, q = self.sig_index[name], self.sig_index[rate]
                dt = (h / M)[:, None]
                mid[:, :, i] += dt / 8.0 * (s[:, :-1, q] - s[:, 1:, q])
                if ds is not None:
                    dmid[:, :, i] += dt[:, :, None] / 8.0 * (ds[:, :-1, q] - ds[:, 1:, q])
                    dmid[:, :, i, T_col] += (s[:, :-1, q] - s[:, 1:, q]) / (8.0 * M)
        sig = np.empty((len(s), self.n_internal) + s.shape[2:])
        sig[:, 0::2], sig[:, 1::2] = mid, s[:, 1:-1]
        if ds is None:
            return sig, None
        dsig = np.empty((len(s), self.n_internal) + ds.shape[2:])
        dsig[:, 0::2], dsig[:, 1::2] = dmid, ds[:, 1:-1]
        return sig, dsig

    def _to_variables(self, d: np.ndarray, frac: np.ndarray | float | None = None) -> np.ndarray:
        """Derivatives wrt (x0, u_a, u_b, h) of every interval (first axis; or of one whose
        length is the fraction `frac` of its phase) -> wrt the decision variables (x0, u_a,
        u_b, T_p); a constant control has u_a = u_b, so their columns add up."""
        nx, nc = self.nx, self.nc
        d = d.copy()
        frac = self.interval_frac if frac is None else np.atleast_1d(frac)
        d[..., nx + 2 * nc] *= frac.reshape((-1,) + (1,) * (d.ndim - 2))
        if self.kind == "constant":
            d[..., nx:nx + nc] += d[..., nx + nc:nx + 2 * nc]
            d[..., nx + nc:nx + 2 * nc] = 0.0
        return d

    def integration_error(self, z: np.ndarray) -> float:
        """Largest change of the discretisation's error signals at any interval end when each
        interval is integrated with twice the RK4 steps: an estimate of the shooting
        integrator's error."""
        idx = [self.sig_index[name] for name in self.disc.error_signals]
        worst = 0.0
        for p, b in enumerate(self._batches(z)):
            self._set_phase(p)
            _, coarse = self.interval.ends(b.x0, b.u_a, b.u_b, b.h, self.steps)
            _, fine = self.interval.ends(b.x0, b.u_a, b.u_b, b.h, 2 * self.steps)
            worst = max(worst, float(np.max(np.abs(coarse[:, idx] - fine[:, idx]))))
        return worst

    # ------------------------------------------------------------ cost

    def _cost_terms(self, z: np.ndarray):
        """Per interval: its control columns, its phase and the cost with its derivatives."""
        ca, cb, phase = self.interval_ua, self.interval_ub, self.interval_phase  # (intervals, nc), (intervals,)
        h = z[self.T0 + phase] * self.interval_frac
        return ca, cb, phase, self.ocp.cost.intervals(z[ca], z[cb], h)

    def _penalty_terms(self, z: np.ndarray, derivatives: bool) -> list:
        """Per penalty: its phase's end-node z columns, weight, residual and (derivatives)
        the residual's gradient wrt those columns."""
        terms = []
        for p in self.penalised:
            _, _, g, zcols = self.terminal_rows[p]
            y, dy = self._signals_by_phase([(g, p, zcols)], z, derivatives)
            for pen in self.ocp.phases[p].penalties:
                idx = [self.sig_index[name] for name in pen.signals]
                r, dr = pen.r(y[:, idx])
                terms.append((zcols, pen.weight, float(r[0]), None if dy is None else dr[0] @ dy[0, idx]))
        return terms

    def objective(self, z: np.ndarray) -> float:
        penalties = sum(w * r * r for _, w, r, _ in self._penalty_terms(z, False))
        return float(np.sum(self._cost_terms(z)[3][0])) + penalties

    def gradient(self, z: np.ndarray) -> np.ndarray:
        ca, cb, phase, (_, da, db, dh) = self._cost_terms(z)
        grad = np.zeros(self.n)
        np.add.at(grad, ca, da)
        np.add.at(grad, cb, db)
        np.add.at(grad, self.T0 + phase, dh * self.interval_frac)
        for zcols, w, r, dr in self._penalty_terms(z, True):
            grad[zcols] += 2.0 * w * r * dr
        return grad

    def _cost_hessian_layout(self) -> None:
        """The lower-triangle entries of the cost's Hessian (rows, cols) and, for every
        interval's local (a, b, T) pair that lands on or below the diagonal, its entry."""
        local = np.hstack([self.interval_ua, self.interval_ub, (self.T0 + self.interval_phase)[:, None]])
        gi = np.broadcast_to(local[:, :, None], local.shape + local.shape[1:2])
        gj = np.broadcast_to(local[:, None, :], gi.shape)
        self._hess_keep = (gi >= gj).ravel()
        keys = [gi.ravel()[self._hess_keep] * self.n + gj.ravel()[self._hess_keep]]
        self._pen_keep = []
        for p in self.penalised:  # each penalty's Gauss-Newton block on its end node's columns
            zcols = np.array(self.terminal_rows[p][3])
            pi, pj = np.meshgrid(zcols, zcols, indexing="ij")
            keep = (pi >= pj).ravel()
            self._pen_keep.append(keep)
            keys.append(pi.ravel()[keep] * self.n + pj.ravel()[keep])
        unique, entry = np.unique(np.concatenate(keys), return_inverse=True)
        self._hess_entry, self._pen_entry = entry[:len(keys[0])], entry[len(keys[0]):]
        self.hess_rows, self.hess_cols = unique // self.n, unique % self.n

    def hessian_structure(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of the cost Hessian's lower triangle."""
        if not hasattr(self, "_hess_entry"):
            self._cost_hessian_layout()
        return self.hess_rows, self.hess_cols

    def cost_hessian(self, z: np.ndarray) -> np.ndarray:
        """The cost's exact Hessian at z, as values on hessian_structure(): the per-interval
        second derivatives wrt (u_a, u_b, T), h = f T for an interval of fraction f, summed
        where intervals share a variable, and the penalties' Gauss-Newton blocks."""
        self.hessian_structure()
        ca, cb, phase, _ = self._cost_terms(z)
        f = self.interval_frac
        H = self.ocp.cost.interval_hessians(z[ca], z[cb], z[self.T0 + phase] * f)
        H[:, -1, :] *= f[:, None]
        H[:, :, -1] *= f[:, None]
        values = np.bincount(self._hess_entry, H.reshape(-1)[self._hess_keep], len(self.hess_rows))
        return values + self._penalty_hessian(z)

    def _penalty_hessian(self, z: np.ndarray) -> np.ndarray:
        """The penalties' Gauss-Newton Hessian 2 w dr^T dr (the residuals' curvature left
        out, as the constraints' is), as values on hessian_structure()."""
        values, blocks = [], {}
        for zcols, w, _, dr in self._penalty_terms(z, True):
            key = tuple(zcols)
            blocks[key] = blocks.get(key, 0.0) + 2.0 * w * np.outer(dr, dr)
        for keep, block in zip(self._pen_keep, blocks.values()):
            values.append(block.ravel()[keep])
        if not values:
            return 0.0
        return np.bincount(self._pen_entry, np.concatenate(values), len(self.hess_rows))

    # ------------------------------------------------------------ results

    def plan(self, z: np.ndarray, result=None) -> Plan:
        """The plan at z: per phase node times (s), node states and control values; with
        the IPOPT result, also its NLP point (for an exact warm start) and its multipliers
        as functions of time (for a warm start on another mesh or from a later time)."""
        phases, t = [], 0.0
        for p in range(self.P):
            T, N, g0 = z[self.T0 + p], self.N[p], int(self.node0[p])
            times = t + T * self.tau[p]
            states = np.array([z[self.node_slice(g0 + k)] for k in range(N + 1)])
            u = z[int(self.u0[p]):int(self.u0[p + 1])].reshape(self.nu_phase[p], self.nc)
            duals = self._phase_duals(p, times, result) if result is not None else None
            phases.append(PhasePlan(times, states, u[:, 0].copy() if self.nc == 1 else u.copy(), duals))
            t += T
        point = None
        if result is not None:
            point = NLPPoint(result.z.copy(), result.multipliers_g, result.multipliers_lower, result.multipliers_upper,
                             self.n, self.m, result.hessian)
        return Plan(tuple(phases), self.kind, point, tuple(self.ocp.controls), self.steps)

    # ------------------------------------------------------------ multipliers on a time axis

    def _phase_intervals(self, p: int) -> np.ndarray:
        """Indices of phase p's intervals among all intervals."""
        return np.flatnonzero(self.interval_phase == p)

    def _path_points(self, p: int, times: np.ndarray):
        """Phase p's path-constraint points in time order: their times (s), their rows
        (points, n_path) and the spacing of each (s, the length of the interval it lies in
        over the points per interval). Within each interval: its start node, then its
        internal points; the phase's last node only in the last phase (an event node opens
        the next phase)."""
        npath, Q = len(self.ocp.path), self.n_internal
        h = np.diff(times)
        t_int = times[:-1, None] + h[:, None] * (np.arange(1, Q + 1) / (Q + 1))[None, :]
        nodes = int(self.node0[p]) + np.arange(self.N[p])
        rows_node = np.stack([self.node_g[c][nodes] for c in range(npath)], axis=-1)  # (N, npath)
        rows_int = np.stack([self.internal_g[c][self._phase_intervals(p)] for c in range(npath)], axis=-1)
        t_all = np.concatenate([times[:-1, None], t_int], axis=1).ravel()
        rows = np.concatenate([rows_node[:, None, :], rows_int], axis=1).reshape(-1, npath)
        spacing = np.repeat(h / (Q + 1), Q + 1)
        if p == self.P - 1:
            t_all = np.append(t_all, times[-1])
            rows = np.vstack([rows, [self.node_g[c][self.n_nodes - 1] for c in range(npath)]])
            spacing = np.append(spacing, h[-1] / (Q + 1))
        return t_all, rows, spacing[:, None]

    def _node_spacing(self, p: int, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What a node's and a control value's bound multipliers are densities over (s): the
        mean length of a node's adjacent intervals; a constant control's interval."""
        h = np.diff(times)
        nodes = 0.5 * (np.concatenate([h[:1], h]) + np.concatenate([h, h[-1:]]))
        return nodes[:, None], (nodes if self.kind == "linear" else h)[:, None]

    def _phase_duals(self, p: int, times: np.ndarray, res) -> PhaseDuals:
        """Phase p's multipliers at a solution, as functions of time (see PhaseDuals)."""
        lam, zl, zu = res.multipliers_g, res.multipliers_lower, res.multipliers_upper
        nx = self.nx
        at_nodes, at_controls = self._node_spacing(p, times)
        defect = lam[self.defect_g[self._phase_intervals(p)]]
        nodes = int(self.node0[p]) + np.arange(self.N[p] + 1)
        states = nodes[:, None] * nx + np.arange(nx)
        if p == 0:
            states[0] = states[1]  # node 0 is fixed: its bound multipliers are no density
        controls = np.arange(int(self.u0[p]), int(self.u0[p + 1])).reshape(-1, self.nc)
        if self.ocp.path:
            path_t, rows, spacing = self._path_points(p, times)
            path = lam[rows] / spacing
        else:
            path_t, path = times.copy(), np.zeros((len(times), 0))
        r, e = self.terminal_rows[p][0], self.event_rows[p][0]
        return PhaseDuals(np.vstack([defect[:1], defect]), path_t, path, zl[states] / at_nodes,
                          zu[states] / at_nodes, zl[controls] / at_controls, zu[controls] / at_controls,
                          lam[r:r + len(self.ocp.phases[p].terminal)].copy(),
                          np.array([zl[self.T0 + p], zu[self.T0 + p]]), lam[e:e + len(self.ocp.phases[p].event)].copy())

    def _duals_from(self, plan: Plan) -> dict:
        """IPOPT multipliers for this mesh from a plan's multipliers, each phase's mapped by
        the fraction of the phase elapsed."""
        lam, zl, zu = np.zeros(self.m), np.zeros(self.n), np.zeros(self.n)
        nx = self.nx
        for p, ph in enumerate(plan.phases):
            d, T = ph.duals, ph.duration
            tau = self.tau[p]
            times = T * tau
            at_nodes, at_controls = self._node_spacing(p, times)

            def at(values, where, from_t, ph=ph):
                return _at_fractions(values, where, (np.asarray(from_t) - ph.t[0]) / ph.duration)

            intervals = self._phase_intervals(p)
            lam[self.defect_g[intervals]] = at(d.defect, tau[1:], ph.t)
            if self.ocp.path:
                path_t, rows, spacing = self._path_points(p, times)
                lam[rows] = at(d.path, path_t / T, d.path_t) * spacing
            r = self.terminal_rows[p][0]
            lam[r:r + len(d.terminal)] = d.terminal
            e = self.event_rows[p][0]
            lam[e:e + len(d.event)] = d.event
            nodes = int(self.node0[p]) + np.arange(self.N[p] + 1)
            states = nodes[:, None] * nx + np.arange(nx)
            zl[states] = at(d.state_lower, tau, ph.t) * at_nodes
            zu[states] = at(d.state_upper, tau, ph.t) * at_nodes
            control_tau = tau if self.kind == "linear" else 0.5 * (tau[:-1] + tau[1:])
            controls = np.arange(int(self.u0[p]), int(self.u0[p + 1])).reshape(-1, self.nc)
            ct = ph.control_times(plan.control_kind)
            zl[controls] = at(d.control_lower, control_tau, ct) * at_controls
            zu[controls] = at(d.control_upper, control_tau, ct) * at_controls
            zl[self.T0 + p], zu[self.T0 + p] = d.duration
        return {"lambda": lam, "zl": zl, "zu": zu}

    def _duals_fit(self, plan: Plan) -> bool:
        """Whether the plan's multipliers are those of a problem with these constraints."""
        return all(ph.duals is not None and ph.duals.defect.shape[1] == self.nx
                   and ph.duals.path.shape[1] == len(self.ocp.path) and len(ph.duals.terminal) == len(mine.terminal)
                   and len(ph.duals.event) == len(mine.event)
                   for ph, mine in zip(plan.phases, self.ocp.phases))

    def point_from(self, plan: Plan) -> tuple[np.ndarray, dict | None]:
        """Initial point from a plan: exactly, with its multipliers, when it solved an NLP of
        this shape and mesh; otherwise its states, controls and durations interpolated onto this
        mesh, with its multipliers where it has them (a solved plan, or the rest of one)."""
        pt = plan.point
        if pt is not None and (pt.n, pt.m, plan.intervals, plan.control_kind) == (self.n, self.m, tuple(self.N),
                                                                                    self.kind) \
                and self._duals_fit(plan) and all(ph.on_mesh(tau) for ph, tau in zip(plan.phases, self.tau)):
            return pt.z.copy(), {"lambda": pt.multipliers_g, "zl": pt.multipliers_lower, "zu": pt.multipliers_upper}
        nc = 1 if plan.phases[0].u.ndim == 1 else plan.phases[0].u.shape[1]
        other_controls = plan.controls and tuple(plan.controls) != tuple(self.ocp.controls)
        if len(plan.phases) != self.P or plan.phases[0].x.shape[1] != self.nx or nc != self.nc or other_controls:
            raise ValueError("the plan has other phases, states or controls than this problem: "
                             "cannot warm-start from it")
        z = np.zeros(self.n)
        for p, ph in enumerate(plan.phases):
            tau_old = (ph.t - ph.t[0]) / (ph.t[-1] - ph.t[0])
            tau = self.tau[p]
            nodes = int(self.node0[p]) + np.arange(self.N[p] + 1)
            z[nodes[:, None] * self.nx + np.arange(self.nx)] = _at_fractions(ph.x, tau, tau_old)
            at = tau if self.kind == "linear" else 0.5 * (tau[:-1] + tau[1:])
            u = ph.control(ph.t[0] + at * ph.duration, plan.control_kind)
            z[int(self.u0[p]):int(self.u0[p + 1])] = np.ravel(u)
            z[self.T0 + p] = ph.duration
        z[self.node_slice(0)] = self.ocp.x_initial
        return z, self._duals_from(plan) if self._duals_fit(plan) else None
