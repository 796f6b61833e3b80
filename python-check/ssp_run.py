"""Runs an SSP package or one of its SSD files under libcosim and prints the final values as
JSON. Run in a subprocess by test_ssp.py: libcosim can crash the process on a failed load.

usage: python ssp_run.py PATH STOP_TIME STEP NAME[,NAME…]   (PATH: a .ssp, or an .ssd beside
its resources/)
"""

import json
import sys

from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver


def main():
    path, stop, step, names = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4].split(",")
    log_output_level(CosimLogLevel.WARNING)
    try:
        ex = CosimExecution.from_ssp_file(ssp_path=path, step_size=round(step * 1e9))
    except AssertionError:
        print("RESULT " + json.dumps({"ok": False, "error": get_last_error_message()}))
        return
    vrs = {v.name.decode(): v.reference for v in ex.slave_variables(slave_index=0)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    ok = ex.simulate_until(target_time=round(stop * 1e9))
    values = obs.last_real_values(slave_index=0, variable_references=[vrs[n] for n in names])
    print("RESULT " + json.dumps({"ok": bool(ok), "slaves": ex.num_slaves(), "values": dict(zip(names, values))}))


if __name__ == "__main__":
    main()
