#!/usr/bin/env bash
# The main job: build and pack the FMU (target/fmu/QzsSensor.fmu), then tune the sensor-feedback
# gain α of the paper's quarter car (road z0 = 35 mm, band 1–40 rad/s) for the lowest peak body
# transmissibility under a 300 N actuator-force limit, by harmonic balance of the nonlinear model,
# and verify the result by continuation and through the FMU. Extra arguments go to `qzs tune`
# (see `qzs tune --help`), e.g. `--gains alpha,delta` or `--samples fmu`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --quiet --release -p qzs-model-description >/dev/null
cargo run --quiet --release -p qzs-controller --bin qzs -- tune --max-force 300 --bounds alpha=0:20000 "$@"
