"""The FMU's Model Exchange interface through fmpy: the same binary and model as Co-Simulation.

- fmpy's fixed-step Euler converges to the CVode solution at first order (the derivatives the
  FMU hands out are those of one smooth vector field), and its Richardson extrapolation from
  20 and 10 µs agrees with CVode to 1e-6 of the amplitude;
- Model Exchange and Co-Simulation runs agree to 1e-6 of the amplitude (both are also checked
  against SciPy in test_reference.py);
- in Initialization Mode, directional derivatives by parameters agree with central differences;
- road.z_in behaves as its description says in both interfaces;
- exact directional derivatives (dual numbers) agree with central differences of
  fmi2GetDerivatives and fmi2GetReal, for states and inputs as knowns, in both interfaces."""

import ctypes
import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave

PLANTS = {
    "quarter car": {"controller.alpha": 2000.0},
    "platform": {"plant": 1, "sensor.m": 1.44, "sensor.c_rel": 0.0, "sensor.c_abs": 1.0, "sensor.lambda0": 0.28,
                 "road.z0": 0.003, "road.omega": 15.0},
}


def _me_against_cs(fmu_path, plant, rtol):
    """The largest difference of fmpy's CVode run at `rtol` from the Co-Simulation run, relative to
    the amplitude, for body.x and sensor.u."""
    kw = dict(stop_time=5.0, output_interval=1e-3, start_values=PLANTS[plant], output=["body.x", "sensor.u"])
    cs = simulate_fmu(fmu_path, fmi_type="CoSimulation", **kw)
    me = simulate_fmu(fmu_path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol, **kw)
    return {var: np.max(np.abs(cs[var] - me[var])) / np.max(np.abs(cs[var])) for var in ("body.x", "sensor.u")}


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_model_exchange_agrees_with_co_simulation(fmu_path, plant):
    for var, err in _me_against_cs(fmu_path, plant, 1e-11).items():
        print(f"{plant}: {var} ME (CVode) vs CS {err:.1e} of the amplitude")
        assert err < 1e-6, f"{plant}: {var} {err:.2e}"


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_euler_converges_at_first_order(fmu_path, plant):
    # fmpy's Euler takes one step per output interval.
    kw = dict(fmi_type="ModelExchange", stop_time=0.5, start_values=PLANTS[plant], output=["body.x"])
    exact = simulate_fmu(fmu_path, solver="CVode", relative_tolerance=1e-11, output_interval=2e-5, **kw)["body.x"]
    errors, runs = [], []
    for h, every in ((2e-5, 1), (1e-5, 2)):
        euler = simulate_fmu(fmu_path, solver="Euler", step_size=h, output_interval=h, **kw)["body.x"][::every]
        runs.append(euler)
    n = min(len(runs[0]), len(runs[1]), len(exact))
    amp = np.max(np.abs(exact))
    for euler in runs:
        errors.append(np.max(np.abs(euler[:n] - exact[:n])) / amp)
    # Richardson: the first-order error term cancels, leaving the O(h²) remainder.
    extrapolated = np.max(np.abs(2 * runs[1][:n] - runs[0][:n] - exact[:n])) / amp
    ratio = errors[0] / errors[1]
    print(f"{plant}: Euler errors {errors[0]:.2e} (h = 20 µs), {errors[1]:.2e} (10 µs): ratio {ratio:.3f}; "
          f"Richardson-extrapolated {extrapolated:.1e} of the amplitude")
    assert 1.8 < ratio < 2.2, errors
    assert errors[1] < 1e-2
    assert extrapolated < 1e-6, extrapolated


@pytest.fixture
def unzipped(fmu_path):
    md = read_model_description(fmu_path)
    d = extract(fmu_path)
    yield md, d
    shutil.rmtree(d, ignore_errors=True)


def _refs(md):
    by = {v.name: v.valueReference for v in md.modelVariables}
    states = [by[f"state.{s}"] for s in ("x_wheel", "v_wheel", "x_body", "v_body", "x_sensor", "v_sensor")]
    ders = [by[f"der(state.{s})"] for s in ("x_wheel", "v_wheel", "x_body", "v_body", "x_sensor", "v_sensor")]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    inputs = [by["road.z_in"], by["actuator.f_ext"]]
    return by, states, ders, outputs, inputs


