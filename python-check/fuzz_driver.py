"""A random FMI 2.0 call sequence straight at the FMU's shared library (ctypes), run in its own
process by test_fuzz.py: random calls, states, value references, counts, values and step sizes,
including null pointers and out-of-range numbers. It prints one JSON line of counts; a crash or
a hang is seen by the parent as the process dying or timing out.

Usage: python fuzz_driver.py SO GUID SEED CALLS
"""

import ctypes as C
import json
import math
import random
import sys

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
ALLOC = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
FREE = C.CFUNCTYPE(None, C.c_void_p)
STEP_FINISHED = C.CFUNCTYPE(None, C.c_void_p, C.c_int)


class Callbacks(C.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ALLOC), ("free", FREE), ("step_finished", STEP_FINISHED), ("env", C.c_void_p)]


def main(so, guid, seed, calls):
    rnd = random.Random(seed)
    lib = C.CDLL(so)
    libc = C.CDLL(None)
    libc.calloc.restype = C.c_void_p
    libc.calloc.argtypes = [C.c_size_t, C.c_size_t]
    libc.free.argtypes = [C.c_void_p]
    logger = LOGGER(lambda *a: None)
    cbs = Callbacks(logger, ALLOC(lambda n, s: libc.calloc(n, s)), FREE(lambda p: libc.free(p)), STEP_FINISHED(lambda *a: None), None)
    lib.fmi2Instantiate.restype = C.c_void_p
    lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_void_p, C.c_int, C.c_int]
    for name in ["fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2Terminate",
                 "fmi2Reset", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetFMUstate", "fmi2SetFMUstate",
                 "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
                 "fmi2GetRealStatus", "fmi2GetStatus", "fmi2SetDebugLogging", "fmi2SetRealInputDerivatives"]:
        getattr(lib, name).restype = C.c_int
    lib.fmi2FreeInstance.restype = None
    real_refs = list(range(0, 80))
    counts = {"calls": 0, "ok": 0, "discard": 0, "error": 0, "nonfinite_ok": 0, "instances": 0}
    insts, states = [], []

    def value():
        return rnd.choice([0.0, -1.0, 1.0, 1e-3, 0.035, 6.0, 300.0, 1e300, -1e300, 5e-324, math.nan, math.inf, rnd.uniform(-10, 10)])

    def pick():
        return rnd.choice(insts) if insts else None

    for _ in range(calls):
        counts["calls"] += 1
        op = rnd.randrange(14)
        c = pick()
        if op == 0 or c is None:
            if len(insts) < 4:
                g = guid if rnd.random() < 0.9 else "{00000000-0000-0000-0000-000000000000}"
                p = lib.fmi2Instantiate(b"fuzz", 1 if rnd.random() < 0.95 else 0, g.encode(), None, C.byref(cbs), 0, rnd.randrange(2))
                if p:
                    insts.append(p)
                    counts["instances"] += 1
            continue
        c = C.c_void_p(c)
        if op == 1:
            s = lib.fmi2SetupExperiment(c, rnd.randrange(2), C.c_double(rnd.choice([1e-6, 0.0, -1.0, 1e-3])), C.c_double(rnd.choice([0.0, 0.0, 1.0, -5.0])), rnd.randrange(2), C.c_double(rnd.choice([10.0, 1.0, 1e9])))
        elif op == 2:
            s = lib.fmi2EnterInitializationMode(c)
        elif op == 3:
            s = lib.fmi2ExitInitializationMode(c)
        elif op == 4:
            t = C.c_double()
            lib.fmi2GetRealStatus(c, 2, C.byref(t))
            h = rnd.choice([1e-3, 1e-2, 0.1, 1.0, 1e-17, -1.0, 0.0, math.nan, 100.0])
            s = lib.fmi2DoStep(c, C.c_double(t.value), C.c_double(h), 1)
        elif op == 5:
            n = rnd.randrange(0, 4)
            vr = (C.c_uint * max(n, 1))(*[rnd.choice(real_refs) for _ in range(max(n, 1))])
            v = (C.c_double * max(n, 1))()
            s = lib.fmi2GetReal(c, vr, n, v)
            if s == OK and any(not math.isfinite(v[i]) for i in range(n)):
                counts["nonfinite_ok"] += 1
        elif op == 6:
            n = rnd.randrange(0, 3)
            vr = (C.c_uint * max(n, 1))(*[rnd.choice(real_refs) for _ in range(max(n, 1))])
            v = (C.c_double * max(n, 1))(*[value() for _ in range(max(n, 1))])
            s = lib.fmi2SetReal(c, vr, n, v)
        elif op == 7:
            vr = C.c_uint(rnd.randrange(0, 80))
            v = C.c_int(rnd.choice([0, 1, 2, 3, 5, -1, 100, 2**31 - 1]))
            s = lib.fmi2SetInteger(c, C.byref(vr), 1, C.byref(v))
        elif op == 8:
            st = C.c_void_p()
            s = lib.fmi2GetFMUstate(c, C.byref(st))
            if s == OK and st.value:
                states.append((c.value, st.value))
        elif op == 9 and states:
            owner, st = rnd.choice(states)
            if rnd.random() < 0.5:
                s = lib.fmi2SetFMUstate(c, C.c_void_p(st))
            else:
                size = C.c_size_t()
                s = lib.fmi2SerializedFMUstateSize(c, C.c_void_p(st), C.byref(size))
                if s == OK:
                    buf = (C.c_char * (size.value + 8))()
                    s = lib.fmi2SerializeFMUstate(c, C.c_void_p(st), buf, size.value)
                    if s == OK:
                        raw = bytearray(buf.raw[: size.value])
                        if raw and rnd.random() < 0.7:
                            raw[rnd.randrange(len(raw))] ^= 1 << rnd.randrange(8)
                        out = C.c_void_p()
                        data = (C.c_char * len(raw)).from_buffer(raw)
                        s = lib.fmi2DeSerializeFMUstate(c, data, len(raw), C.byref(out))
                        if s == OK and out.value:
                            states.append((c.value, out.value))
        elif op == 10:
            s = lib.fmi2Terminate(c)
        elif op == 11:
            s = lib.fmi2Reset(c)
        elif op == 12:
            n = rnd.choice([0, 1, 2, 1 << 40])
            cat = C.c_char_p(rnd.choice([b"logAll", b"logCalls", b"logStatusError"]))
            s = lib.fmi2SetDebugLogging(c, rnd.randrange(2), C.c_size_t(n), C.byref(cat) if n else None)
        else:
            if rnd.random() < 0.3:
                live = [st for owner, st in states if owner == c.value]
                for st in live:
                    lib.fmi2FreeFMUstate(c, C.byref(C.c_void_p(st)))
                states[:] = [(o, st) for o, st in states if o != c.value]
                lib.fmi2FreeInstance(c)
                insts.remove(c.value)
            continue
        key = {OK: "ok", DISCARD: "discard"}.get(s, "error")
        counts[key] += 1
    for p in insts:
        lib.fmi2FreeInstance(C.c_void_p(p))
    print(json.dumps(counts))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
