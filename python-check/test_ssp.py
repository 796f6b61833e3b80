"""The SSP package target/fmu/QzsPaper.ssp (written by `qzs ssp`, scripts/test.sh): fmpy reads it
(schema-validated SSDs and SSVs), its parameter sets carry exactly the values of configs/, and a
simulation of each set equals the plain FMU run with those values, through fmpy's SSP support
(which takes the set as an argument: it does not read bindings) and through libcosim (the package
for the default set, each set's own SSD for the others)."""

import json
import pathlib
import subprocess
import sys
import tomllib
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

ROOT = pathlib.Path(__file__).resolve().parent.parent
SETS = ["paper-sec6-quarter-car", "paper-sec4-platform"]


@pytest.fixture(scope="module")
def ssp_path():
    path = ROOT / "target" / "fmu" / "QzsPaper.ssp"
    if not path.is_file():
        pytest.fail(f"{path} does not exist: write it with `cargo run --release -p qzs-controller --bin qzs -- ssp`")
    return str(path)


def config_values(name):
    """The TOML config as FMU start values (tables are dotted names), read independently."""
    def flatten(prefix, table):
        for k, v in table.items():
            full = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                yield from flatten(full, v)
            else:
                yield full, v
    with open(ROOT / "configs" / f"{name}.toml", "rb") as f:
        return dict(flatten("", tomllib.load(f)))


def _ssd_of(ssp_path, member, tmp_path):
    """The SSD `member` of the package, read (schema-validated) by fmpy as a package's own."""
    one = tmp_path / f"{member}.ssp"
    with zipfile.ZipFile(ssp_path) as z, zipfile.ZipFile(one, "w") as out:
        out.writestr("SystemStructure.ssd", z.read(member))
        for n in z.namelist():
            if n.startswith("resources/") and n.endswith(".ssv"):
                out.writestr(n, z.read(n))
    return read_ssd(str(one))


@pytest.mark.parametrize("member", ["SystemStructure.ssd"] + [f"{n}.ssd" for n in SETS])
def test_the_package_is_valid_and_each_ssd_is_bound_to_its_set(ssp_path, member, tmp_path):
    names = zipfile.ZipFile(ssp_path).namelist()
    assert member in names and "resources/QzsSensor.fmu" in names
    ssd = _ssd_of(ssp_path, member, tmp_path)  # validated against the SSP 1.0 schema
    (component,) = ssd.system.elements
    assert component.name == "qzs" and component.source == "resources/QzsSensor.fmu"
    kinds = {c.name: c.kind for c in component.connectors}
    assert kinds["body.x"] == "output" and set(kinds.values()) == {"output"}
    # Bound on the component (libcosim ignores system bindings), no system inputs.
    assert not ssd.system.parameterBindings and not ssd.system.connectors and not ssd.system.connections
    bound = SETS[0] if member == "SystemStructure.ssd" else member[:-len(".ssd")]
    assert [b.source for b in component.parameterBindings] == [f"resources/{bound}.ssv"]


@pytest.mark.parametrize("name", SETS)
def test_each_parameter_set_is_its_config_and_simulates_like_the_plain_fmu(ssp_path, fmu_path, name):
    ps = read_ssv(ssp_path, resource=f"resources/{name}.ssv")
    got = {p.name: float(p.value) for p in ps.parameters}
    want = {k: float(v) for k, v in config_values(name).items()}
    assert got == want
    # Names relative to the component (the binding is on it); fmpy's simulate_ssp takes them
    # with the component's path.
    for p in ps.parameters:
        p.name = f"qzs.{p.name}"
    stop, h = 2.0, 1e-3
    res = simulate_ssp(ssp_path, stop_time=stop, step_size=h, parameter_set=ps)
    plain = simulate_fmu(fmu_path, stop_time=stop, output_interval=h, start_values=config_values(name),
                         output=["body.x", "sensor.u"])
    # simulate_ssp records each row before its step: row k holds the outputs at t = (k + 1)·h.
    for var in ("body.x", "sensor.u"):
        ssp_values = res[f"qzs.{var}"]
        n = min(len(ssp_values), len(plain) - 1)
        amp = np.max(np.abs(plain[var]))
        err = np.max(np.abs(ssp_values[:n] - plain[var][1:n + 1])) / amp
        print(f"{name}: {var} through the SSP vs the plain FMU: {err:.1e} of the amplitude {amp:.3e}")
        assert amp > 0 and err < 1e-9, err


@pytest.mark.parametrize("name", SETS)
def test_libcosim_runs_each_set_like_the_plain_fmu(ssp_path, fmu_path, name, tmp_path):
    """libcosim loads the package (the default set) and each set's own SSD, and the set takes
    effect: the final values equal the plain FMU's with the config's values."""
    with zipfile.ZipFile(ssp_path) as z:
        z.extractall(tmp_path)
    paths = [str(tmp_path / f"{name}.ssd")] + ([ssp_path] if name == SETS[0] else [])
    plain = simulate_fmu(fmu_path, stop_time=2.0, output_interval=1e-3, start_values=config_values(name),
                         output=["body.x", "sensor.u"])
    for path in paths:
        proc = subprocess.run([sys.executable, str(ROOT / "python-check" / "ssp_run.py"), path, "2.0", "0.001",
                               "body.x,sensor.u"], capture_output=True, text=True, timeout=300)
        lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
        assert proc.returncode == 0 and lines, f"libcosim on {path}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
        got = json.loads(lines[-1][len("RESULT "):])
        assert got["ok"], f"libcosim on {path}: {got}"
        for var in ("body.x", "sensor.u"):
            amp = np.max(np.abs(plain[var]))
            err = abs(got["values"][var] - plain[var][-1]) / amp
            print(f"libcosim {pathlib.Path(path).name} ({name}): {var} {err:.1e} of the amplitude")
            assert err < 1e-9, (path, var, got["values"][var], plain[var][-1])
