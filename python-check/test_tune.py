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


def measure(fmu_path, start, run, z0):
    """Repeats one run of the tuner's FMU verification in fmpy: from its start state, settled,
    then |X2|/z0 or the force: the first harmonic, or half the peak-to-peak of a motion without
    a periodic state, over the run's periods."""
    omega = run["omega"]
    period = 2.0 * math.pi / omega
    settle = math.ceil(run["settle"] / period) * period
    periods = run["periods"]
    step = period / 256.0
    values = dict(start, **{"road.omega": omega})
    names = ["wheel", "body", "sensor"] if len(run["x0"]) == 3 else ["body", "sensor"]
    for name, x, v in zip(names, run["x0"], run["v0"]):
        values[f"{name}.x0"] = x
        values[f"{name}.v0"] = v
    res = simulate_fmu(fmu_path, start_values=values, stop_time=settle + periods * period,
                       output_interval=step, output=["body.x", "actuator.g"])
    t = res["time"]
    window = (t >= settle - 1e-9) & (t < settle + periods * period - 0.5 * step)
    key = "body.x" if run["measures"] == "peak" else "actuator.g"
    y = res[key][window]
    value = first_harmonic(t[window], y, omega) if run["first_harmonic"] else 0.5 * (y.max() - y.min())
    return value / z0 if run["measures"] == "peak" else value


def test_fmpy_confirms_the_tuned_peak_and_force(fmu_path, tmp_path):
    qzs = ROOT / "target" / "release" / "qzs"
    config = tmp_path / "tuned.toml"
    run = subprocess.run(
        [str(qzs), "tune", "--max-force", "1500", "--format", "json",
         "--fmu", fmu_path, "--write-config", str(config)],
        capture_output=True, text=True, check=True)
    report = json.loads(run.stdout)
    start = flatten(tomllib.loads(config.read_text()))
    start.pop("numerics", None)
    start = {k: v for k, v in start.items() if not k.startswith("numerics.")}
    assert start["controller.alpha"] == report["gains"]["controller.alpha"]
    assert report["stop"] == "converged" and not report["errors"], report["errors"]
    runs = {r["measures"]: r for r in report["verification"]["fmu"]["runs"]}
    z0 = 0.035
    peak = measure(fmu_path, start, runs["peak"], z0)
    force = measure(fmu_path, start, runs["max_force"], z0)
    hb = report["verification"]["hb"]
    # fmpy repeats the FMU verification's runs and confirms the harmonic-balance figures.
    assert abs(peak - runs["peak"]["value"]) <= 1e-3 * peak, (peak, runs["peak"])
    assert abs(peak - hb["objective"]) <= 1e-2 * peak, (peak, hb["objective"])
    assert abs(force - runs["max_force"]["value"]) <= 1e-2 * force, (force, runs["max_force"])
    assert abs(force - hb["max_force"]) <= 1e-2 * force, (force, hb["max_force"])
    assert force <= 1500.0 * 1.005, force


def road_run(fmu_path, values, band=(1.0, 40.0), speed=20.0, road_class=3):
    """The tuner's RMS measurement repeated in fmpy: the FMU over the ISO 8608 road limited to
    the band, settled 60 s, then the RMS of body.a about its mean and three times the RMS of
    actuator.g over the next 240 s (16 samples per period of the band's top)."""
    k = 1.0 / (2.0 * math.pi * speed)
    values = dict(values, **{"road.source": 4, "road.iso.class": road_class,
                             "road.iso.speed": speed, "road.iso.n_min": band[0] * k,
                             "road.iso.n_max": band[1] * k})
    step = 2.0 * math.pi / (16.0 * band[1])
    res = simulate_fmu(fmu_path, start_values=values, stop_time=300.0 + step,
                       output_interval=step, output=["body.a", "actuator.g"])
    window = (res["time"] >= 60.0) & (res["time"] <= 300.0)
    accel = res["body.a"][window]
    force = res["actuator.g"][window]
    return float(np.std(accel)), float(3.0 * np.sqrt(np.mean(force * force)))


def test_fmpy_confirms_the_tuned_rms_and_what_it_does_on_another_realisation(fmu_path, tmp_path):
    """On the road it was tuned on, fmpy confirms the tuned RMS and the force limit; on the other
    realisation the verification runs, fmpy confirms what the tuner says there: that the design
    holds (within 25 %) or, with an error and a non-zero exit, that it does not."""
    qzs = ROOT / "target" / "release" / "qzs"
    config = tmp_path / "tuned.toml"
    run = subprocess.run(
        [str(qzs), "tune", "--objective", "rms", "--gains", "alpha,delta", "--max-force", "1500",
         "--format", "json", "--fmu", fmu_path, "--write-config", str(config)],
        capture_output=True, text=True)
    report = json.loads(run.stdout)
    assert report["stop"] == "converged"
    assert report["objective"]["unit"] == "m/s2"
    start = {k: v for k, v in flatten(tomllib.loads(config.read_text())).items()
             if not k.startswith("numerics")}
    rms, force = road_run(fmu_path, start)
    after = report["objective"]["after"]
    assert abs(rms - after) <= 1e-2 * after, (rms, after)
    assert abs(rms - report["verification"]["fmu"]["objective"]) <= 1e-2 * rms
    assert force <= 1500.0 * 1.01, force
    assert after < 0.8 * report["objective"]["before"], report["objective"]
    real = report["verification"]["hb"]["realisation"]
    assert real["seed"] != 1
    other, _ = road_run(fmu_path, dict(start, **{"road.seed": real["seed"]}))
    assert abs(other - real["other"]["rms"]) <= 1e-2 * other, (other, real)
    fails = [e for e in report["errors"] if "does not hold on another realisation" in e]
    if other > 1.25 * rms:
        assert fails and run.returncode != 0, (other, rms, report["errors"])
    else:
        assert not fails and run.returncode == 0, (other, rms, report["errors"])
