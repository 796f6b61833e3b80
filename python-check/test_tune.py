"""`qzs tune` checked by an independent importer: fmpy runs the FMU with the gains written by
`--write-config` and must confirm the peak transmissibility and actuator force that the tuner's
FMU verification reports."""

import json
import math
import subprocess
import tomllib

import numpy as np
from fmpy import simulate_fmu

from conftest import ROOT


def flatten(table, prefix=""):
    """Dotted FMU names from a (nested) TOML table."""
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def first_harmonic(t, y, omega):
    """Amplitude of the first harmonic of y over whole periods."""
    a = 2.0 * np.mean(y * np.cos(omega * t))
    b = 2.0 * np.mean(y * np.sin(omega * t))
    return math.hypot(a, b)


def test_fmpy_confirms_the_tuned_peak_and_force(fmu_path, tmp_path):
    qzs = ROOT / "target" / "release" / "qzs"
    config = tmp_path / "tuned.toml"
    run = subprocess.run(
        [str(qzs), "tune", "--max-force", "300", "--bounds", "alpha=0:20000", "--format", "json",
         "--fmu", fmu_path, "--write-config", str(config)],
        capture_output=True, text=True, check=True)
    report = json.loads(run.stdout)
    start = flatten(tomllib.loads(config.read_text()))
    assert start["controller.alpha"] == report["gains"]["controller.alpha"]
    fmu = report["verification"]["fmu"]
    omega = fmu["peak_omega"]
    period = 2.0 * math.pi / omega
    settle = math.ceil(60.0 / period) * period
    step = period / 64.0
    start["road.omega"] = omega
    res = simulate_fmu(fmu_path, start_values=start, stop_time=settle + 8 * period,
                       output_interval=step, output=["body.x", "actuator.g"])
    t = res["time"]
    window = (t >= settle - 1e-9) & (t < settle + 8 * period - 0.5 * step)
    z0 = 0.035
    peak = first_harmonic(t[window], res["body.x"][window], omega) / z0
    force = first_harmonic(t[window], res["actuator.g"][window], omega)
    assert abs(peak - fmu["objective"]) <= 1e-3 * fmu["objective"], (peak, fmu["objective"])
    assert force <= 300.0 * 1.01, force
    assert force <= fmu["max_force"] * (1.0 + 1e-3), (force, fmu["max_force"])
