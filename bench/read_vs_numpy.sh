#!/usr/bin/env bash
# Episode reading: umr_core (criterion) and numpy's np.load of every array, same file, one run.
# Usage: bench/read_vs_numpy.sh   (UMR_SHARED_DIR defaults to <workspace>/../shared)
set -euo pipefail
cd "$(dirname "$0")/.."
shared="${UMR_SHARED_DIR:-$(pwd)/../shared}"
file="$shared/data/robosuite_lift/lift_s0_e00.npz"
[ -f "$file" ] || { echo "missing $file (set UMR_SHARED_DIR)" >&2; exit 1; }
venv=target/bench-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy
fi
echo "== umr_core (criterion) =="
UMR_SHARED_DIR="$shared" cargo bench -p umr_core --bench episode_read -- --noplot 2>&1 \
    | grep -E "^episode_read/|time:|thrpt:"
echo "== numpy =="
"$venv/bin/python" bench/numpy_load.py "$file" 20
