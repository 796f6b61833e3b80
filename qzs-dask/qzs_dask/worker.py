"""One batch of experiments on a Dask worker, each run through fmpy's FMU2Slave.

An experiment is the steady-state measurement of ``qzs run`` (``harmonic_point`` in
controller/src/analysis/run.rs), with ``"kind": "harmonics"`` the tuner's loop-identification
run (``loop_record`` in controller/src/experiments/mod.rs), or with ``"kind": "road"`` a run on
a random or ISO 8608 road reduced to RMS values (``road_record`` there), step for step: the same parameters, the same communication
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


_STATUS = {2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def _calls(fmu):
    """fmi2DoStep, fmi2GetReal and fmi2SetReal of an instance as fast callables: fmpy's
    ctypes functions with arrays allocated once (the per-step Python overhead is most of a
    run's time), or fmpy's methods where its version does not expose the functions. The same
    C calls either way."""
    from ctypes import c_double, c_uint

    fn = getattr(fmu, "_functions", None) or {}
    do, get, put = fn.get("fmi2DoStep"), fn.get("fmi2GetReal"), fn.get("fmi2SetReal")
    comp = fmu.component

    def step(t, h):
        if do is None:
            try:
                fmu.doStep(t, h)
            except Exception as e:
                raise Stopped(t, h, _status_name(e), None) from None
        else:
            status = do(comp, t, h, 1)
            if status > 1:
                raise Stopped(t, h, _STATUS.get(status, str(status)), None)

    def reader(vrs):
        if get is None or not vrs:
            return lambda: fmu.getReal(vrs) if vrs else []
        refs, buf = (c_uint * len(vrs))(*vrs), (c_double * len(vrs))()

        def read():
            if get(comp, refs, len(vrs), buf) > 1:
                raise Refused(f"fmi2GetReal of {len(vrs)} variables failed")
            return list(buf)
        return read

    def writer(vr):
        if put is None:
            return lambda v: fmu.setReal([vr], [v])
        ref, buf = (c_uint * 1)(vr), (c_double * 1)()

        def write(v):
            buf[0] = v
            if put(comp, ref, 1, buf) > 1:
                raise Refused(f"fmi2SetReal({v}) failed")
        return write

    return step, reader, writer


def _record(fmu, t0, t_end, h, vrs, before_step=None):
    """Steps from t0 to t_end at communication step h as ``Session::record_with`` does; rows
    of [time, values...] after every step and once at the start (empty ``vrs``: none), and
    ``before_step(t, target)`` called before every step (to set inputs)."""
    step, reader, _ = _calls(fmu)
    read = reader(vrs)
    n = max(0, math.ceil((t_end - t0) / h - 1e-9))
    rows = []
    t = t0
    if vrs:
        rows.append([t] + read())
    for k in range(1, n + 1):
        target = min(t0 + k * h, t_end)
        if before_step is not None:
            before_step(t, target)
        step(t, target - t)
        t = target
        if vrs:
            rows.append([t] + read())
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


LOOP_PER_PERIOD = 256


def _harmonics(fmu, vrs, exp):
    """The tuner's loop-identification run (``loop_record`` in
    controller/src/experiments/mod.rs), step for step: the added force
    ``amplitude·cos ωt`` on ``input``, held over each of 256 steps a period at its mid-step
    value and scaled for the hold; settling on steps of an eighth of a period without it;
    then the first harmonics [re, im] of each output over ``periods`` periods, or with
    ``"reduce": "half_range"`` half of each output's peak-to-peak there."""
    omega, f0 = exp["omega"], exp["amplitude"]
    period = 2.0 * math.pi / omega
    h = period / LOOP_PER_PERIOD
    hold = math.sin(omega * h / 2.0) / (omega * h / 2.0)
    put = _calls(fmu)[2](vrs[exp["input"]])

    def force(t, end):
        if f0 != 0.0:
            put(f0 / hold * math.cos(omega * 0.5 * (t + end)))

    if f0 == 0.0:
        put(0.0)
        settle_h = period / 8.0
    else:
        settle_h = h
    periods = math.ceil(exp["settle"] / period)
    _, t = _record(fmu, 0.0, periods * period, settle_h, [], force)
    outs = [vrs[n] for n in exp["outputs"]]
    rows, _ = _record(fmu, t, (periods + exp["periods"]) * period, h, outs, force)
    rows = rows[:-1]
    ts = [r[0] for r in rows]
    columns = [[r[k + 1] for r in rows] for k in range(len(outs))]
    if exp.get("reduce", "first_harmonic") == "half_range":
        # Half the peak-to-peak of each column (motion that need not be periodic).
        return {"half_ranges": [0.5 * (max(c) - min(c)) for c in columns]}
    out = []
    for c in columns:
        a, b = _first_harmonic(ts, c, omega)
        out.append([a, -b])
    return {"harmonics": out}


def _road_statistic(y, h, out):
    """``road_statistic`` in controller/src/experiments/mod.rs, summed in the same order: the
    RMS of (weight·y + rate_weight·ẏ)/scale, ẏ by fourth-order central differences, about
    the mean or about zero."""
    w, r, scale = out["weight"], out["rate_weight"], out["scale"]
    if r == 0.0:
        v = [w * x / scale for x in y]
    else:
        v = []
        for i in range(2, max(len(y) - 2, 2)):
            rate = (y[i - 2] - 8.0 * y[i - 1] + 8.0 * y[i + 1] - y[i + 2]) / (12.0 * h)
            v.append((w * y[i] + r * rate) / scale)
    n = float(max(len(v), 1))
    mean = 0.0
    if out["about_mean"]:
        total = 0.0
        for x in v:
            total += x
        mean = total / n
    total = 0.0
    for x in v:
        total += (x - mean) * (x - mean)
    return math.sqrt(total / n)


def _road(fmu, vrs, exp):
    """A road run (``road_record`` in controller/src/experiments/mod.rs): from rest, settling
    for ``settle`` s at the communication step ``step``, then ``measure`` s recorded at it, each
    output reduced by ``_road_statistic``."""
    step, settle = exp["step"], exp["settle"]
    _, t = _record(fmu, 0.0, settle, step, [])
    outs = [vrs[o["name"]] for o in exp["outputs"]]
    rows, _ = _record(fmu, t, settle + exp["measure"], step, outs)
    return {"road": [_road_statistic([r[k + 1] for r in rows], step, o)
                     for k, o in enumerate(exp["outputs"])]}


def run_one(unpacked, exp):
    """The measurement of one experiment (a dict of the protocol), or raises Refused with
    the FMU's messages."""
    from fmpy.fmi2 import FMU2Slave

    unzipdir, md, vrs = unpacked
    kind = exp.get("kind", "steady")
    loop = kind == "harmonics"
    named = list(exp["reals"]) + list(exp["integers"])
    if loop:
        named += [[n, 0] for n in [exp["input"]] + list(exp["outputs"])]
    if kind == "road":
        named += [[o["name"], 0] for o in exp["outputs"]]
    for name, _ in named:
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
        # A harmonics or road run's reals name the road themselves.
        omega = [["road.omega", exp["omega"]]] if kind == "steady" else []
        for name, value in list(exp["reals"]) + omega:
            fmu.setReal([vrs[name]], [float(value)])
        if kind == "road":
            fmu.setupExperiment(startTime=0.0, stopTime=exp["settle"] + exp["measure"] + 1.0)
        else:
            fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        run = {"harmonics": _harmonics, "road": _road}.get(kind, _measure)
        out = run(fmu, vrs, exp)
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
