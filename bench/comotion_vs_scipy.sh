#!/usr/bin/env bash
# Motion-aware segmentation, side by side in one run: `umr segment` (the whole four-cue
# teacher, with its co-motion stage timed on its own) against the same co-motion computation in
# Python with scipy.spatial.cKDTree(...).query(workers=-1), on the shared 222 x 8192 episode and
# on 4 k / 16 k / 32 k point variants of it; also `umr segment --every-question`, which answers
# every question exactly as scipy does. Also checks that both give the same g.
# Usage: bench/comotion_vs_scipy.sh   (UMR_SHARED_DIR defaults to <workspace>/../shared)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/shared.sh
file="$(shared_file data/robosuite_lift/lift_s0_e00.npz)"
"$python" -c "import numpy, scipy; print('numpy', numpy.__version__, 'scipy', scipy.__version__)"
work=target/bench/segmentation
mkdir -p "$work"
"$python" bench/make_density_variants.py "$file" "$work"
cargo build --release --quiet --bin umr
for input in "$work/n4096.npz" "$file" "$work/n16384.npz" "$work/n32768.npz"; do
    echo "== $(basename "$input")"
    ./target/release/umr segment "$input" --out "$work/segmented.npz" --force 2>/dev/null
    # The same teacher answering every co-motion question exactly (what scipy does): how much
    # of the speed-up the skipped and bounded questions give.
    echo -n "every question: "
    ./target/release/umr segment "$input" --out "$work/every.npz" --force --every-question \
        2>/dev/null
    "$python" bench/comotion_scipy.py "$input" --compare "$work/segmented.npz"
done
