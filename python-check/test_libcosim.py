"""The same runs under libcosim (an FMI Library based importer) and under fmpy agree, for every
mode switch: the quarter car with a gain, the platform, the Taylor law and every road source.

libcosim (libcosimpy 0.0.6) does not list Enumeration variables; the four coded switches (plant,
sensor.force_law, road.source, road.iso.class) are therefore Integer parameters, and each case
also checks that its switch changes the motion (so that a run that kept the default would fail).
Both importers also run the valid but suspect parameter sets that initialise with fmi2Warning to
the end, with the warning logged."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from fmpy import simulate_fmu

HERE = pathlib.Path(__file__).resolve().parent


NAMES = ["body.x", "sensor.u", "actuator.g"]

CASES = {
    "quarter car, alpha": ({"controller.alpha": 1500.0, "road.omega": 5.5, "sensor.lambda0": 0.29},
                           {"solver.max_steps": 500000}),
    "platform": ({"sensor.m": 1.44, "sensor.c_rel": 0.0, "sensor.c_abs": 1.0, "road.z0": 0.003,
                  "sensor.lambda0": 0.28, "road.omega": 15.0}, {"plant": 1}),
    "taylor law": ({"controller.alpha": 1500.0}, {"sensor.force_law": 2}),
    "input road (held at 0)": ({}, {"road.source": 0}),
    "multi-sine road": ({}, {"road.source": 2}),
    "random road": ({}, {"road.source": 3}),
    "iso road, class E": ({}, {"road.source": 4, "road.iso.class": 5}),
}


def _libcosim_run(fmu_path, reals, integers):
    proc = subprocess.run([sys.executable, str(HERE / "cosim_run.py"), fmu_path, "3.0", "0.001", json.dumps(reals),
                           json.dumps(integers), ",".join(NAMES)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"libcosim run failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, f"no result from libcosim:\n{proc.stdout}\n{proc.stderr}"
    got = json.loads(lines[-1][len("RESULT "):])
    assert got["ok"], proc.stderr
    return got["values"], proc.stdout + proc.stderr


def _libcosim(fmu_path, reals, integers):
    return _libcosim_run(fmu_path, reals, integers)[0]


def _fmpy(fmu_path, start_values):
    return simulate_fmu(fmu_path, stop_time=3.0, output_interval=1e-3, start_values=start_values, output=NAMES)


@pytest.mark.parametrize("case", sorted(CASES))
def test_libcosim_agrees_with_fmpy(fmu_path, case):
    reals, integers = CASES[case]
    got = _libcosim(fmu_path, reals, integers)
    ref = _fmpy(fmu_path, {**reals, **integers})
    for n in NAMES:
        expected = ref[n][-1]
        scale = max(np.max(np.abs(ref[n])), 1e-12)
        assert abs(got[n] - expected) <= 1e-9 * scale, f"{case}: {n}: libcosim {got[n]} vs fmpy {expected}"
    # The switch matters: without it (the defaults) the motion is another one.
    if integers.keys() - {"solver.max_steps"}:
        default = _fmpy(fmu_path, reals)
        differs = any(abs(default[n][-1] - ref[n][-1]) > 1e-6 * max(np.max(np.abs(default[n])), 1e-12)
                      for n in NAMES)
        assert differs, f"{case}: the switch does not change the motion, so this case checks nothing"


# Valid but suspect parameter sets: fmi2ExitInitializationMode answers fmi2Warning with the reason.
SUSPECT = {
    "bistable sensor": ({"sensor.lambda0": 0.32}, "is negative, the centre u = 0 is unstable and the sensor is bistable"),
    "loop unstable at rest": ({"controller.alpha": -30000.0}, "the closed loop linearised at rest is unstable"),
}


@pytest.mark.parametrize("case", sorted(SUSPECT))
def test_importers_log_the_initialisation_warning_and_run_on(fmu_path, case, capsys):
    """fmpy and libcosim show the warning (logStatusWarning) and simulate to the end, and agree
    (fmusim v0.0.39 ends its run at any status but fmi2OK: docs/fmu.md). fmpy's default logger
    prints it; its `logger=` argument is not used: fmpy keeps that callback in a global of its
    logging proxy, which later instances of the process then call after it was freed."""
    reals, reason = SUSPECT[case]
    got, log = _libcosim_run(fmu_path, reals, {})
    assert "logStatusWarning" in log and reason in log, log
    capsys.readouterr()
    ref = _fmpy(fmu_path, reals)
    printed = capsys.readouterr().out
    assert "[WARNING]" in printed and reason in printed, printed
    assert ref["time"][-1] == pytest.approx(3.0)
    for n in NAMES:
        scale = max(np.max(np.abs(ref[n])), 1e-12)
        assert abs(got[n] - ref[n][-1]) <= 1e-9 * scale, f"{case}: {n}: libcosim {got[n]} vs fmpy {ref[n][-1]}"
