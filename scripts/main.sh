#!/usr/bin/env bash
# The main job: build and pack the FMU (target/fmu/QzsSensor.fmu), then run the paper's quarter
# car through it (fmi crate) and print a report. Extra arguments go to `qzs run` (see
# `qzs run --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --quiet --release -p qzs-model-description
cargo run --quiet --release -p qzs-controller --bin qzs -- run "$@"
