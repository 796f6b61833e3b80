#!/usr/bin/env bash
# Runs every test: Rust unit and integration tests (the packed FMU through the fmi crate) and
# the Python conformance tests (fmpy, fmutool, SciPy reference, libcosim).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
echo "== packing the FMU"
cargo run --quiet --release -p qzs-model-description
echo "== cargo test"
cargo test --workspace --release
echo "== python-check (pytest)"
(cd python-check && ../.venv/bin/python -m pytest -q)
