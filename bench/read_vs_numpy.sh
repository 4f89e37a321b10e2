#!/usr/bin/env bash
# Episode reading, side by side in one run: umr_core (criterion) and numpy's np.load of every
# array of the same file, for the shared compressed episode and a stored (np.savez) copy of it.
# Usage: bench/read_vs_numpy.sh   (UMR_SHARED_DIR defaults to <workspace>/../shared)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/shared.sh
file="$(shared_file data/robosuite_lift/lift_s0_e00.npz)"
mkdir -p target/bench
stored="$(pwd)/target/bench/lift_s0_e00.stored.npz"
cargo run --release --quiet --bin umr -- convert "$file" "$stored" --compression stored --force >/dev/null
echo "== umr_core (criterion, median in the middle of each bracket) =="
UMR_SHARED_DIR="$shared" UMR_BENCH_STORED="$stored" \
    cargo bench -p umr_core --bench episode_read -- --noplot --discard-baseline 2>&1 \
    | awk '/^episode_read\//{name=$1} /^ +time:/ && name {print name, $0; name=""}'
echo "== numpy =="
"$python" bench/numpy_load.py "$file" 20
"$python" bench/numpy_load.py "$stored" 20
