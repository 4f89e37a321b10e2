#!/usr/bin/env bash
# One policy chunk (H = 32, 10 Euler steps, batch 1) on one thread, side by side in one run:
# the bundled checkpoint (ReLU), the same network with GELU (trained 20 steps on the sample, so
# only its speed means anything), and the NumPy forward pass of bench/policy_numpy.py on the
# same inputs. Also the training throughput of both. Prints one line per measurement.
# Usage (from the workspace root): bench/policy_latency.sh [FRAME]
set -euo pipefail
frame="${1:-60}"
python="$(scripts/python-env.sh)"
cargo build --release --locked --bin umr >/dev/null 2>&1
umr=target/release/umr
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
sample=assets/sample_lift.npz

for activation in relu gelu; do
    "$umr" train "$sample" --out "$work/$activation" --steps 60 --batch 8 \
        --activation "$activation" --teacher-cache "$work/cache" |
        "$python" -c "import json,sys; d=json.load(sys.stdin); print(f'training ($activation, two threads): {d[\"samples_per_s\"]:.1f} samples/s')"
done

for model in assets/policy "$work/gelu"; do
    RAYON_NUM_THREADS=1 "$umr" infer "$model" "$sample" --frame "$frame" --repeat 15 --json \
        --trace "$work/trace.npz" --trace-step 3 |
        "$python" -c "
import json, sys
d = json.load(sys.stdin)
s = d['stages_ms']
print(f\"candle, {d['activation']}, one thread: {d['latency_ms']:.1f} ms per chunk (median of 15; min {min(d['latencies_ms']):.1f}); \"
      f\"observation {s['observation']:.1f}, PriorSeg + encoders {s['prior_seg_and_encoders']:.1f}, Euler steps {s['euler_steps']:.1f}\")"
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 "$python" bench/policy_numpy.py "$model" \
        "$work/trace.npz" --repeat 15 |
        "$python" -c "
import json, sys
d = json.load(sys.stdin)
t = d['numpy_ms']
print(f\"numpy, {d['activation']}, one thread: {t['chunk']:.1f} ms per chunk (PriorSeg + encoders {t['prior_seg_and_encoders']:.1f} + 10 x {t['velocity']:.1f}); \"
      f\"largest relative difference from candle {max(d['relative_error'].values()):.1e}\")"
done
