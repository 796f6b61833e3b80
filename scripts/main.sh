#!/usr/bin/env bash
# The main job: build and pack the FMU (target/fmu/QzsSensor.fmu), then tune the sensor-feedback
# gains α and δ of the paper's quarter car (band 1–40 rad/s) for the lowest peak body
# transmissibility under a 1500 N actuator-force limit, robustly over two road amplitudes
# (z0 = 15 and 35 mm), on the nonlinear model, verified by harmonic balance and through the
# FMU; then the trade-off front of the RMS body acceleration on the ISO 8608 road (α+δ and α
# alone, each beside the linear model's prediction) against the force limit, robust over three
# realisations of the road (a design tuned on one realisation can fail on another). Everything lands in
# target/tune/: result.json, tuned.toml, transmissibility.svg, notes.txt, front.json,
# front.svg. Extra arguments go to the first `qzs tune` (see `qzs tune --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --quiet --release -p qzs-model-description >/dev/null
cargo build --quiet --profile dist -p qzs-controller --bin qzs
mkdir -p target/tune
qzs=target/dist/qzs
echo "== tuning α and δ under 1500 N, robust over z0 = 15 and 35 mm"
"$qzs" tune --gains alpha,delta --max-force 1500 --vary road.z0=0.015,0.035 --scan 5 \
    --report target/tune/result.json --write-config target/tune/tuned.toml \
    --plot target/tune/transmissibility.svg --notes target/tune/notes.txt "$@"
echo
echo "== the trade-off front on the ISO 8608 class-C road at 20 m/s, robust over three realisations"
echo "   (road.seed = 1, 2, 3; checked on a fourth): RMS body acceleration of α+δ and α alone"
echo "   (verified) and the linear model's predictions, against the force limit (3σ)"
"$qzs" tune --objective rms --gains alpha,delta --sweep max-force=500:2500:5 --vary road.seed=1,2,3 \
    --report target/tune/front.json --plot target/tune/front.svg
echo
echo "written: $(ls target/tune | tr '\n' ' ')"
