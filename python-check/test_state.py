"""FMU states through fmpy's FMU2Slave: get/set and serialize/deserialize round trips replay the
same trajectory, and damaged bytes are refused."""

import shutil

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


@pytest.fixture()
def slave(fmu_path):
    md = read_model_description(fmu_path)
    unzipdir = extract(fmu_path)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    made = []

    def make(name):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        made.append(s)
        return s

    yield make, vrs
    for s in made:
        s.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)


def run(s, vrs, t0, t1, h=1e-3):
    out, n = [], round((t1 - t0) / h)
    for k in range(n):
        t = t0 + k * h
        s.doStep(currentCommunicationPoint=t, communicationStepSize=t0 + (k + 1) * h - t)
        out.append(tuple(s.getReal([vrs["body.x"], vrs["sensor.u"], vrs["wheel.x"]])))
    return out


def test_state_round_trips_replay_exactly(slave):
    make, vrs = slave
    a = make("a")
    a.setReal([vrs["controller.alpha"]], [1200.0])
    a.setupExperiment(startTime=0.0)
    a.enterInitializationMode()
    a.exitInitializationMode()
    run(a, vrs, 0.0, 0.5)
    state = a.getFMUstate()
    data = a.serializeFMUstate(state)
    first = run(a, vrs, 0.5, 1.5)
    a.setFMUstate(state)
    assert run(a, vrs, 0.5, 1.5) == first
    b = make("b")
    restored = b.deSerializeFMUstate(data)
    b.setFMUstate(restored)
    assert run(b, vrs, 0.5, 1.5) == first
    a.freeFMUstate(state)
    b.freeFMUstate(restored)


def test_damaged_serialized_state_is_refused(slave):
    make, vrs = slave
    a = make("c")
    a.setupExperiment(startTime=0.0)
    a.enterInitializationMode()
    a.exitInitializationMode()
    data = bytearray(a.serializeFMUstate(a.getFMUstate()))
    data[60] ^= 0x01
    with pytest.raises(Exception):
        a.deSerializeFMUstate(bytes(data))
    with pytest.raises(Exception):
        a.deSerializeFMUstate(bytes(data[:-8]))
