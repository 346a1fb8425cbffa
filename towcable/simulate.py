"""Open-loop simulation of a reel-acceleration profile with fmpy's CVode."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from towcable.model import VariableTable


class SimulationError(RuntimeError):
    """The simulation could not be completed; the message says where and why."""


def reel_profile_from_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Reads (time s, u_reel m/s^2) rows; a header line is allowed."""
    rows = []
    with open(path, newline="") as f:
        for i, row in enumerate(csv.reader(f)):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                rows.append((float(row[0]), float(row[1])))
            except (ValueError, IndexError):
                if i == 0:
                    continue  # header
                raise ValueError(f"{path}, line {i + 1}: expected 'time, u_reel' numbers, got {row!r}") from None
    if len(rows) < 2:
        raise ValueError(f"{path}: a reel profile needs at least two (time, u_reel) rows")
    t, u = np.array(rows).T
    if np.any(np.diff(t) < 0):
        raise ValueError(f"{path}: times must not decrease")
    if not np.all(np.isfinite(u)):
        raise ValueError(f"{path}: u_reel values must be finite")
    return t, u


MAX_WALL_S = 600.0  # a simulation that takes longer is stopped, and says so


def simulate(fmu_path: str | Path, n_links: int, values: dict, t: np.ndarray, u_reel: np.ndarray,
             stop_time: float, output_interval: float = 0.1, rtol: float = 1e-8,
             extra_outputs: tuple[str, ...] = (), max_wall_s: float = MAX_WALL_S) -> np.ndarray:
    """Integrates with fmpy's CVode from the start values in `values` (parameters and
    states by FMI name; the angles from the towed equilibrium unless
    start_at_equilibrium is False), with u_reel(t) linear between the given points.
    Returns fmpy's structured result holding every state and output (and the variables
    named in extra_outputs), recorded also just before and after every event. Raises
    SimulationError when it fails or takes more than max_wall_s of wall time."""
    table = VariableTable(n_links)
    messages: list[str] = []

    def logger(component, instance, status, category, message):
        if status > 1:
            messages.append(message.decode("utf-8", "replace"))

    zero = np.zeros_like(t)
    signals = np.array(list(zip(t, u_reel, zero, zero)),
                       dtype=[("time", float), ("u_reel", float), ("ax_a", float), ("ah_a", float)])
    outputs = [v.name for v in table.states + table.outputs] + list(extra_outputs)
    try:
        result = simulate_fmu(str(fmu_path), fmi_type="ModelExchange", solver="CVode", start_values=values,
                              input=signals, output=outputs, stop_time=stop_time, relative_tolerance=rtol,
                              output_interval=output_interval, logger=logger, timeout=max_wall_s)
    except Exception as e:
        reason = messages[-1] if messages else str(e)
        raise SimulationError(f"simulation stopped: {reason}") from e
    reached = float(result["time"][-1])
    if reached < stop_time and not np.isclose(reached, stop_time):
        raise SimulationError(f"simulation stopped at t = {reached:.3g} s of {stop_time:.3g} s: it took more than "
                              f"{max_wall_s:g} s of wall time (rtol = {rtol:g})")
    return result


def write_csv(result: np.ndarray, path: str | Path) -> None:
    """Writes every column of a simulation result, with a header of FMI names."""
    names = result.dtype.names
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in result:
            w.writerow([repr(float(v)) for v in row])
