"""OSP's libcosim as a second FMI importer: one FMU flown by its master for the tests."""

from __future__ import annotations

import numpy as np
from fmpy import read_model_description


def libcosim_flight(path, values: dict, inputs: dict, stop: float, step_s: float, outputs: tuple[str, ...],
                    instance_name: str = "cable") -> np.ndarray:
    """(time, outputs) at every communication point of libcosim's master over `stop` s in
    steps of step_s, the start values set by libcosim and the inputs held by an override."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    variables = {v.name: v for v in read_model_description(str(path)).modelVariables}
    execution = CosimExecution.from_step_size(step_size=round(step_s * 1e9))  # ns
    slave = execution.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=instance_name))
    for name, value in values.items():
        assert execution.real_initial_value(slave, variables[name].valueReference, value), name
    override, observer = CosimManipulator.create_override(), CosimObserver.create_last_value()
    execution.add_manipulator(override)
    execution.add_observer(observer)
    override.slave_real_values(slave, [variables[n].valueReference for n in inputs], list(inputs.values()))
    references = [variables[n].valueReference for n in outputs]
    rows = []
    for k in range(round(stop / step_s)):
        assert execution.step(), f"libcosim's step from t = {k * step_s:.2f} s failed"
        rows.append([(k + 1) * step_s, *observer.last_real_values(slave, references)])
    return np.array(rows)
