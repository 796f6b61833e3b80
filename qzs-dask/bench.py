"""Throughput of `qzs montecarlo` on the threads back-end and on Dask (LocalCluster with 1
and 2 workers), measured in one run on this machine and printed as ratios; and the
per-experiment cost of the Dask path from short against long experiments.

    .venv/bin/python qzs-dask/bench.py [--draws 50]
"""

import argparse
import pathlib
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
QZS = ROOT / "target" / "release" / "qzs"
SPREAD = '[spread."body.m"]\ndist = "normal"\nmean = 1000.0\nsd = 100.0\n'


def timed(args):
    t0 = time.monotonic()
    subprocess.run([str(QZS), "montecarlo", *args], check=True, capture_output=True)
    return time.monotonic() - t0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--draws", type=int, default=50)
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        spread = pathlib.Path(d) / "spread.toml"
        spread.write_text(SPREAD)
        base = ["--spread", str(spread), "--draws", str(a.draws), "--format", "json",
                "--band", "3,8", "--points", "4"]
        cases = {"long": ["--settle", "60", "--periods", "8"], "short": ["--settle", "1", "--periods", "1"]}
        backends = {"threads": [], "dask local:1": ["--dask", "local:1"], "dask local:2": ["--dask", "local:2"]}
        n = a.draws * 2 * 4
        secs = {(c, b): timed(base + ca + ba) for c, ca in cases.items() for b, ba in backends.items()}
    print(f"{n} experiments per run (draws × design/passive × 4 frequencies)")
    for c in cases:
        print(f"{c} experiments ({' '.join(cases[c])}):")
        for b in backends:
            s = secs[(c, b)]
            print(f"  {b:14s} {s:7.2f} s  {n / s:8.1f} experiments/s  {s / secs[(c, 'threads')]:6.2f}× the threads time")
    for b in ("dask local:1", "dask local:2"):
        per = (secs[("short", b)]) / n * 1e3
        print(f"{b}: {per:.2f} ms per short experiment (cluster start and fmpy set-up included)")


if __name__ == "__main__":
    main()
