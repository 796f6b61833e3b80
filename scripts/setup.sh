#!/usr/bin/env bash
# Installs what the project needs on a fresh Debian machine with Rust and Python 3.11:
# libclang (bindgen, for the `fmi` crate's FMI headers), valgrind (the memory checks of
# python-check/test_memcheck.py) and a Python venv in .venv with the packages in
# python-check/requirements.txt and the qzs-dask package (the Dask back-end's client).
# Safe to run again: it skips what is there.
set -euo pipefail
cd "$(dirname "$0")/.."

MISSING=""
for pkg in libclang-dev valgrind; do
    dpkg -s "$pkg" >/dev/null 2>&1 || MISSING="$MISSING $pkg"
done
if [ -n "$MISSING" ]; then
    echo "setup: installing$MISSING (bindgen for the fmi crate; memory checks)"
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $MISSING >/dev/null
fi

# The venv is (re)made when the requirements or the qzs-dask package's metadata change.
WANTED="$(cat python-check/requirements.txt qzs-dask/pyproject.toml)"
if [ ! -x .venv/bin/python ] || [ "$WANTED" != "$(cat .venv/.requirements 2>/dev/null)" ]; then
    echo "setup: creating .venv with python-check/requirements.txt and the qzs-dask package"
    python3 -m venv .venv
    .venv/bin/pip install -q --upgrade pip
    .venv/bin/pip install -q -r python-check/requirements.txt
    .venv/bin/pip install -q -e qzs-dask
    printf '%s' "$WANTED" > .venv/.requirements
fi
