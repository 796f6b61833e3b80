"""Runs the FMU under libcosim (FMI Library based) and prints the final values as JSON.
Run in a subprocess by test_libcosim.py: libcosim can crash the process on a failed load.

usage: python cosim_run.py FMU STOP_TIME STEP JSON_REALS JSON_INTEGERS NAME[,NAME…]
"""

import json
import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave


def main():
    fmu, stop, step, reals, integers, names = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), json.loads(sys.argv[4]), json.loads(sys.argv[5]), sys.argv[6].split(",")
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=round(step * 1e9))
    slave = CosimLocalSlave(fmu_path=fmu, instance_name="qzs")
    idx = ex.add_local_slave(local_slave=slave)
    vrs = {v.name.decode(): v.reference for v in ex.slave_variables(slave_index=idx)}
    for name, value in reals.items():
        ex.real_initial_value(slave_index=idx, variable_reference=vrs[name], value=float(value))
    for name, value in integers.items():
        ex.integer_initial_value(slave_index=idx, variable_reference=vrs[name], value=int(value))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    ok = ex.simulate_until(target_time=round(stop * 1e9))
    values = obs.last_real_values(slave_index=idx, variable_references=[vrs[n] for n in names])
    print("RESULT " + json.dumps({"ok": bool(ok), "values": dict(zip(names, values))}))


if __name__ == "__main__":
    main()