def _slave_on_road_input(md, d, name):
    """A Co-Simulation instance of the car driven by the road input (road.source = 0), past
    initialisation at t = 0."""
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setInteger([_refs(md)[0]["road.source"]], [0])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def _model_at(md, d, x, name, source=0):
    """An ME instance of the car with a road input and feedback, in continuous-time mode at x."""
    fmu = FMU2Model(guid=md.guid, unzipDirectory=d, modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
    fmu.instantiate()
    by = _refs(md)[0]
    fmu.setInteger([by["road.source"]], [source])
    fmu.setReal([by["controller.alpha"], by["controller.delta"], by["sensor.lambda0"]], [900.0, 40.0, 0.27])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    fmu.setTime(0.3)
    fmu.setContinuousStates((ctypes.c_double * 6)(*x), 6)
    return fmu


def _values(fmu, x, inputs, u, ders, outputs, by, t=0.3):
    fmu.setTime(t)
    fmu.setContinuousStates((ctypes.c_double * 6)(*x), 6)
    fmu.setReal(inputs, list(u))
    dx = (ctypes.c_double * 6)()
    fmu.getDerivatives(dx, 6)
    return np.concatenate([np.array(dx), np.array(fmu.getReal(outputs))])


def test_directional_derivatives_agree_with_central_differences(unzipped):
    md, d = unzipped
    by, states, ders, outputs, inputs = _refs(md)
    x0 = np.array([1e-3, -2e-2, 3e-3, 1e-2, -1e-2, 2e-2])
    u0 = np.array([4e-4, 0.3])
    # The road from the input, and the built-in harmonic road, where time is a known that matters.
    instances = [_model_at(md, d, x0, "dd-me-input"), _model_at(md, d, x0, "dd-me-harmonic", source=1)]
    knowns = states + inputs + [by["time"]]
    rng = np.random.default_rng(3)
    worst = 0.0
    for trial in range(12):
        fmu = instances[trial % 2]
        seed = rng.normal(size=len(knowns)) * np.r_[np.full(6, 1e-3), 1e-4, 0.1, 1e-2]
        _values(fmu, x0, inputs, u0, ders, outputs, by)
        exact = np.array(fmu.getDirectionalDerivative(ders + outputs, knowns, list(seed)))
        eps = 1e-4
        plus = _values(fmu, x0 + eps * seed[:6], inputs, u0 + eps * seed[6:8], ders, outputs, by, 0.3 + eps * seed[8])
        minus = _values(fmu, x0 - eps * seed[:6], inputs, u0 - eps * seed[6:8], ders, outputs, by, 0.3 - eps * seed[8])
        fd = (plus - minus) / (2 * eps)
        scale = np.maximum(np.abs(fd), 1e-6 * np.max(np.abs(fd)))
        worst = max(worst, np.max(np.abs(exact - fd) / scale))
    for fmu in instances:
        fmu.terminate()
        fmu.freeInstance()
    print(f"directional derivatives vs central differences (ME): worst relative difference {worst:.1e}")
    assert worst < 1e-6


def test_co_simulation_directional_derivatives_of_outputs_by_inputs(unzipped):
    md, d = unzipped
    by, states, ders, outputs, inputs = _refs(md)
    fmu = _slave_on_road_input(md, d, "dd-cs")
    for k in range(50):
        fmu.setReal(inputs, [1e-3 * np.sin(k / 7), 5.0 * np.cos(k / 5)])
        fmu.doStep(k * 1e-2, 1e-2)
    u0 = np.array(fmu.getReal(inputs))
    worst = 0.0
    for j, vr in enumerate(inputs):
        exact = np.array(fmu.getDirectionalDerivative(outputs, [vr], [1.0]))
        eps = 1e-3 * (1e-3 if j == 0 else 1.0)
        values = []
        for sign in (1, -1):
            u = u0.copy()
            u[j] += sign * eps
            fmu.setReal(inputs, list(u))
            values.append(np.array(fmu.getReal(outputs)))
        fmu.setReal(inputs, list(u0))
        fd = (values[0] - values[1]) / (2 * eps)
        worst = max(worst, np.max(np.abs(exact - fd)) / max(np.max(np.abs(fd)), 1e-12))
    fmu.terminate()
    fmu.freeInstance()
    print(f"directional derivatives vs central differences (CS, by inputs): worst {worst:.1e}")
    assert worst < 1e-7


def test_the_road_input_behaves_as_its_description_says(unzipped):
    """Issue 19, item 9: road.z_in's description, "Co-Simulation: within a step z_in + ż·(t −
    t_step), ż from fmi2SetRealInputDerivatives …; Model Exchange: the value set, the road velocity
    0", holds in both interfaces (road.source = 0)."""
    md, d = unzipped
    by, states, ders, outputs, inputs = _refs(md)
    description = next(v.description for v in md.modelVariables if v.name == "road.z_in")
    assert "Co-Simulation: within a step z_in + ż·(t − t_step)" in description
    assert "Model Exchange: the value set, the road velocity 0" in description
    # Model Exchange: z_in set at two times (a history an estimate could use); the wheel's
    # acceleration at rest sees z and no road velocity: K1·z/m1, with the tyre damping C1 > 0.
    fmu = _model_at(md, d, np.zeros(6), "z-in-me")
    k1, c1, m1 = fmu.getReal([by["tyre.k"], by["tyre.c"], by["wheel.m"]])
    assert c1 > 0
    fmu.setReal([by["road.z_in"]], [0.002])
    fmu.setTime(0.4)
    fmu.setReal([by["road.z_in"]], [0.01])
    dx = (ctypes.c_double * 6)()
    fmu.getDerivatives(dx, 6)
    assert dx[1] == pytest.approx(k1 * 0.01 / m1, rel=1e-12)
    assert fmu.getReal([by["road.z"]]) == [0.01]
    fmu.terminate()
    fmu.freeInstance()
    # Co-Simulation: with ż given for the step, the road at its end is z_in + ż·h.
    cs = _slave_on_road_input(md, d, "z-in-cs")
    cs.setReal([by["road.z_in"]], [0.01])
    cs.setRealInputDerivatives([by["road.z_in"]], [1], [0.5])
    cs.doStep(0.0, 0.02)
    assert cs.getReal([by["road.z"]])[0] == pytest.approx(0.01 + 0.5 * 0.02, rel=1e-12)
    cs.terminate()
    cs.freeInstance()


def test_initialization_mode_directional_derivatives_by_parameters(unzipped):
    """Issue 19, item 2: in Initialization Mode the initial unknowns (states, derivatives,
    outputs, calculated parameters) have directional derivatives with respect to the Real
    parameters (FMI 2.0.5 §2.2.8); against this test's own central differences through
    fmi2SetReal and fmi2GetReal in Initialization Mode, along random seeds."""
    md, d = unzipped
    by, states, ders, outputs, inputs = _refs(md)
    unknowns = states + ders + outputs + [by["sensor.beta"]]
    names = ["body.x0", "wheel.v0", "suspension.k", "body.m", "sensor.k3", "road.omega", "controller.alpha"]
    knowns = [by[n] for n in names]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="dd-init")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    k0 = np.array([0.01, 0.05, 42.7e3, 1000.0, 100.0, 6.0, 2000.0])
    fmu.setReal(knowns, list(k0))
    rng = np.random.default_rng(5)
    worst = 0.0
    for trial in range(6):
        seed = rng.normal(size=len(knowns)) * k0 * 1e-2
        exact = np.array(fmu.getDirectionalDerivative(unknowns, knowns, list(seed)))
        eps = 1e-4
        values = []
        for sign in (1, -1):
            fmu.setReal(knowns, list(k0 + sign * eps * seed))
            values.append(np.array(fmu.getReal(unknowns)))
        fmu.setReal(knowns, list(k0))
        fd = (values[0] - values[1]) / (2 * eps)
        scale = np.maximum(np.abs(fd), 1e-6 * np.max(np.abs(fd)))
        worst = max(worst, np.max(np.abs(exact - fd) / scale))
    fmu.exitInitializationMode()
    fmu.terminate()
    fmu.freeInstance()
    print(f"initialization-mode directional derivatives vs central differences: worst relative difference {worst:.1e}")
    assert worst < 1e-5


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_model_exchange_at_a_loose_tolerance_stays_close(fmu_path, plant):
    """Issue 19, item 6: CVode scales its absolute tolerance by the states' nominals; with nominal
    1 for states of millimetres, fmpy's CVode at rtol 1e-4 was 8 % of the amplitude off on the
    platform. The declared nominals (1 mm, 1 cm/s) keep it within 1 % of the Co-Simulation run."""
    md = read_model_description(fmu_path)
    nominals = {v.name: float(v.nominal) for v in md.modelVariables if v.name.startswith("state.")}
    assert nominals["state.x_body"] == 1e-3 and nominals["state.v_body"] == 1e-2, nominals
    for name, error in _me_against_cs(fmu_path, plant, 1e-4).items():
        assert error < 1e-2, f"{plant}: {name} {error:.2e} of its amplitude"
