#!/usr/bin/env bash
# Runs every test: formatting and clippy first, then Rust unit and integration tests (the packed FMU through the fmi crate) and
# the Python conformance tests (fmpy for both interfaces and the SSP, fmutool, SciPy reference,
# libcosim, the ctypes fuzz, valgrind).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
echo "== cargo fmt --check, cargo clippy (warnings are errors)"
cargo fmt --all --check
cargo clippy --quiet --workspace --all-targets -- -D warnings
echo "== packing the FMU and the SSP package"
cargo run --quiet --release -p qzs-model-description
cargo run --quiet --release -p qzs-controller --bin qzs -- ssp
echo "== cargo test"
cargo test --workspace --release
echo "== python-check (pytest)"
(cd python-check && ../.venv/bin/python -m pytest -q)
