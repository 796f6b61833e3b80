"""Random FMI call sequences straight at the shared library (fuzz_driver.py, ctypes), each batch
in its own process with a watchdog: no crash, no hang, no non-finite output answered fmi2OK.
2·10⁵ calls by default; QZS_FUZZ_CALLS sets more (e.g. 10⁷ for a long run)."""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

from fmpy import extract, read_model_description

HERE = pathlib.Path(__file__).resolve().parent
BATCH = 10_000


def test_random_call_sequences_never_crash_hang_or_answer_ok_with_non_finite_values(fmu_path):
    md = read_model_description(fmu_path)
    unzipdir = extract(fmu_path)
    so = os.path.join(unzipdir, "binaries", "linux64", md.coSimulation.modelIdentifier + ".so")
    total = int(os.environ.get("QZS_FUZZ_CALLS", "200000"))
    totals, slowest = {}, 0.0
    try:
        for seed in range(max(1, total // BATCH)):
            start = time.monotonic()
            run = subprocess.run([sys.executable, str(HERE / "fuzz_driver.py"), so, md.guid, str(seed), str(BATCH)],
                                 capture_output=True, text=True, timeout=60)
            slowest = max(slowest, time.monotonic() - start)
            assert run.returncode == 0, f"seed {seed}: the process died ({run.returncode}): {run.stderr[-2000:]}"
            counts = json.loads(run.stdout.strip().splitlines()[-1])
            for k, v in counts.items():
                totals[k] = totals.get(k, 0) + v
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    print(f"fuzz: {totals['calls']} calls on {totals['instances']} instances: {totals['ok']} OK, {totals['discard']} Discard, "
          f"{totals['error']} Error; 0 crashes; slowest batch of {BATCH} calls {slowest:.2f} s; non-finite outputs with OK: {totals['nonfinite_ok']}")
    assert totals["nonfinite_ok"] == 0
    assert slowest < 30.0, f"a batch took {slowest:.1f} s"
