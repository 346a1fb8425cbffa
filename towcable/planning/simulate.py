"""Open-loop simulation of a reel-acceleration profile: Model Exchange with fmpy's CVode,
or the FMU's own Co-Simulation interface driven step by step through fmpy."""

from __future__ import annotations

import csv
import shutil
import time as clock
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu
from fmpy.simulation import apply_start_values
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime

from towcable.model import VariableTable


class SimulationError(RuntimeError):
    """The simulation could not be completed; the message says where and why."""


def reel_profile_from_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Reads (time s, u_reel m/s^2) rows; a header line is allowed."""
    try:
        rows = _profile_rows(path)
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a text file in UTF-8 (byte 0x{e.object[e.start]:02x} at position {e.start}), "
                         "so not a reel profile") from None
    except csv.Error as e:
        raise ValueError(f"{path}: not a CSV file ({e})") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot be read ({e.strerror or e})") from None
    if len(rows) < 2:
        raise ValueError(f"{path}: a reel profile needs at least two (time, u_reel) rows")
    t, u = np.array(rows).T
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{path}: times must be finite")
    if np.any(np.diff(t) < 0):
        raise ValueError(f"{path}: times must not decrease")
    if not np.all(np.isfinite(u)):
        raise ValueError(f"{path}: u_reel values must be finite")
    return t, u


def _profile_rows(path: str | Path) -> list[tuple[float, float]]:
    """The (time, u_reel) rows of a reel profile's CSV, its header and comments skipped."""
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
    return rows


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
    if not (np.isfinite(output_interval) and output_interval > 0):
        raise ValueError(f"output_interval = {float(output_interval)!r}: must be a positive number of seconds")
    messages, logger = _messages()
    zero = np.zeros_like(t)
    signals = np.array(list(zip(t, u_reel, zero, zero)),
                       dtype=[("time", float), ("u_reel", float), ("ax_a", float), ("ah_a", float)])
    outputs = _recorded(n_links, extra_outputs)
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


def _messages():
    """A list of the FMU's discard and error messages, and the fmpy logger that fills it."""
    messages: list[str] = []

    def logger(component, instance, status, category, message):
        if status > 1:
            messages.append(message.decode("utf-8", "replace"))

    return messages, logger


def _recorded(n_links: int, extra_outputs: tuple[str, ...]) -> list[str]:
    """The variables a result holds: every state and output, and the extras."""
    table = VariableTable(n_links)
    return [v.name for v in table.states + table.outputs] + list(extra_outputs)


def _linear(t: np.ndarray, u: np.ndarray, at: float) -> tuple[float, float]:
    """A table linear between its points, held beyond its ends: its value at `at` and its
    slope on the segment that starts there."""
    i = int(np.searchsorted(t, at, side="right")) - 1
    if i < 0 or i >= len(t) - 1:
        return float(u[0] if i < 0 else u[-1]), 0.0
    slope = (u[i + 1] - u[i]) / (t[i + 1] - t[i])
    return float(u[i] + slope * (at - t[i])), float(slope)


def co_simulate(fmu_path: str | Path, n_links: int, values: dict, t: np.ndarray, u_reel: np.ndarray,
                stop_time: float, step_s: float = 0.01, input_derivatives: bool = True,
                rtol: float | None = None, extra_outputs: tuple[str, ...] = (),
                max_wall_s: float = MAX_WALL_S) -> np.ndarray:
    """The FMU's Co-Simulation interface driven by a master with a fixed communication step
    (and a shorter one to each time where u_reel jumps, and to stop_time): at each
    communication point u_reel(t), linear between the given points, and with
    input_derivatives its slope on the segment ahead, so that the FMU follows the table
    exactly; without, the FMU holds u_reel over each step. rtol is the FMU's embedded
    solver's tolerance (None: its cs_tolerance). Returns the variables of simulate() at
    every communication point; raises SimulationError when a step fails or more than
    max_wall_s of wall time pass."""
    if not (np.isfinite(step_s) and step_s > 0):
        raise ValueError(f"step_s = {float(step_s)!r}: the communication step must be a positive number of seconds")
    md = read_model_description(str(fmu_path))
    variables = {v.name: v for v in md.modelVariables}
    names = _recorded(n_links, extra_outputs)
    vr_u = variables["u_reel"].valueReference
    messages, logger = _messages()
    jumps = t[1:][np.diff(t) == 0]  # where u_reel jumps, the master ends a step too
    times = np.unique(np.concatenate([np.arange(float(t[0]), stop_time, step_s), jumps, [stop_time]]))
    times = times[(times <= stop_time) & np.concatenate([np.diff(times) > 1e-9 * step_s, [True]])]
    unzipped = extract(str(fmu_path))
    fmu = instantiate_fmu(unzipped, md, fmi_type="CoSimulation", logger=logger)
    rows, started = [], clock.perf_counter()
    try:
        fmu.setupExperiment(tolerance=rtol, startTime=float(times[0]))
        unknown = apply_start_values(fmu, md, values)
        if unknown:
            raise ValueError(f"{', '.join(unknown)}: not variables of {Path(fmu_path).name}")
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        read = _reader(fmu, [variables[n] for n in names])
        rows.append([times[0], *read()])
        for tc, t_next in zip(times[:-1], times[1:]):
            u, slope = _linear(t, u_reel, tc)
            fmu.setReal([vr_u], [u])
            if input_derivatives:
                fmu.setRealInputDerivatives([vr_u], [1], [slope])
            fmu.doStep(currentCommunicationPoint=tc, communicationStepSize=t_next - tc)
            rows.append([t_next, *read()])
            if clock.perf_counter() - started > max_wall_s:
                raise SimulationError(f"co-simulation stopped at t = {t_next:.3g} s of {stop_time:.3g} s: it took "
                                      f"more than {max_wall_s:g} s of wall time")
    except FMICallException as e:
        reason = messages[-1] if messages else f"{e}{_last_successful_time(fmu)}"
        raise SimulationError(f"co-simulation stopped: {reason}") from e
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    return np.array([tuple(r) for r in rows], dtype=[("time", float)] + [(n, float) for n in names])


def _reader(fmu, variables: list) -> Callable[[], np.ndarray]:
    """Reads the variables' values, each type through its getter, in their order."""
    order, getters = [], []
    for vtype, get in (("Real", fmu.getReal), ("Integer", fmu.getInteger), ("Boolean", fmu.getBoolean)):
        picked = [i for i, v in enumerate(variables) if v.type == vtype]
        if picked:
            order += picked
            getters.append((get, [variables[i].valueReference for i in picked]))
    where = np.argsort(order)

    def read() -> np.ndarray:
        return np.concatenate([np.asarray(get(vrs), dtype=float) for get, vrs in getters])[where]

    return read


def _last_successful_time(fmu) -> str:
    """' (at t = ... s)', the FMU's last successful time, if it can still say."""
    try:
        return f" (at t = {fmu.getRealStatus(fmi2LastSuccessfulTime):.9g} s)"
    except FMICallException:
        return ""


def write_csv(result: np.ndarray, path: str | Path) -> None:
    """Writes every column of a simulation result, with a header of FMI names."""
    names = result.dtype.names
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in result:
            w.writerow([repr(float(v)) for v in row])
