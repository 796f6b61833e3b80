"""`qzs montecarlo` on its two back-ends: the Dask back-end (a LocalCluster whose workers run
the FMU in fmpy) must give the threads back-end's numbers (the `fmi` crate in process) to
1e-9, survive a worker killed mid-run with every draw present once, refuse nothing that one
draw's FMU refusal should only record, and a resumed run must end with the file of an
uninterrupted one."""

import csv
import json
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import ROOT

QZS = ROOT / "target" / "release" / "qzs"
SPREAD = """
[spread."body.m"]
dist = "normal"
mean = 1000.0
sd = 100.0
[spread."tyre.k"]
dist = "uniform"
lo = 180000.0
hi = 220000.0
[spread."sensor.lambda0"]
dist = "relative"
fraction = 0.01
"""
# A short run per experiment: two band frequencies, 10 s settling, 4 periods.
RUN = ["--points", "2", "--band", "4,6", "--settle", "10", "--periods", "4", "--max-force", "1200"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mc")
    (d / "spread.toml").write_text(SPREAD)
    (d / "tuned.toml").write_text("[controller]\nalpha = 5491.24443\ndelta = -846.314034\n")
    return d


def montecarlo(files, out, *extra, draws=200, spread="spread.toml", check=True, **popen):
    args = [str(QZS), "montecarlo", "--spread", str(files / spread), "--draws", str(draws),
            "--config", str(files / "tuned.toml"), "--out", str(out), "--format", "json", *RUN, *extra]
    if popen:
        return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    r = subprocess.run(args, capture_output=True, text=True, timeout=900)
    if check:
        assert r.returncode == 0, r.stderr[-3000:]
    return r


def rows(path):
    with open(path) as f:
        lines = [l for l in f if not l.startswith("#")]
    return list(csv.DictReader(lines))


def assert_same_draws(a, b, rel=1e-9):
    assert [r["draw"] for r in a] == [r["draw"] for r in b]
    for ra, rb in zip(a, b):
        # The importers word a refused call differently around the FMU's own message.
        assert ra["failed"] == rb["failed"] or (ra["failed"] and rb["failed"])
        assert ra["warning"] == rb["warning"], (ra["draw"], ra["warning"], rb["warning"])
        for k in ra:
            if k in ("draw", "failed", "warning") or not ra[k]:
                assert ra[k] == rb[k] or k == "failed", (k, ra, rb)
                continue
            x, y = float(ra[k]), float(rb[k])
            assert math.isclose(x, y, rel_tol=rel, abs_tol=1e-300), (ra["draw"], k, x, y)


@pytest.fixture(scope="module")
def threads_run(files):
    out = files / "threads.csv"
    r = montecarlo(files, out)
    return out, json.loads(r.stdout)


def test_dask_local_two_workers_gives_the_threads_results(files, threads_run):
    out = files / "dask.csv"
    r = montecarlo(files, out, "--dask", "local:2")
    summary = json.loads(r.stdout)
    t_out, t_summary = threads_run
    assert summary["backend"] == "dask-local:2" and t_summary["backend"] == "threads"
    assert summary["draws"] == t_summary["draws"] == 200
    a, b = rows(t_out), rows(out)
    assert len(a) == 200
    assert_same_draws(a, b)
    for variant in ("design", "passive"):
        for q, s in t_summary["summary"][variant].items():
            for k, v in s.items():
                assert math.isclose(v, summary["summary"][variant][q][k], rel_tol=1e-9, abs_tol=1e-12)
    # The design is better than passive on every draw here.
    assert all(float(r["design_peak"]) < float(r["passive_peak"]) for r in a)
    # The draws whose wheel would lift off are counted.
    for variant in ("design", "passive"):
        lifting = sum(float(r[f"{variant}_tyre_load"]) > 1.0 for r in a)
        assert summary["lifting_off"][variant] == lifting


def worker_pids(root_pid):
    """Dask worker processes (multiprocessing spawn children) below root_pid."""
    children = {}
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                with open(f"/proc/{p}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                with open(f"/proc/{p}/cmdline", "rb") as f:
                    cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            children.setdefault(ppid, []).append((int(p), cmd))
    out, todo = [], [root_pid]
    while todo:
        for pid, cmd in children.get(todo.pop(), []):
            todo.append(pid)
            if "spawn_main" in cmd:
                out.append(pid)
    return out


def wait_rows(path, n, proc, limit=300):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit and proc.poll() is None:
        if path.exists() and sum(1 for _ in open(path)) >= n + 2:
            return True
        time.sleep(0.05)
    return False


def test_a_worker_killed_mid_run_loses_no_draw_and_repeats_none(files, threads_run):
    out = files / "killed.csv"
    proc = montecarlo(files, out, "--dask", "local:2", popen=True)
    assert wait_rows(out, 12, proc), "the run ended or stalled before a worker could be killed"
    workers = worker_pids(proc.pid)
    assert len(workers) >= 2, workers
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=900)
    assert proc.returncode == 0, stderr[-3000:]
    got = rows(out)
    assert sorted(int(r["draw"]) for r in got) == list(range(200))
    assert_same_draws(rows(threads_run[0]), got)
    assert json.loads(stdout)["failed"] == 0


def test_a_resumed_run_ends_with_the_file_of_an_uninterrupted_one(files, threads_run):
    out = files / "resumed.csv"
    proc = montecarlo(files, out, popen=True)
    assert wait_rows(out, 30, proc), "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = rows(out)
    assert 0 < len(partial) < 200
    r = montecarlo(files, out, "--resume")
    assert json.loads(r.stdout)["resumed"] >= len(partial) - 1
    assert out.read_bytes() == threads_run[0].read_bytes()
    # Nothing is lost: an existing file is not overwritten, nor cut by a smaller --draws.
    for extra, says in (([], "the file exists"), (["--resume"], "beyond --draws 100")):
        r = montecarlo(files, out, *extra, draws=100, check=False)
        assert r.returncode != 0 and says in r.stderr, r.stderr[-1000:]
    assert out.read_bytes() == threads_run[0].read_bytes()


@pytest.mark.parametrize("backend", [[], ["--dask", "local:2"]])
def test_a_draw_the_fmu_refuses_is_recorded_and_the_run_goes_on(files, backend):
    (files / "wide.toml").write_text('[spread."body.m"]\ndist = "normal"\nmean = 300.0\nsd = 400.0\n')
    out = files / f"wide{len(backend)}.csv"
    r = montecarlo(files, out, *backend, draws=40, spread="wide.toml")
    summary = json.loads(r.stdout)
    got = rows(out)
    failed = [g for g in got if g["failed"]]
    negative = [g for g in got if float(g["body.m"]) < 1e-6]
    assert summary["draws"] == 40 and len(got) == 40 and summary["failed"] == len(failed)
    # A negative mass is refused with the FMU's message; a light one can make the design's loop
    # unstable, and the step the FMU does not complete is recorded too.
    assert len(negative) > 0 and all(g in failed for g in negative)
    assert all("body.m" in g["failed"] and "out of range" in g["failed"] for g in negative), negative[0]
    assert all(g["design_peak"] == "" for g in failed)
    assert len(failed) < 40


def test_an_unreachable_scheduler_is_an_error_in_bounded_time(files):
    t0 = time.monotonic()
    r = montecarlo(files, files / "none.csv", "--dask", "tcp://127.0.0.1:9", draws=2, check=False)
    assert r.returncode != 0
    assert "cannot reach the Dask scheduler tcp://127.0.0.1:9" in r.stderr, r.stderr[-2000:]
    assert time.monotonic() - t0 < 90


def test_a_lost_scheduler_ends_the_run_with_an_error_and_resume_finishes_it(files, threads_run, tmp_path):
    dask = ROOT / ".venv" / "bin" / "dask"
    port = 8700 + os.getpid() % 200
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([str(dask), "scheduler", "--port", str(port), "--dashboard-address", ":0"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "2"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = tmp_path / "lost.csv"
        proc = montecarlo(files, out, "--dask", address, popen=True)
        assert wait_rows(out, 12, proc), "the run ended or stalled before the scheduler could be stopped"
        t0 = time.monotonic()
        scheduler.kill()
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode != 0 and "Dask back-end" in stderr, stderr[-2000:]
        assert time.monotonic() - t0 < 120
        kept = rows(out)
        assert 0 < len(kept) < 200
    finally:
        scheduler.kill()
        worker.kill()
        worker.wait()
    # The finished draws are kept; the threads back-end finishes the run.
    r = montecarlo(files, out, "--resume")
    assert json.loads(r.stdout)["resumed"] == len(kept)
    assert_same_draws(rows(threads_run[0]), rows(out))


def qzs_run(*args):
    r = subprocess.run([str(QZS), "run", "--format", "csv", *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return list(csv.reader(r.stdout.splitlines()))


def test_qzs_run_on_dask_gives_the_threads_table():
    # Two gains over three frequencies (one run does not settle), and a light body on which the
    # design's loop diverges and the FMU stops the step: the same rows, the same reason.
    for args in (["--alpha", "0,10000", "--omega", "3,5,7.5"],
                 ["--alpha", "5491", "--set", "controller.delta=-846", "--set", "body.m=48", "--omega", "5", "--transient"]):
        threads, dask = qzs_run(*args), qzs_run(*args, "--dask", "local:2")
        assert len(threads) == len(dask) > 1
        for a, b in zip(threads, dask):
            assert len(a) == len(b)
            for x, y in zip(a, b):
                try:
                    assert math.isclose(float(x), float(y), rel_tol=1e-9, abs_tol=1e-15), (x, y)
                except ValueError:
                    assert x == y
    assert any("stopped by the FMU" in c for row in threads for c in row)


def test_tune_with_fmu_samples_on_dask_gives_the_threads_gains():
    # Black-box tuning of α: every evaluation's 400 runs (the road alone and with the added
    # force at 200 frequencies) and then the verification's runs (from harmonic-balance states,
    # and in the windows without a periodic state) go to the cluster through one client kept
    # up over the tuning; the workers drive the FMU in fmpy. One convex step and the probes
    # (6 gain points), short settling: the same path, gains, objective and verification as in
    # process.
    # From α = 778, δ = −716 under 1000 N: the verification has 26 runs in windows without a
    # periodic state (half the peak-to-peak) beside its 57 first-harmonic runs.
    args = [str(QZS), "tune", "--gains", "alpha", "--samples", "fmu", "--scan", "0",
            "--max-iterations", "1", "--settle", "10", "--set", "controller.alpha=778",
            "--set", "controller.delta=-716", "--max-force", "1000", "--format", "json"]
    runs = {}
    for name, extra in (("threads", []), ("dask", ["--dask", "local:2"])):
        r = subprocess.run(args + extra, capture_output=True, text=True, timeout=900)
        # The iteration limit of 1 ends the search before it converges: an error after the
        # report.
        assert r.returncode != 0 and "did not converge" in r.stderr, r.stderr[-2000:]
        runs[name] = json.loads(r.stdout)
    t, d = runs["threads"], runs["dask"]
    assert t["evaluations"] == d["evaluations"] >= 3
    assert [i["gains"] for i in t["iterations"]] == [i["gains"] for i in d["iterations"]]
    for k, v in t["gains"].items():
        assert math.isclose(v, d["gains"][k], rel_tol=1e-9), (k, v, d["gains"][k])
    assert t["gains"]["controller.alpha"] != 0.0
    assert math.isclose(t["objective"]["tuned"], d["objective"]["tuned"], rel_tol=1e-9)
    vt, vd = t["verification"]["fmu"], d["verification"]["fmu"]
    assert vt["points"] == vd["points"] > 0
    assert vt["notes"] == vd["notes"] and " 0 runs in windows" not in vt["notes"][0]
    for k in ("objective", "max_force", "max_travel", "max_tyre_load"):
        assert math.isclose(vt[k], vd[k], rel_tol=1e-9), (k, vt[k], vd[k])


def iso_road_run(fmu_path, values, seed, settle=60.0, measure=240.0, band=(1.0, 40.0), speed=20.0):
    """One montecarlo road run repeated in fmpy's own simulation loop, with numpy statistics:
    the FMU over the ISO 8608 class-C road at 20 m/s limited to the band, realisation
    ``road.seed = seed``, from rest; over [settle, settle + measure] (16 samples per period of
    the band's top) the RMS of body.a about its mean, 3× the RMS of actuator.g and 3× the
    standard deviation of suspension.travel."""
    k = 1.0 / (2.0 * math.pi * speed)
    values = dict(values, **{"road.source": 4, "road.iso.class": 3, "road.iso.speed": speed,
                             "road.iso.n_min": band[0] * k, "road.iso.n_max": band[1] * k,
                             "road.seed": seed})
    step = 2.0 * math.pi / (16.0 * band[1])
    res = simulate_fmu(fmu_path, start_values=values, stop_time=settle + measure + step,
                       output_interval=step, output=["body.a", "actuator.g", "suspension.travel"])
    window = (res["time"] >= settle) & (res["time"] <= settle + measure)
    force = res["actuator.g"][window]
    return (float(np.std(res["body.a"][window])), float(3.0 * np.sqrt(np.mean(force * force))),
            float(3.0 * np.std(res["suspension.travel"][window])))


def test_montecarlo_on_the_iso_road_is_the_same_on_dask_and_fmpy_confirms_its_draws(files, fmu_path):
    def run(out, *extra):
        args = [str(QZS), "montecarlo", "--spread", str(files / "spread.toml"), "--draws", "6",
                "--config", str(files / "tuned.toml"), "--objective", "rms", "--settle", "60",
                "--max-force", "1500", "--out", str(out), "--format", "json", *extra]
        r = subprocess.run(args, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
        return json.loads(r.stdout)

    threads, dask = files / "iso-threads.csv", files / "iso-dask.csv"
    summary = run(threads)
    assert run(dask, "--dask", "local:2")["summary"] == summary["summary"]
    a = rows(threads)
    assert_same_draws(a, rows(dask))
    assert summary["road"] == {"class": 3, "speed": 20.0, "band": [1.0, 40.0]}
    assert set(summary["summary"]["design"]) == {"rms_accel", "force", "travel", "tyre_load"}
    gains = {"controller.alpha": 5491.24443, "controller.delta": -846.314034}
    for r in a[:2]:
        drawn = {n: float(r[n]) for n in ("body.m", "tyre.k", "sensor.lambda0")}
        # road.seed is the configured one (1) plus the draw's index.
        seed = 1 + int(r["draw"])
        for variant, g in (("design", gains), ("passive", {})):
            rms, force, travel = iso_road_run(fmu_path, dict(drawn, **g), seed)
            # fmpy samples from t = 0 on its own grid, qzs from the end of the settling.
            assert math.isclose(rms, float(r[f"{variant}_rms_accel"]), rel_tol=2e-4), (variant, r)
            assert math.isclose(travel, float(r[f"{variant}_travel"]), rel_tol=2e-4), (variant, r)
            assert math.isclose(force, float(r[f"{variant}_force"]), rel_tol=2e-4, abs_tol=1e-9)
    # Each draw has its own realisation: the passive car's RMS differs from draw to draw more
    # than its mass alone moves it (checked on the two draws above against one road).
    same_road = [iso_road_run(fmu_path, {n: float(r[n]) for n in ("body.m", "tyre.k", "sensor.lambda0")}, 1)[0]
                 for r in a[:2]]
    assert not math.isclose(same_road[1], float(a[1]["passive_rms_accel"]), rel_tol=2e-4)
