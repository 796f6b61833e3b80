"""One batch of experiments on a Dask worker, each run through fmpy's FMU2Slave.

An experiment is the steady-state measurement of ``qzs run`` (``harmonic_point`` in
controller/src/analysis/run.rs), step for step: the same parameters, the same communication
points (from the start of each recorded stretch, not accumulated), the same sums, so that the
numbers agree with the threads back-end to rounding.
"""

import hashlib
import math
import os
import shutil
import tempfile
import threading

PER_PERIOD = 64
MEASURED = ["body.x", "sensor.u", "sensor.error", "suspension.travel", "tyre.deflection", "actuator.g"]
NAMES = ["body", "sensor", "sensor_error", "travel", "tyre", "force"]
_UNPACKED = {}
_LOCK = threading.Lock()


class Refused(Exception):
    """The FMU refused a call; the message carries what it logged."""


class Stopped(Exception):
    """The FMU did not complete a step: where, with which status and why."""

    def __init__(self, time, h, status, reason):
        super().__init__(f"step from t = {time} s (h = {h} s) ended with {status}")
        self.fields = {"time": time, "h": h, "status": status, "reason": reason}


def _unpacked(fmu_bytes):
    """The FMU's archive unpacked once per worker process and archive content."""
    key = hashlib.sha256(fmu_bytes).hexdigest()
    with _LOCK:
        if key not in _UNPACKED:
            from fmpy import extract, read_model_description

            folder = tempfile.mkdtemp(prefix="qzs-dask-")
            path = os.path.join(folder, "model.fmu")
            with open(path, "wb") as f:
                f.write(fmu_bytes)
            unzipdir = extract(path, unzipdir=os.path.join(folder, "unzipped"))
            md = read_model_description(path)
            vrs = {v.name: v.valueReference for v in md.modelVariables}
            _UNPACKED[key] = (unzipdir, md, vrs)
        return _UNPACKED[key]


def _record(fmu, t0, t_end, h, vrs):
    """Steps from t0 to t_end at communication step h as ``Session::record`` does; rows of
    [time, values...] after every step and once at the start (empty ``vrs``: none)."""
    n = max(0, math.ceil((t_end - t0) / h - 1e-9))
    rows = []
    t = t0
    if vrs:
        rows.append([t] + fmu.getReal(vrs))
    for k in range(1, n + 1):
        target = min(t0 + k * h, t_end)
        try:
            fmu.doStep(t, target - t)
        except Exception as e:
            raise Stopped(t, target - t, _status_name(e), None) from None
        t = target
        if vrs:
            rows.append([t] + fmu.getReal(vrs))
    return rows, t


def _status_name(e):
    """The fmi2Status of a failed call (fmpy names it in the message) as the threads back-end
    names it."""
    text = str(e)
    for label, name in (("(discard)", "Discard"), ("(error)", "Error"), ("(fatal)", "Fatal")):
        if label in text:
            return name
    return text


def _first_harmonic(t, y, omega):
    """(a, b) of y ≈ a cos ωt + b sin ωt, summed as ``first_harmonic`` in run.rs."""
    n = len(y)
    a = b = 0.0
    for ti, yi in zip(t, y):
        a += yi * math.cos(omega * ti)
        b += yi * math.sin(omega * ti)
    return 2.0 * a / n, 2.0 * b / n


def _period_change(rows, omega):
    """Largest relative change of a column's first harmonic from the first to the last period."""
    first, last = rows[:PER_PERIOD], rows[-PER_PERIOD:]
    worst = 0.0
    for k in range(1, len(rows[0])):
        a0, b0 = _first_harmonic([r[0] for r in first], [r[k] for r in first], omega)
        a1, b1 = _first_harmonic([r[0] for r in last], [r[k] for r in last], omega)
        size = max(math.hypot(a0, b0), math.hypot(a1, b1))
        if size != 0.0:
            worst = max(worst, math.hypot(a0 - a1, b0 - b1) / size)
    return worst


def _callbacks(messages):
    """fmi2 callbacks whose logger appends each message to ``messages``."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    def logger(env, instance, status, category, message):
        messages.append((status, message.decode(errors="replace") if message else ""))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


def _measure(fmu, vrs, exp):
    """The steady-state measurement of an initialised instance."""
    omega = exp["omega"]
    period = 2.0 * math.pi / omega
    h = period / PER_PERIOD
    settle_periods = max(math.ceil(exp["settle"] / period), 1.0)
    _, t = _record(fmu, 0.0, (settle_periods - 1.0) * period, h, [])
    measured = [vrs[n] for n in MEASURED]
    rows, _ = _record(fmu, t, (settle_periods + exp["periods"]) * period, h, measured)
    rows = rows[:-1]
    change = _period_change(rows, omega)
    rows = rows[PER_PERIOD:]
    ts = [r[0] for r in rows]
    out = {}
    for k, name in enumerate(NAMES):
        a, b = _first_harmonic(ts, [r[k + 1] for r in rows], omega)
        out[name] = [math.hypot(a, b), math.atan2(-b, a)]
    out["stroke"] = max(abs(r[2]) for r in rows)
    out["change"] = change
    return out


def run_one(unpacked, exp):
    """The measurement of one experiment (a dict of the protocol), or raises Refused with
    the FMU's messages."""
    from fmpy.fmi2 import FMU2Slave

    unzipdir, md, vrs = unpacked
    for name, _ in list(exp["reals"]) + list(exp["integers"]):
        if name not in vrs:
            raise Refused(f"the FMU has no variable named {name!r}")
    messages = []
    callbacks = _callbacks(messages)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"dask-{exp['id']}")
    fmu.instantiate(callbacks=callbacks, loggingOn=False)
    try:
        for name, value in exp["integers"]:
            fmu.setInteger([vrs[name]], [int(value)])
        for name, value in list(exp["reals"]) + [["road.omega", exp["omega"]]]:
            fmu.setReal([vrs[name]], [float(value)])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        out = _measure(fmu, vrs, exp)
        return out, [m for status, m in messages if status == 1 and m]
    except Stopped as e:
        said = [m for status, m in messages if m and status >= 1]
        e.fields["reason"] = said[-1] if said else None
        raise
    except Exception as e:
        said = "; ".join(m for status, m in messages if m and status >= 1)
        raise Refused(f"{e}: {said}" if said else str(e)) from None
    finally:
        try:
            fmu.terminate()
        except Exception:
            pass
        fmu.freeInstance()
        del callbacks


def run_batch(fmu_bytes, batch):
    """Results ``{"id", "ok", "measured" | "message"}`` of a batch, in its order; an
    experiment the FMU refuses is a result, not an error of the batch."""
    unpacked = _unpacked(fmu_bytes)
    out = []
    for exp in batch:
        try:
            measured, warnings = run_one(unpacked, exp)
            out.append({"id": exp["id"], "ok": True, "measured": measured, "warnings": warnings})
        except Refused as e:
            out.append({"id": exp["id"], "ok": False, "message": str(e)})
        except Stopped as e:
            out.append({"id": exp["id"], "ok": False, "stopped": e.fields})
    return out


def cleanup():
    """Removes the unpacked archives of this process."""
    with _LOCK:
        for unzipdir, _, _ in _UNPACKED.values():
            shutil.rmtree(os.path.dirname(unzipdir), ignore_errors=True)
        _UNPACKED.clear()
