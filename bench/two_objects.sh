#!/usr/bin/env bash
# The two-object checks on the full-size shared robosuite Stack demonstrations (the test
# command runs them on the reduced copies in tests/data/): `umr segment --eval` per episode
# with the roles of its scene, then the `two_objects` tests (segmentation per phase, DES on the
# labels and the foreground paths against the labels) with their measured figures printed.
# Usage: bench/two_objects.sh   (UMR_SHARED_DIR defaults to <workspace>/../shared)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/shared.sh
stack="$(shared_file data/robosuite_stack)"
cargo build --release --quiet --bin umr
for file in "$stack"/stack*.npz; do
    case "$file" in *.truth.npz) continue ;; esac
    name="$(basename "$file" .npz)"
    case "$name" in
        stackon_*) roles=(--target 2) ;;
        *) roles=(--untouched 2) ;;
    esac
    echo "== $name"
    ./target/release/umr segment "$file" --eval "$stack/$name.truth.npz" \
        --manipulated 1 --ignored 3,4,5 "${roles[@]}" | tail -n +2
done
UMR_STACK_DATA="$stack" cargo test --release -p umr_tests --test two_objects -- \
    --nocapture --test-threads 1 2>&1 | grep -E "seed|^test |test result"
