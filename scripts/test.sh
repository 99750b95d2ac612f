#!/usr/bin/env bash
# Installs what the tests need, then runs every test of the workspace and of the Python
# package (installed from python/ into a virtual environment under target/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --python
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
cargo test --workspace
echo "== the Python package: pip install ./python, then pytest python/tests"
cargo build --release -q --bin roaguard   # the command line the Python tests compare against
venv=target/pyvenv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check "./python[test]"
ROAGUARD_BIN="$PWD/target/release/roaguard" "$venv/bin/python" -m pytest -q python/tests
