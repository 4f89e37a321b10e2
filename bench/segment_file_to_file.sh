#!/usr/bin/env bash
# `umr segment` file to file, side by side in one run with the teacher alone, scipy's
# co-motion stage alone and a Python pipeline end to end (np.load, the cKDTree co-motion,
# np.savez_compressed), on the shared 222 x 8192 episode; three runs of each.
# Usage: bench/segment_file_to_file.sh   (UMR_SHARED_DIR defaults to <workspace>/../shared)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/shared.sh
file="$(shared_file data/robosuite_lift/lift_s0_e00.npz)"
"$python" -c "import numpy, scipy; print('numpy', numpy.__version__, 'scipy', scipy.__version__)"
work=target/bench/file_to_file
mkdir -p "$work"
cargo build --release --quiet --bin umr
for run in 1 2 3; do
    echo "== run $run"
    start=$(date +%s.%N)
    ./target/release/umr segment "$file" --out "$work/segmented.npz" --force --json \
        >"$work/segment.json" 2>/dev/null
    end=$(date +%s.%N)
    "$python" - "$work/segment.json" "$start" "$end" <<'PY'
import json, sys
report = json.load(open(sys.argv[1]))
wall = float(sys.argv[3]) - float(sys.argv[2])
print(f"umr segment file to file: {wall:.2f} s (read {report['read_s']:.2f} s, "
      f"teacher {report['seconds']:.2f} s, write {report['write_s']:.2f} s)")
PY
    "$python" bench/comotion_scipy.py "$file" --end-to-end "$work/python.npz"
done
# Both outputs load with numpy.
"$python" -c "import numpy as np, sys; [np.load(f)['comotion_g'] for f in sys.argv[1:]]; print('both outputs load with np.load')" \
    "$work/segmented.npz" "$work/python.npz"
